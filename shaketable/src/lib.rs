//! The shaketable application: run configuration, the reference simulation, summaries.

pub mod cli;
pub mod config;
pub mod iterate;
pub mod jitter;
pub mod latency;
pub mod launcher;
pub mod margins;
pub mod plot;
pub mod remote;
pub mod replay;
pub mod report;
pub mod reproduce;
pub mod sim;
pub mod spectral;
pub mod summary;
pub mod supervise;

//! The plumbing every shaketable process shares, apart from the algorithms (which are plain
//! libraries: plant-sim, controller, detector) and from the message types (`protocol`):
//!
//! - [`config`]: the `[pipeline]` table (mode, wait strategies, real-time setup per process)
//!   and reading one table out of the run's TOML;
//! - [`ports`]: the iceoryx2 node, services and ports, with the quality of service every
//!   process must agree on;
//! - [`wait`]: the `spin`, `yield` and `event` wait strategies;
//! - [`clock`], [`rt`], [`stop`]: CLOCK_MONOTONIC, real-time setup, SIGINT/SIGTERM;
//! - [`report`], [`stats`]: what each process writes at exit for the launcher's summary;
//! - [`child`]: the command line every process binary takes.

pub mod child;
pub mod clock;
pub mod config;
pub mod ports;
pub mod report;
pub mod rt;
pub mod stats;
pub mod stop;
pub mod wait;

pub use config::{Mode, PipelineConfig, ProcessConfig, WaitStrategy};

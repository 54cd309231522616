//! The `shaketable` command: [`cli`], a thin layer over the two libraries, operating the
//! bench ([`shaketable_bench`]) and analysing runs ([`shaketable_analysis`]). Their modules
//! are re-exported here under their old paths (`shaketable::config`, `shaketable::report`…).

pub mod cli;

pub use shaketable_analysis::{
    iterate, latency, margins, plot, random_psd, report, reproduce, response_spectrum, spectral,
};
pub use shaketable_bench::{config, jitter, launcher, replay, sim, summary, supervise};

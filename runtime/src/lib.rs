//! The plumbing every shaketable process shares, apart from the algorithms (which are plain
//! libraries: plant-sim, controller, detector) and from the message types (`protocol`):
//!
//! - [`config`]: the `[pipeline]` table (mode, wait strategies, real-time setup per process)
//!   and reading one table out of the run's TOML;
//! - [`topology`]: the process graph as data (who publishes, who subscribes, buffers,
//!   wake-ups, the loop's hops);
//! - [`process`]: the [`process::Process`] trait and the one skeleton every process runs;
//! - [`ports`]: the iceoryx2 node and the typed ports the topology gives a role;
//! - [`wait`], [`doorbell`]: the `spin`, `yield`, `event` and `park` wait strategies;
//! - [`clock`], [`rt`], [`stop`]: CLOCK_MONOTONIC, real-time setup, SIGINT/SIGTERM;
//! - [`report`], [`stats`]: what each process writes at exit for the launcher's summary;
//! - [`child`]: the command line every process binary takes;
//! - [`backpressure`]: lockstep's bound on how far the plant runs ahead of the recorder.

pub mod backpressure;
pub mod child;
pub mod clock;
pub mod config;
pub mod doorbell;
pub mod ports;
pub mod process;
pub mod report;
pub mod rt;
pub mod stats;
pub mod stop;
pub mod topology;
pub mod wait;

pub use config::{MissFill, Mode, PipelineConfig, ProcessConfig, WaitStrategy};

/// The versions of the crates the pipeline is built on, as Cargo.lock pins them (written
/// into every recording's metadata).
pub const CRATES: &str = env!("SHAKETABLE_CRATES");

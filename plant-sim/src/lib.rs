//! The shaking-table emulator: the ground truth every other part is tested against.
//!
//! - [`hydraulic`]: the paper's nonlinear valve-controlled actuator with a spring–mass–damper
//!   specimen (eqs 4–11, Table 2); its linearisation is eq 12.
//! - [`tf`]: any stable rational transfer function, discretised exactly (zero-order hold via
//!   the matrix exponential); eq 35 is the preset `paper-eq35`.
//! - [`schedule`]: steps and ramps of a parameter, so resonances drift during a run.
//! - [`sensors`]: seeded noise and ADC quantisation; [`faults`]: injected sensor failures.
//! - [`plant`]: the loop's view, with the fault latch and the ground-truth resonances.
//!
//! Pure and deterministic: no I/O, no clock, no allocation per cycle.

pub mod drive_policy;
pub mod error;
pub mod faults;
pub mod guard;
pub mod hydraulic;
pub mod interlock;
pub mod level_watch;
pub mod period_fill;
pub mod plant;
pub mod rng;
pub mod schedule;
pub mod sensors;
pub mod tf;
pub mod truth;

pub use drive_policy::DrivePolicy;
pub use error::ConfigError;
pub use faults::{FaultChannel, FaultKind, SensorFault};
pub use guard::{Guard, WholeRun};
pub use interlock::{DetectorLoss, Interlocks, SafetyConfig, Trip};
pub use plant::{Fault, ModelKind, Plant, PlantConfig};
pub use sensors::Measurements;
pub use truth::{Resonance, Resonances};

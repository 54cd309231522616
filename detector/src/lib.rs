//! The resonance detector: excitation plan (eq 23), FIR/LMS frequency estimator (eqs 24–32),
//! the sin/cos LMS adaptive notch (eqs 13–20) as a second estimator, notch design
//! (eqs 33–34), multi-mode tracking.
//!
//! Plain structs, configuration apart from state, no I/O and no allocation per cycle.

pub mod anf;
pub mod band_probe;
pub mod config;
/// The notch design of eqs 22 and 33–34 (from the shared DSP crate).
pub use dsp::design;
pub mod detector;
pub mod faults;
pub mod fir_lms;
pub mod lock_in;
pub mod mode_arx;
pub mod peak_fit;
pub mod reference_probe;
pub mod scout;
pub mod tracker;
pub mod weighting;

pub use detector::{
    Detector, DetectorConfig, DetectorConfigError, DetectorInput, DetectorOutput, MAX_SILENT_CYCLES,
};

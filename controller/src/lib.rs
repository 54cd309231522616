//! The TVC controller of the shaking table with the adaptive notch cascade.
//!
//! | module | paper |
//! |---|---|
//! | [`reference`] | reference accelerations (sine, sweep, multi-sine, El Centro, file) |
//! | [`apc`] | amplitude-phase control of periodic references |
//! | [`sine_control`] | closed-loop sine control of a sweep (a tracking filter) |
//! | [`random`] | closed-loop random vibration to a target PSD |
//! | [`prony`] | the steady state under decaying rings, for APC |
//! | [`input_filter`] | eq 1 |
//! | [`tvc`] | eqs 2–3, velocity blend |
//! | [`biquad`], [`notch_cascade`] | eqs 21–22, Fig. 6 |
//! | [`excitation`] | synthesis of eq 23 |
//! | [`tone_canceller`] | the detector's tones out of the error APC measures |
//! | [`injection`] | a multi-sine at the valve for measuring the loop's margins |
//! | [`controller`] | one loop cycle, safe stop |
//!
//! Plain structs, configuration apart from state, no I/O and no allocation per cycle.

/// The biquad section (from the shared DSP crate).
pub use dsp::biquad;
pub mod apc;
pub mod controller;
pub mod error;
pub mod excitation;
pub mod history;
pub mod injection;
pub mod input_filter;
pub mod notch_cascade;
pub mod prony;
pub mod random;
pub mod reference;
pub mod sine_control;
pub mod staged;
pub mod tone_canceller;
pub mod tvc;

pub use controller::{
    ControlOutput, Controller, ControllerConfig, ControllerConfigError, Feedback,
};

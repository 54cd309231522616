//! The signal processing the controller and the detector share, and nothing else: no I/O,
//! no IPC; the loop's parts (biquad, design, fit) allocate nothing, the response spectra
//! and their matching run when a run is configured or analysed.
//!
//! - [`biquad`]: one biquad section in direct form I (state apart from coefficients), its
//!   frequency response and DC group delay;
//! - [`design`]: the notch of eq 22 from Ω_c, of eq 34 from the detector's λ*, eq 33, and
//!   the band-pass the detector measures its tones through;
//! - [`fit`]: the least-squares phasor of a sine at known phases (judging a sweep);
//! - [`response_spectrum`]: the pseudo-acceleration response spectrum of a motion
//!   (single-degree-of-freedom oscillators, exact over each linear step);
//! - [`spectral_matching`]: a motion whose response spectrum meets a required one (an
//!   iterated sum of sines).
//!
//! The coefficient type itself, [`protocol::BiquadCoeffs`], is a protocol message field
//! (the detector publishes it), so it lives in `protocol`.

pub mod biquad;
pub mod design;
pub mod fit;
pub mod response_spectrum;
pub mod spectral_matching;

//! Data exchanged between the parts of shaketable. Plain `#[repr(C)]` values of fixed size
//! with explicit padding, [`ZeroCopySend`] so iceoryx2 moves them through shared memory as
//! they are: notch coefficient sets and excitation plans (detector → controller, also used by
//! the libraries directly) and the pipeline's messages in [`messages`].
//!
//! The protocol version is part of every type name (`shaketable/v3/Sensor`): a binary built
//! against another version opens the same service with another type name, and iceoryx2
//! refuses the connection (`IncompatibleTypes`).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

pub mod field;
pub mod messages;
pub mod services;
pub mod trip;
pub mod wire;

pub use messages::*;
pub use trip::Trip;

/// The protocol version, part of every message's type name.
pub const PROTOCOL_VERSION: u32 = 3;

/// Most notch sections in the cascade (and most tracked resonances).
pub const MAX_NOTCHES: usize = 4;
/// Most excitation components (eq 23) over all trackers.
pub const MAX_EXCITATION: usize = 64;

/// Coefficients of one biquad section, eq 21 normalised to a leading denominator of 1:
/// H(z) = (α₂ + α₁ z⁻¹ + α₀ z⁻²) / (1 + β₁ z⁻¹ + β₀ z⁻²).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/BiquadCoeffs")
)]
pub struct BiquadCoeffs {
    /// α₂ (b0), the z² numerator coefficient of eq 21.
    pub alpha2: f64,
    /// α₁ (b1).
    pub alpha1: f64,
    /// α₀ (b2).
    pub alpha0: f64,
    /// β₁ (a1).
    pub beta1: f64,
    /// β₀ (a2).
    pub beta0: f64,
}

impl BiquadCoeffs {
    /// The pass-through section H(z) = 1.
    pub const IDENTITY: Self = Self {
        alpha2: 1.0,
        alpha1: 0.0,
        alpha0: 0.0,
        beta1: 0.0,
        beta0: 0.0,
    };

    /// All five coefficients are finite.
    pub fn is_finite(&self) -> bool {
        [
            self.alpha2,
            self.alpha1,
            self.alpha0,
            self.beta1,
            self.beta0,
        ]
        .iter()
        .all(|c| c.is_finite())
    }

    /// Largest pole radius of 1 + β₁ z⁻¹ + β₀ z⁻² (NaN if not finite).
    pub fn pole_radius(&self) -> f64 {
        let (b1, b0) = (self.beta1, self.beta0);
        let disc = b1 * b1 - 4.0 * b0;
        if disc < 0.0 {
            b0.abs().sqrt()
        } else {
            let r = disc.sqrt();
            ((-b1 + r) * 0.5).abs().max(((-b1 - r) * 0.5).abs())
        }
    }
}

/// A whole notch cascade, applied at once at `effective_cycle` (eq 21 sections, eq 34
/// coefficients). Sections past `count` are ignored.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/NotchSet")
)]
pub struct NotchSet {
    /// Cycle k from which the set applies.
    pub effective_cycle: u64,
    /// Sequence number of the set, counting from 1.
    pub sequence: u64,
    /// Number of sections in use (0..=MAX_NOTCHES).
    pub count: u32,
    /// Explicit padding (keeps the layout free of implicit holes).
    pub _pad: u32,
    /// The sections.
    pub sections: [BiquadCoeffs; MAX_NOTCHES],
    /// Centre frequency of each section, Hz (from λ by eq 33), for logs and recordings.
    pub centre_hz: [f64; MAX_NOTCHES],
}

impl NotchSet {
    /// No sections (pass-through).
    pub const EMPTY: Self = Self {
        effective_cycle: 0,
        sequence: 0,
        count: 0,
        _pad: 0,
        sections: [BiquadCoeffs::IDENTITY; MAX_NOTCHES],
        centre_hz: [0.0; MAX_NOTCHES],
    };
}

/// One excitation component a cos(ωkT + θ) of eq 23.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/ExcitationComponent")
)]
pub struct ExcitationComponent {
    /// Frequency ω/2π, Hz.
    pub f_hz: f64,
    /// Amplitude a, in drive units (normalised valve command).
    pub amplitude: f64,
    /// Phase θ at the cycle the component starts, rad.
    pub phase_rad: f64,
}

/// The excitation the controller synthesises (eq 23), applied from `effective_cycle`.
/// Components keep their running phase across plans (slot i continues slot i), so a
/// re-centred plan does not jump.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/ExcitationPlan")
)]
pub struct ExcitationPlan {
    /// Cycle k from which the plan applies.
    pub effective_cycle: u64,
    /// Number of components in use.
    pub count: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// The components.
    pub components: [ExcitationComponent; MAX_EXCITATION],
}

impl ExcitationPlan {
    /// No components.
    pub const EMPTY: Self = Self {
        effective_cycle: 0,
        count: 0,
        _pad: 0,
        components: [ExcitationComponent {
            f_hz: 0.0,
            amplitude: 0.0,
            phase_rad: 0.0,
        }; MAX_EXCITATION],
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pole_radius_matches_roots() {
        // (1 - 0.9 e^{±j0.3} z⁻¹): β₁ = -1.8 cos 0.3, β₀ = 0.81.
        let c = BiquadCoeffs {
            beta1: -1.8 * 0.3f64.cos(),
            beta0: 0.81,
            ..BiquadCoeffs::IDENTITY
        };
        assert!((c.pole_radius() - 0.9).abs() < 1e-12);
        // Real poles 0.5 and -1.2.
        let c = BiquadCoeffs {
            beta1: -(0.5 - 1.2),
            beta0: 0.5 * -1.2,
            ..BiquadCoeffs::IDENTITY
        };
        assert!((c.pole_radius() - 1.2).abs() < 1e-12);
    }
}

//! Notch design from the estimate (eqs 33–34) and the filters the detector uses itself.

use protocol::BiquadCoeffs;
use serde::{Deserialize, Serialize};

/// Width and depth of the notches (eq 22's ξ and a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NotchDesign {
    /// ξ, width: the −3 dB band is about 2ξ f_c wide for a deep notch. The default 0.08
    /// keeps |H| within 0.1 dB of 1 at half and at twice the centre frequency.
    pub xi: f64,
    /// a, depth: |H| at the centre (0 < a < 1; 0.02 is −34 dB).
    pub notch_depth: f64,
    /// Set each notch's depth from its mode's identified damping ζ̂ (the tracker's mode
    /// fit): a = ζ̂ / ξ, so that the notch's zeros (damping ξ·a) sit on the mode's poles and
    /// its poles, of damping ξ, take the mode's place (with ξ ≥ 1/√2 no peak is left, where
    /// a deep notch on a lightly damped mode leaves two side lobes). `notch_depth` is then
    /// the deepest allowed, and the depth until a fit exists.
    pub depth_from_damping: bool,
}

impl Default for NotchDesign {
    fn default() -> Self {
        Self {
            xi: 0.08,
            notch_depth: 0.02,
            depth_from_damping: false,
        }
    }
}

impl NotchDesign {
    /// The depth a of a notch on a mode of identified damping `zeta` (None: not yet fitted),
    /// [`Self::depth_from_damping`]: ζ̂ / ξ, never deeper than `notch_depth`, at most 0.9.
    ///
    /// The notch's zeros then have the mode's damping: eq 22's numerator
    /// s² + 2ξaω s + ω² with ξ·a = ζ̂.
    /// ```
    /// use shaketable_dsp::design::NotchDesign;
    /// let d = NotchDesign { xi: 0.7, depth_from_damping: true, ..NotchDesign::default() };
    /// assert!((d.depth_for(Some(0.035)) - 0.05).abs() < 1e-12);
    /// assert!((0.7 * d.depth_for(Some(0.035)) - 0.035).abs() < 1e-12);
    /// assert_eq!(d.depth_for(None), d.notch_depth);
    /// assert_eq!(d.depth_for(Some(1e-4)), d.notch_depth); // never deeper than configured
    /// let fixed = NotchDesign::default();
    /// assert_eq!(fixed.depth_for(Some(0.035)), fixed.notch_depth);
    /// ```
    pub fn depth_for(&self, zeta: Option<f64>) -> f64 {
        match zeta {
            Some(z) if self.depth_from_damping && z.is_finite() && z > 0.0 => {
                (z / self.xi).clamp(self.notch_depth, 0.9)
            }
            _ => self.notch_depth,
        }
    }
}

/// Eq 33: Ω_c² = (1 − λ*)/(1 + λ*).
///
/// With λ* = cos ω_cT (eq 30) this is the prewarped centre tan(ω_cT/2):
/// ```
/// use shaketable_dsp::design::omega_c_from_lambda;
/// let w_t = std::f64::consts::TAU * 40.0 / 10_000.0;
/// assert!((omega_c_from_lambda(w_t.cos()) - (w_t / 2.0).tan()).abs() < 1e-12);
/// ```
pub fn omega_c_from_lambda(lambda: f64) -> f64 {
    ((1.0 - lambda) / (1.0 + lambda)).sqrt()
}

/// Eq 22: the notch of width ξ and depth a at prewarped centre Ω_c = tan(ω_c T/2).
///
/// Its gain is a at the centre and 1 at DC:
/// ```
/// use shaketable_dsp::{biquad::response, design::notch_eq22};
/// let (f_c, t) = (40.0, 1e-4);
/// let c = notch_eq22((std::f64::consts::PI * f_c * t).tan(), 0.08, 0.02);
/// assert!((response(&c, f_c, t).0 - 0.02).abs() < 1e-9);
/// assert!((response(&c, 0.0, t).0 - 1.0).abs() < 1e-12);
/// ```
pub fn notch_eq22(omega_c: f64, xi: f64, a: f64) -> BiquadCoeffs {
    let o2 = omega_c * omega_c;
    let den = 1.0 + 2.0 * xi * omega_c + o2;
    BiquadCoeffs {
        alpha2: (1.0 + 2.0 * xi * a * omega_c + o2) / den,
        alpha1: 2.0 * (o2 - 1.0) / den,
        alpha0: (1.0 - 2.0 * xi * a * omega_c + o2) / den,
        beta1: 2.0 * (o2 - 1.0) / den,
        beta0: (1.0 - 2.0 * xi * omega_c + o2) / den,
    }
}

/// Eq 34: the notch coefficients straight from λ*, width ξ and depth a; they keep eq 34's
/// identity α₂ + α₀ = 1 + β₀.
///
/// ```
/// use shaketable_dsp::design::notch_eq34;
/// let c = notch_eq34(0.9, 0.08, 0.02);
/// assert!((c.alpha2 + c.alpha0 - (1.0 + c.beta0)).abs() < 1e-15);
/// assert_eq!(c.alpha1, c.beta1);
/// ```
pub fn notch_eq34(lambda: f64, xi: f64, a: f64) -> BiquadCoeffs {
    let r = (1.0 - lambda * lambda).max(0.0).sqrt();
    let den = 1.0 + xi * r;
    BiquadCoeffs {
        alpha2: (1.0 + xi * a * r) / den,
        alpha1: -2.0 * lambda / den,
        alpha0: (1.0 - xi * a * r) / den,
        beta1: -2.0 * lambda / den,
        beta0: (1.0 - xi * r) / den,
    }
}

/// A band-pass biquad (constant 0 dB peak) centred at `f_hz` with quality `q` (RBJ cookbook).
///
/// ```
/// use shaketable_dsp::{biquad::response, design::bandpass};
/// let c = bandpass(40.0, 2.0, 1e-4);
/// let (mag, phase) = response(&c, 40.0, 1e-4);
/// assert!((mag - 1.0).abs() < 1e-9 && phase.abs() < 1e-9);
/// ```
pub fn bandpass(f_hz: f64, q: f64, period_s: f64) -> BiquadCoeffs {
    let w = core::f64::consts::TAU * f_hz * period_s;
    let alpha = w.sin() / (2.0 * q);
    let a0 = 1.0 + alpha;
    BiquadCoeffs {
        alpha2: alpha / a0,
        alpha1: 0.0,
        alpha0: -alpha / a0,
        beta1: -2.0 * w.cos() / a0,
        beta0: (1.0 - alpha) / a0,
    }
}

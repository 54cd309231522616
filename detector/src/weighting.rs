//! The input weighting: which motion's response peaks the trackers look for.

use serde::{Deserialize, Serialize};

/// Which motion the trackers look at: the acceleration is weighted by (ω_ref/jω)ⁿ so that
/// the peaks they find are those of the table's displacement (n = 2) or velocity (n = 1)
/// response — the shape the tracking loop sees (eq 35's TVC tracks displacement; the
/// valve-controlled actuator integrates its drive into velocity).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputWeighting {
    /// The measured acceleration as it is.
    Acceleration,
    /// One integration: velocity response peaks.
    Velocity,
    /// Two integrations: displacement response peaks.
    Displacement,
}

impl InputWeighting {
    /// n, the number of integrations; the plant's truth uses derivative order 2 − n.
    pub fn integrations(self) -> i32 {
        match self {
            Self::Acceleration => 0,
            Self::Velocity => 1,
            Self::Displacement => 2,
        }
    }
}

/// Leaky integrators that realise the weighting: one-pole low-passes at 5 Hz scaled so that
/// each is about ω_ref/jω (ω_ref = 2π·50 Hz) in the band. The pole is high enough that the
/// start-up transient dies in 0.1 s; the trackers divide out the exact difference between
/// this filter and the ideal (ω_ref/ω)ⁿ at each tone ([`Weighting::power_correction`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighting {
    n: usize,
    k: f64,
    gain: f64,
    period_s: f64,
    y: [f64; 2],
}

const WEIGHT_POLE_HZ: f64 = 5.0;
const WEIGHT_REF_HZ: f64 = 50.0;

impl Weighting {
    /// The weighting `w` at `period_s`.
    pub fn new(w: InputWeighting, period_s: f64) -> Self {
        let k = 1.0 - (-core::f64::consts::TAU * WEIGHT_POLE_HZ * period_s).exp();
        Self {
            n: w.integrations() as usize,
            k,
            gain: WEIGHT_REF_HZ / WEIGHT_POLE_HZ,
            period_s,
            y: [0.0; 2],
        }
    }

    /// |ideal|² / |actual|² at `f_hz`, ideal = (ω_ref/ω)ⁿ, actual = (g k/(1 − (1−k)z⁻¹))ⁿ.
    pub fn power_correction(&self, f_hz: f64) -> f64 {
        let w = core::f64::consts::TAU * f_hz * self.period_s;
        let p = 1.0 - self.k;
        let actual = (self.gain * self.k).powi(2) / (1.0 - 2.0 * p * w.cos() + p * p);
        let ideal = (WEIGHT_REF_HZ / f_hz).powi(2);
        (ideal / actual).powi(self.n as i32)
    }

    /// ideal / actual at `f_hz` as a complex ratio (what multiplies a measured response to
    /// give the ideally weighted one); |·|² is [`Self::power_correction`].
    pub fn correction(&self, f_hz: f64) -> nalgebra::Complex<f64> {
        use nalgebra::Complex;
        let w = core::f64::consts::TAU * f_hz * self.period_s;
        let p = 1.0 - self.k;
        let z_inv = Complex::from_polar(1.0, -w);
        let actual = Complex::new(self.gain * self.k, 0.0) / (Complex::new(1.0, 0.0) - z_inv * p);
        let ideal = Complex::new(0.0, -WEIGHT_REF_HZ / f_hz);
        (ideal / actual).powi(self.n as i32)
    }

    /// The ideal weighting (−jω_ref/ω)ⁿ at `f_hz`: a tracker's response H is this times
    /// the plant's acceleration over drive.
    pub fn ideal(&self, f_hz: f64) -> nalgebra::Complex<f64> {
        nalgebra::Complex::new(0.0, -WEIGHT_REF_HZ / f_hz).powi(self.n as i32)
    }

    #[inline]
    pub(crate) fn apply(&mut self, x: f64) -> f64 {
        let mut v = x;
        for y in self.y[..self.n].iter_mut() {
            *y += self.k * (v - *y);
            v = *y * self.gain;
        }
        v
    }
}

//! The input filter of eq 1: reference acceleration r → displacement reference d_r,
//! G_re = K_u / (s² + v₀ s + d₀), d₀ = ω₀², v₀ = 2ζ₀ω₀, discretised exactly with r held
//! over each period (zero-order hold). It yields a_r, v_r and d_r consistently: v_r = ḋ_r and
//! a_r = K_u r − v₀ v_r − d₀ d_r.
//!
//! Units: the paper writes ω₀ = 0.4 without a unit; as the "starting frequency of
//! acceleration control" it is the corner below which displacement is no longer asked for,
//! and shaking-table input filters sit at a few tenths of a hertz, so ω₀ is taken as
//! 2π · 0.4 rad/s (`omega0_hz = 0.4`). With K_u = 1 the filter passes acceleration unchanged
//! well above the corner (a_r → r) and high-passes it below, so d_r stays bounded.

use nalgebra::{Matrix2, Matrix3, Vector2};
use serde::{Deserialize, Serialize};

/// Parameters of eq 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputFilterConfig {
    /// ω₀ / 2π, Hz (paper: 0.4).
    pub omega0_hz: f64,
    /// ζ₀ (paper: 0.6).
    pub zeta0: f64,
    /// Acceleration gain K_u.
    pub ku: f64,
}

impl Default for InputFilterConfig {
    fn default() -> Self {
        Self {
            omega0_hz: 0.4,
            zeta0: 0.6,
            ku: 1.0,
        }
    }
}

/// The three reference signals at one cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reference3 {
    /// a_r, m/s².
    pub a_m_s2: f64,
    /// v_r, m/s.
    pub v_m_s: f64,
    /// d_r, m.
    pub d_m: f64,
}

/// The discretised filter and its state.
#[derive(Debug, Clone)]
pub struct InputFilter {
    phi: Matrix2<f64>,
    gamma: Vector2<f64>,
    x: Vector2<f64>,
    d0: f64,
    v0: f64,
    ku: f64,
}

impl InputFilter {
    /// Discretises eq 1 at `period_s` (validated by the caller).
    pub fn new(cfg: &InputFilterConfig, period_s: f64) -> Self {
        let w0 = core::f64::consts::TAU * cfg.omega0_hz;
        let (d0, v0) = (w0 * w0, 2.0 * cfg.zeta0 * w0);
        let mut m = Matrix3::zeros();
        m[(0, 1)] = period_s;
        m[(1, 0)] = -d0 * period_s;
        m[(1, 1)] = -v0 * period_s;
        m[(1, 2)] = cfg.ku * period_s;
        let e = m.exp();
        Self {
            phi: e.fixed_view::<2, 2>(0, 0).into_owned(),
            gamma: e.fixed_view::<2, 1>(0, 2).into_owned(),
            x: Vector2::zeros(),
            d0,
            v0,
            ku: cfg.ku,
        }
    }

    /// Takes r(k) and returns (a_r, v_r, d_r) at t = kT; the state moves on to k + 1.
    #[inline]
    pub fn step(&mut self, r_m_s2: f64) -> Reference3 {
        let (d, v) = (self.x[0], self.x[1]);
        let out = Reference3 {
            a_m_s2: self.ku * r_m_s2 - self.v0 * v - self.d0 * d,
            v_m_s: v,
            d_m: d,
        };
        self.x = self.phi * self.x + self.gamma * r_m_s2;
        out
    }
}

//! Three-variable control (TVC): feedforward eq 2 on (d_r, v_r, a_r), feedback eq 3 on the
//! measured (d_f, v_f, a_f), with the velocity v_f blended from displacement (low band) and
//! acceleration (high band) by a complementary filter.

use serde::{Deserialize, Serialize};

use crate::input_filter::Reference3;

/// Gains of eqs 2 and 3, in drive units (normalised valve command) per m, m/s and m/s².
/// Defaults are for the default `paper-eq35` plant (see [`TvcConfig::for_hydraulic`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TvcConfig {
    /// K_dr, per m.
    pub kdr: f64,
    /// K_vr, per m/s.
    pub kvr: f64,
    /// K_ar, per m/s².
    pub kar: f64,
    /// K_df, per m.
    pub kdf: f64,
    /// K_vf, per m/s.
    pub kvf: f64,
    /// K_af, per m/s².
    pub kaf: f64,
    /// Crossover of the velocity blend, Hz: below it v_f comes from displacement, above
    /// from integrated acceleration.
    pub velocity_crossover_hz: f64,
}

impl Default for TvcConfig {
    /// For `paper-eq35`: eq 35 is already the position-controlled table with unit DC gain
    /// and 0.1 m per unit drive, so pure displacement feedforward K_dr = 1/0.1 tracks at low
    /// frequency; no outer feedback, so the loop is stable and shows the plant's resonances.
    fn default() -> Self {
        Self {
            kdr: 10.0,
            kvr: 0.0,
            kar: 0.0,
            kdf: 0.0,
            kvf: 0.0,
            kaf: 0.0,
            velocity_crossover_hz: 5.0,
        }
    }
}

impl TvcConfig {
    /// The `hydraulic` preset: a loop tuned for bandwidth that only the adaptive notch makes
    /// stable. On the default hydraulic plant (K_q = 2e-3 m³/s/A, A = 1.9e-3 m², rated
    /// current 0.3 A, valve 150 Hz, ζ 0.7, oil column 84 Hz):
    /// - feedforward as [`TvcConfig::for_hydraulic_gentle`] (K_vr cancels the actuator's
    ///   integrator, K_ar the valve's lag), K_dr = K_df;
    /// - K_df = 300 /m closes the displacement loop at about 15 Hz (a feedback bandwidth of
    ///   15.3 Hz, 7× the gentle tuning's 2.1 Hz);
    /// - K_vf = 1 s/m and K_af = 1e-3 s²/m shape its phase below the oil column.
    ///
    /// Chosen with `shaketable margins` over a grid (K_df 150–600, K_vf 0–2, K_af 0–3e-3,
    /// notch ξ 0.08–0.25): without notches the 84 Hz mode crosses −180° above 0 dB (gain
    /// margin −5.2 dB, unstable); with the detector's notch (ξ 0.25, the preset's) the gain
    /// margin is 10.4 dB and the phase margin 94°.
    pub fn for_hydraulic() -> Self {
        Self {
            kdr: 300.0,
            kdf: 300.0,
            kvf: 1.0,
            kaf: 1.0e-3,
            ..Self::for_hydraulic_gentle()
        }
    }

    /// The `hydraulic-gentle` preset (the earlier `hydraulic` tuning):
    /// - K_vr = A / (K_q I_rated) = 3.17 s/m cancels the actuator's integrator;
    /// - K_ar = K_vr · 2ζ_sv/ω_sv = 4.7e-3 s²/m cancels the valve's first-order lag;
    /// - K_dr = K_df = 40 /m closes a displacement loop with crossover
    ///   K_df · K_q I_rated / A / 2π ≈ 2 Hz, far below the 84 Hz mode, so the loop hardly
    ///   moves the modes. Stable without notches (gain margin 17 dB); it shows the resonance.
    pub fn for_hydraulic_gentle() -> Self {
        let kvr = 1.9e-3 / (2e-3 * 0.3);
        Self {
            kdr: 40.0,
            kvr,
            kar: kvr * 2.0 * 0.7 / (core::f64::consts::TAU * 150.0),
            kdf: 40.0,
            kvf: 0.0,
            kaf: 0.0,
            velocity_crossover_hz: 5.0,
        }
    }
}

/// Complementary velocity estimate: v̂ = α (v̂ + a T) + (1 − α) Δd / T, α = τ/(τ + T).
#[derive(Debug, Clone, Default)]
pub struct VelocityBlend {
    alpha: f64,
    period_s: f64,
    v: f64,
    last_d: Option<f64>,
}

impl VelocityBlend {
    /// A blend with crossover `crossover_hz` at `period_s`.
    pub fn new(crossover_hz: f64, period_s: f64) -> Self {
        let tau = 1.0 / (core::f64::consts::TAU * crossover_hz);
        Self {
            alpha: tau / (tau + period_s),
            period_s,
            v: 0.0,
            last_d: None,
        }
    }

    /// One update from displacement `d_m` and acceleration `a_m_s2`; returns v̂, m/s.
    #[inline]
    pub fn update(&mut self, d_m: f64, a_m_s2: f64) -> f64 {
        let dv = match self.last_d {
            Some(last) => (d_m - last) / self.period_s,
            None => 0.0,
        };
        self.last_d = Some(d_m);
        self.v = self.alpha * (self.v + a_m_s2 * self.period_s) + (1.0 - self.alpha) * dv;
        self.v
    }
}

/// Eq 2 minus eq 3: u = G_r(ref) − G_f(meas). `advance_s` shifts the reference ahead by the
/// notch cascade's low-frequency delay (Taylor: d_r + τ v_r + τ²a_r/2, v_r + τ a_r).
#[inline]
pub fn tvc_output(
    g: &TvcConfig,
    r: &Reference3,
    advance_s: f64,
    d_m: f64,
    v_m_s: f64,
    a_m_s2: f64,
) -> f64 {
    let t = advance_s;
    let d_r = r.d_m + t * r.v_m_s + 0.5 * t * t * r.a_m_s2;
    let v_r = r.v_m_s + t * r.a_m_s2;
    let feedforward = g.kdr * d_r + g.kvr * v_r + g.kar * r.a_m_s2;
    let feedback = g.kdf * d_m + g.kvf * v_m_s + g.kaf * a_m_s2;
    feedforward - feedback
}

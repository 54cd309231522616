//! Three-variable control (TVC): feedforward eq 2 on (d_r, v_r, a_r), feedback eq 3 on the
//! measured (d_f, v_f, a_f), with the velocity v_f blended from displacement (low band) and
//! acceleration (high band) by a complementary filter, and optionally the displacement d_f
//! itself blended the same way ([`DisplacementBlend`]).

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
    /// Crossover of the displacement blend, Hz: below it d_f is the LVDT, above it doubly
    /// integrated acceleration ([`DisplacementBlend`]); 0 feeds the LVDT back alone.
    pub displacement_crossover_hz: f64,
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
            displacement_crossover_hz: 0.0,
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
    /// - K_vf = 1 s/m and K_af = 1e-3 s²/m shape its phase below the oil column;
    /// - the displacement fed back is blended at 3 Hz ([`DisplacementBlend`]): through
    ///   K_df = 300 the LVDT's white noise (1 µm rms) alone moved the table by 0.0125 m/s² rms
    ///   with the reference off (2.3 % of El Centro's rms at 0.3 g); above 3 Hz the
    ///   accelerometer's noise, doubly integrated, is far smaller. With exact sensors the
    ///   blend equals the displacement, so the loop's margins are those of the LVDT loop.
    ///
    /// Chosen with `shaketable margins` over a grid (K_df 150–600, K_vf 0–2, K_af 0–3e-3,
    /// notch ξ 0.08–0.25): without notches the 84 Hz mode crosses −180° above 0 dB (gain
    /// margin −5.2 dB, unstable); with the detector's notch (ξ 0.25, the preset's) the gain
    /// margin is 10.1 dB and the phase margin 94° (10.8 dB with the LVDT alone: the
    /// blend's d̂/d is 0.9998 at 81 Hz, and the difference is the notch the detector
    /// converged to, 84.07 Hz against 83.78 with the LVDT alone (the peak is at 84.10), with
    /// the phase crossover on its flank).
    pub fn for_hydraulic() -> Self {
        Self {
            kdr: 300.0,
            kdf: 300.0,
            kvf: 1.0,
            kaf: 1.0e-3,
            displacement_crossover_hz: 3.0,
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
            displacement_crossover_hz: 3.0,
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

/// Damping of the displacement blend's error dynamics (Butterworth).
pub const DISPLACEMENT_BLEND_ZETA: f64 = core::f64::consts::FRAC_1_SQRT_2;

/// Complementary displacement estimate: a second-order observer that integrates the
/// measured acceleration twice and is pulled to the LVDT with error poles at
/// s = ω_c(−ζ ± j√(1 − ζ²)) (ζ = [`DISPLACEMENT_BLEND_ZETA`]), mapped to z = e^{sT}.
///
/// Per cycle, with a taken as linear between samples (exact for such a, so d̂ = d for exact
/// sensors):
/// - predict d⁻ = d̂ + T v̂ + T²(a_{k−1}/3 + a_k/6), v⁻ = v̂ + T(a_{k−1} + a_k)/2;
/// - correct with e = d_k − d⁻: d̂ = d⁻ + l₁ e, v̂ = v⁻ + l₂ e / T,
///
/// where z² − (2 − l₁ − l₂) z + (1 − l₁) is the pole polynomial. In continuous terms
/// d̂ = (2ζω_c s + ω_c²)/(s² + 2ζω_c s + ω_c²) · d + 1/(s² + 2ζω_c s + ω_c²) · a: the LVDT's
/// noise is low-passed at ω_c, the accelerometer's falls as 1/ω² above it. An accelerometer
/// bias b offsets d̂ by b/ω_c² (28 µm for 0.01 m/s² at 3 Hz).
#[derive(Debug, Clone, Default)]
pub struct DisplacementBlend {
    /// (l₁, l₂); None: the LVDT alone.
    gains: Option<(f64, f64)>,
    period_s: f64,
    d: f64,
    v: f64,
    last_a: Option<f64>,
}

impl DisplacementBlend {
    /// A blend with crossover `crossover_hz` (≤ 0: the LVDT alone) at `period_s`.
    pub fn new(crossover_hz: f64, period_s: f64) -> Self {
        let gains = (crossover_hz > 0.0).then(|| {
            let w = core::f64::consts::TAU * crossover_hz;
            let zeta = DISPLACEMENT_BLEND_ZETA;
            let r = (-zeta * w * period_s).exp();
            let wd = w * (1.0 - zeta * zeta).sqrt();
            let l1 = 1.0 - r * r;
            let l2 = 2.0 - l1 - 2.0 * r * (wd * period_s).cos();
            (l1, l2)
        });
        Self {
            gains,
            period_s,
            ..Self::default()
        }
    }

    /// (l₁, l₂) of the correction; None for the LVDT alone.
    pub fn gains(&self) -> Option<(f64, f64)> {
        self.gains
    }

    /// One update from displacement `d_m` and acceleration `a_m_s2`; returns d̂, m.
    #[inline]
    pub fn update(&mut self, d_m: f64, a_m_s2: f64) -> f64 {
        let Some((l1, l2)) = self.gains else {
            return d_m;
        };
        let Some(a0) = self.last_a.replace(a_m_s2) else {
            self.d = d_m;
            self.v = 0.0;
            return d_m;
        };
        let t = self.period_s;
        let d_pred = self.d + t * self.v + t * t * (a0 / 3.0 + a_m_s2 / 6.0);
        let v_pred = self.v + 0.5 * t * (a0 + a_m_s2);
        let e = d_m - d_pred;
        self.d = d_pred + l1 * e;
        self.v = v_pred + l2 * e / t;
        self.d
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

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    const T: f64 = 1e-4;

    /// Standard normal samples (xorshift64* and Box–Muller), independent of the plant's.
    fn gaussian(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        let mut next = move || {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            ((s.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        move || (-2.0 * next().ln()).sqrt() * (TAU * next()).cos()
    }

    #[test]
    fn with_exact_sensors_the_blend_is_the_displacement() {
        for f_hz in [0.5, 3.0, 15.0, 84.0, 300.0] {
            let w = TAU * f_hz;
            let amp_m = 1e-3;
            let mut b = DisplacementBlend::new(3.0, T);
            let mut worst = 0.0f64;
            for k in 0..40_000 {
                let t = k as f64 * T;
                let d = amp_m * (w * t).sin() + 2e-3;
                let a = -amp_m * w * w * (w * t).sin();
                let e = (b.update(d, a) - d).abs();
                if t > 2.0 {
                    worst = worst.max(e);
                }
            }
            // Linear-between-samples acceleration is exact to (ωT)²/12 of the motion.
            let bound = amp_m * (1e-9 + (w * T).powi(2) / 12.0);
            assert!(worst < bound, "{f_hz} Hz: {worst:e} ≥ {bound:e}");
        }
    }

    #[test]
    fn the_sensors_noise_passes_as_the_closed_form_says() {
        let (fc, zeta) = (3.0, DISPLACEMENT_BLEND_ZETA);
        let w = TAU * fc;
        let n = 2_000_000;
        // LVDT noise σ through (2ζω s + ω²)/(s² + 2ζω s + ω²): variance σ² T ω (1 + 4ζ²)/(4ζ).
        let mut g = gaussian(7);
        let mut b = DisplacementBlend::new(fc, T);
        let var: f64 = (0..n).map(|_| b.update(g(), 0.0).powi(2)).sum::<f64>() / n as f64;
        let expect = T * w * (1.0 + 4.0 * zeta * zeta) / (4.0 * zeta);
        assert!(
            (var / expect - 1.0).abs() < 0.05,
            "LVDT: {var:e} vs {expect:e}"
        );
        // Accelerometer noise σ through 1/(s² + 2ζω s + ω²): variance σ² T / (4ζω³).
        let mut g = gaussian(8);
        let mut b = DisplacementBlend::new(fc, T);
        let var: f64 = (0..n).map(|_| b.update(0.0, g()).powi(2)).sum::<f64>() / n as f64;
        let expect = T / (4.0 * zeta * w.powi(3));
        assert!(
            (var / expect - 1.0).abs() < 0.05,
            "accel: {var:e} vs {expect:e}"
        );
        // Off: the LVDT alone.
        let mut off = DisplacementBlend::new(0.0, T);
        assert_eq!(off.update(0.25, 9.0), 0.25);
        assert!(off.gains().is_none());
    }
}

//! The loop linearised and sampled, as functions of z: the plant at rest driven through the
//! zero-order hold (eq 12 for the hydraulic model, the configured G(s) otherwise,
//! [`plant_sim::Plant::sampled_response`]), the velocity blend, the TVC feedback (eq 3), the
//! notch cascade (eq 21). Broken at the valve, the loop gain is
//!
//! L(z) = N(z) · [K_df D̂(z) + K_vf V̂(z) + K_af A(z)],
//!
//! with D, A the sampled displacement and acceleration per unit drive, D̂ the displacement
//! blend's response to them ([`displacement_blend`]; D itself without the blend) and
//! V̂ = [(1 − α)(1 − z⁻¹)/T · D̂ + α T A] / (1 − α z⁻¹) the velocity blend. The closed-loop
//! acceleration per reference acceleration is T_a = A N G_ff / (1 + L), with the
//! feedforward of eq 2 on (d_r, v_r, a_r) = (a_r/s², a_r/s, a_r), advanced by the cascade's
//! delay as the controller does.

use nalgebra::Complex;
use plant_sim::Plant;
use protocol::BiquadCoeffs;

use shaketable_bench::config::RunConfig;

type C = Complex<f64>;

/// The linearised loop of one configuration with one notch set.
#[derive(Debug, Clone)]
pub struct LinearLoop {
    plant: Plant,
    tvc: controller::tvc::TvcConfig,
    period_s: f64,
    alpha: f64,
    /// The displacement blend's (l₁, l₂), if on.
    blend: Option<(f64, f64)>,
    sections: Vec<BiquadCoeffs>,
    advance_s: f64,
}

impl LinearLoop {
    /// The loop of `cfg` with the notch `sections` (empty: without notches).
    pub fn new(cfg: &RunConfig, sections: &[BiquadCoeffs]) -> anyhow::Result<Self> {
        let mut plant_cfg = cfg.plant.clone();
        plant_cfg.schedule.clear();
        plant_cfg.faults.clear();
        let plant = Plant::new(&plant_cfg, cfg.rate_hz)?;
        let period_s = 1.0 / cfg.rate_hz;
        let tau = 1.0 / (core::f64::consts::TAU * cfg.controller.tvc.velocity_crossover_hz);
        let advance_s = if cfg.controller.compensate_notch_delay {
            sections
                .iter()
                .map(dsp::biquad::dc_group_delay_samples)
                .sum::<f64>()
                * period_s
        } else {
            0.0
        };
        Ok(Self {
            plant,
            tvc: cfg.controller.tvc,
            period_s,
            alpha: tau / (tau + period_s),
            blend: controller::tvc::DisplacementBlend::new(
                cfg.controller.tvc.displacement_crossover_hz,
                period_s,
            )
            .gains(),
            sections: sections.to_vec(),
            advance_s,
        })
    }

    /// Loop period T, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The notch sections in the loop.
    pub fn sections(&self) -> &[BiquadCoeffs] {
        &self.sections
    }

    /// z = e^{j 2π f T}.
    pub fn z_of(&self, f_hz: f64) -> C {
        C::from_polar(1.0, core::f64::consts::TAU * f_hz * self.period_s)
    }

    /// The cascade N(z).
    pub fn notches(&self, z: C) -> C {
        let zi = z.inv();
        self.sections.iter().fold(C::new(1.0, 0.0), |acc, c| {
            let num = c.alpha2 + zi * (c.alpha1 + zi * c.alpha0);
            let den = 1.0 + zi * (c.beta1 + zi * c.beta0);
            acc * num / den
        })
    }

    /// The sampled displacement and acceleration per unit drive at z.
    pub fn plant_response(&self, z: C) -> (C, C) {
        self.plant.sampled_response_z(z)
    }

    /// The feedback of eq 3 per unit drive, F(z) (the loop without the cascade).
    pub fn feedback(&self, z: C) -> C {
        let (d, a) = self.plant_response(z);
        let zi = z.inv();
        let t = self.period_s;
        let d = match self.blend {
            Some(gains) => displacement_blend(gains, t, zi, d, a),
            None => d,
        };
        let v = ((1.0 - self.alpha) * (1.0 - zi) / t * d + self.alpha * t * a)
            / (1.0 - self.alpha * zi);
        self.tvc.kdf * d + self.tvc.kvf * v + self.tvc.kaf * a
    }

    /// The loop gain broken at the valve, L(z) = N(z) F(z).
    pub fn loop_gain(&self, z: C) -> C {
        self.notches(z) * self.feedback(z)
    }

    /// The closed-loop table acceleration per reference acceleration a_r at `f_hz`.
    pub fn tracking(&self, f_hz: f64) -> C {
        let z = self.z_of(f_hz);
        let (_, a) = self.plant_response(z);
        let s = C::new(0.0, core::f64::consts::TAU * f_hz);
        let tau = self.advance_s;
        let g = &self.tvc;
        let ff =
            g.kdr * (1.0 / (s * s) + tau / s + 0.5 * tau * tau) + g.kvr * (1.0 / s + tau) + g.kar;
        a * self.notches(z) * ff / (1.0 + self.loop_gain(z))
    }

    /// Closed-loop poles outside the unit circle, by the argument principle: with every
    /// open-loop pole inside |z| = ρ (ρ = 1 + 1e-9: the actuator's integrator at z = 1 is
    /// inside), the zeros of 1 + L(z) outside it number −(winding of 1 + L(ρ e^{jθ}),
    /// θ: 0 → 2π) / 2π; by conjugate symmetry, the phase change over θ ∈ [0, π] over π.
    /// The phase is followed with bisection wherever it turns faster than 0.3 rad a step.
    pub fn unstable_poles(&self) -> i64 {
        let rho = 1.0 + 1e-9;
        let f = |theta: f64| 1.0 + self.loop_gain(C::from_polar(rho, theta));
        // A geometric grid toward θ = 0, where an integrator turns the phase fastest.
        let mut grid: Vec<f64> = (0..=400)
            .map(|i| 1e-12 * (core::f64::consts::PI / 1e-12).powf(i as f64 / 400.0))
            .collect();
        grid.insert(0, 0.0);
        let mut total = 0.0;
        for w in grid.windows(2) {
            total += phase_change(&f, w[0], w[1], f(w[0]), f(w[1]), 0);
        }
        (-total / core::f64::consts::PI).round() as i64
    }
}

/// The unwrapped phase change of `f` from `a` to `b` (values `fa`, `fb`), bisecting where a
/// step turns more than 0.3 rad.
fn phase_change(f: &impl Fn(f64) -> C, a: f64, b: f64, fa: C, fb: C, depth: u32) -> f64 {
    let d = (fb / fa).arg();
    if d.abs() < 0.3 || depth > 40 {
        return d;
    }
    let m = 0.5 * (a + b);
    let fm = f(m);
    phase_change(f, a, m, fa, fm, depth + 1) + phase_change(f, m, b, fm, fb, depth + 1)
}

/// Gain and phase margins of a loop gain sampled on an increasing frequency grid.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Margins {
    /// −20 log₁₀ |L| at the phase crossover nearest instability, dB (None: no crossover).
    pub gain_margin_db: Option<f64>,
    /// Where, Hz.
    pub phase_crossover_hz: Option<f64>,
    /// 180° + ∠L at the gain crossover with the least margin, deg (None: |L| never 1).
    pub phase_margin_deg: Option<f64>,
    /// Where, Hz.
    pub gain_crossover_hz: Option<f64>,
}

/// The response d̂ of [`controller::tvc::DisplacementBlend`] with gains (l₁, l₂) to the
/// displacement `d` and acceleration `a` at z⁻¹ = `zi`. Its two equations, with
/// c_d = T²(z⁻¹/3 + 1/6) a, c_v = T(1 + z⁻¹)/2 a and the prediction
/// d⁻ = z⁻¹ d̂ + T z⁻¹ v̂ + c_d:
/// d̂ = (1 − l₁) d⁻ + l₁ d, v̂ = z⁻¹ v̂ + c_v + l₂/T (d − d⁻), solved by Cramer's rule.
pub fn displacement_blend((l1, l2): (f64, f64), t: f64, zi: C, d: C, a: C) -> C {
    let c_d = t * t * (zi / 3.0 + 1.0 / 6.0) * a;
    let c_v = t * 0.5 * (1.0 + zi) * a;
    // [m11 m12; m21 m22] [d̂; v̂] = [r1; r2]
    let m11 = 1.0 - (1.0 - l1) * zi;
    let m12 = -(1.0 - l1) * t * zi;
    let r1 = (1.0 - l1) * c_d + l1 * d;
    let m21 = l2 / t * zi;
    let m22 = 1.0 - zi + l2 * zi;
    let r2 = c_v + l2 / t * (d - c_d);
    (r1 * m22 - m12 * r2) / (m11 * m22 - m12 * m21)
}

/// The margins of `l` sampled at `f_hz` (interpolated linearly in log f between samples).
pub fn margins(f_hz: &[f64], l: &[C]) -> Margins {
    let mut m = Margins::default();
    for i in 1..f_hz.len().min(l.len()) {
        let (a, b) = (l[i - 1], l[i]);
        let lerp = |u: f64| {
            let (fa, fb) = (f_hz[i - 1].ln(), f_hz[i].ln());
            (fa + u * (fb - fa)).exp()
        };
        // Phase crossover: L crosses the negative real axis.
        if (a.im > 0.0) != (b.im > 0.0) && a.re + b.re < 0.0 {
            let u = a.im / (a.im - b.im);
            let mag = a.norm() + u * (b.norm() - a.norm());
            let gm = -20.0 * mag.log10();
            if m.gain_margin_db.is_none_or(|g| gm < g) {
                m.gain_margin_db = Some(gm);
                m.phase_crossover_hz = Some(lerp(u));
            }
        }
        // Gain crossover: |L| crosses 1.
        let (ma, mb) = (a.norm().ln(), b.norm().ln());
        if (ma > 0.0) != (mb > 0.0) {
            let u = ma / (ma - mb);
            let x = a + (b - a) * u;
            let pm = 180.0 + x.arg().to_degrees();
            let pm = if pm > 180.0 { pm - 360.0 } else { pm };
            if m.phase_margin_deg.is_none_or(|p| pm < p) {
                m.phase_margin_deg = Some(pm);
                m.gain_crossover_hz = Some(lerp(u));
            }
        }
    }
    m
}

/// The first frequency above `from_hz` where |T| falls below −3 dB (None: |T| is below
/// −3 dB where the band starts, or does not fall in `f_hz`).
pub fn bandwidth_hz(f_hz: &[f64], t: &[C], from_hz: f64) -> Option<f64> {
    let limit = 0.5f64.sqrt();
    let first = f_hz.iter().position(|f| *f > from_hz)?;
    if t.get(first)?.norm() < limit {
        return None;
    }
    for i in first.max(1)..f_hz.len().min(t.len()) {
        let (a, b) = (t[i - 1].norm(), t[i].norm());
        if a >= limit && b < limit {
            let u = (a - limit) / (a - b);
            return Some(f_hz[i - 1] + u * (f_hz[i] - f_hz[i - 1]));
        }
    }
    None
}

/// `n` frequencies from `lo` to `hi`, log-spaced.
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1).max(1) as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second-order plant ω²/(s² + 2ζωs + ω²) under proportional gain k with a delay of
    /// τ: closed forms for the margins.
    #[test]
    fn margins_of_a_second_order_loop_with_delay_match_the_closed_form() {
        let (w0, zeta, k, tau) = (core::f64::consts::TAU * 10.0, 0.2, 3.0, 0.01);
        let l_of = |f: f64| {
            let s = C::new(0.0, core::f64::consts::TAU * f);
            k * w0 * w0 / (s * s + 2.0 * zeta * w0 * s + w0 * w0) * (-s * tau).exp()
        };
        let f = log_grid(0.1, 1000.0, 20_000);
        let l: Vec<C> = f.iter().map(|f| l_of(*f)).collect();
        let m = margins(&f, &l);
        // Gain crossover: |L| = 1 solved by bisection on the closed form of |L|.
        let mag = |f: f64| l_of(f).norm();
        let (mut lo, mut hi) = (10.0, 100.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mag(mid) > 1.0 { lo = mid } else { hi = mid }
        }
        let wc = core::f64::consts::TAU * lo;
        let phase = -(2.0 * zeta * w0 * wc).atan2(w0 * w0 - wc * wc) - wc * tau;
        let pm = 180.0 + phase.to_degrees();
        assert!(
            (m.phase_margin_deg.unwrap() - pm).abs() < 0.01,
            "{m:?} vs {pm}"
        );
        assert!((m.gain_crossover_hz.unwrap() - lo).abs() < 0.01);
        // Phase crossover: the phase reaches −180° where atan2(...) + ω τ = π.
        let ph = |f: f64| {
            let w = core::f64::consts::TAU * f;
            (2.0 * zeta * w0 * w).atan2(w0 * w0 - w * w) + w * tau - core::f64::consts::PI
        };
        let (mut lo, mut hi) = (10.0, 100.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if ph(mid) < 0.0 { lo = mid } else { hi = mid }
        }
        let gm = -20.0 * mag(lo).log10();
        assert!(
            (m.gain_margin_db.unwrap() - gm).abs() < 0.01,
            "{m:?} vs {gm}"
        );
    }

    #[test]
    fn bandwidth_of_a_first_order_lag_is_its_corner() {
        let f = log_grid(0.1, 1000.0, 5000);
        let t: Vec<C> = f.iter().map(|f| 1.0 / C::new(1.0, f / 25.0)).collect();
        let bw = bandwidth_hz(&f, &t, 1.0).unwrap();
        assert!((bw - 25.0).abs() < 0.05, "{bw}");
    }

    /// The z-domain blend against the continuous complementary pair it approximates, and
    /// against the time-domain filter driven by a sine (measured by correlation).
    #[test]
    fn displacement_blend_response_matches_the_continuous_filter_and_the_time_domain() {
        let t = 1e-4;
        let blend = controller::tvc::DisplacementBlend::new(3.0, t);
        let gains = blend.gains().unwrap();
        let w = core::f64::consts::TAU * 3.0;
        let zeta = controller::tvc::DISPLACEMENT_BLEND_ZETA;
        for f in [0.3, 3.0, 30.0, 84.0] {
            let s = C::new(0.0, core::f64::consts::TAU * f);
            let zi = (-s * t).exp();
            let den = s * s + 2.0 * zeta * w * s + w * w;
            let low = (2.0 * zeta * w * s + w * w) / den;
            let from_d = displacement_blend(gains, t, zi, C::new(1.0, 0.0), C::new(0.0, 0.0));
            // Matched poles, not matched zeros: within 2 % of the continuous low-pass.
            assert!(
                (from_d - low).norm() < 3e-2 * low.norm(),
                "{f}: {from_d} {low}"
            );
            let from_a = displacement_blend(gains, t, zi, C::new(0.0, 0.0), C::new(1.0, 0.0));
            assert!((from_a - 1.0 / den).norm() < 1e-2 / den.norm(), "{f}");
            // A consistent pair (a = s² d) gives d back, to (ωT)²/12 (a linear between
            // samples).
            let both = displacement_blend(gains, t, zi, C::new(1.0, 0.0), s * s);
            let bound = 1e-9 + 1.05 * (s.im * t).powi(2) / 12.0;
            assert!((both - 1.0).norm() < bound, "{f}: {both}");
            // The time-domain filter fed d = cos ωt, a = 0, correlated over whole periods.
            let mut b = blend.clone();
            // 10 periods after 1 s (the start-up transient decays with 1/(ζω) = 75 ms).
            let periods = (10.0 / f / t).round() as usize;
            let start = (1.0 / f / t * (f).ceil()).round() as usize;
            let n = start + periods;
            let mut acc = C::new(0.0, 0.0);
            for k in 0..n {
                let ph = s.im * k as f64 * t;
                let y = b.update(ph.cos(), 0.0);
                if k >= start {
                    acc += y * C::from_polar(2.0, -ph);
                }
            }
            let measured = acc / (n - start) as f64;
            assert!(
                (measured - from_d).norm() < 1e-3,
                "{f}: {measured} vs {from_d}"
            );
        }
    }
}

//! The complex response at the two tones, and one mode fitted through it in closed form.
//!
//! Over one beat period of the tones (1/Δf) a lock-in at each tone sees that tone alone: the
//! other is orthogonal to it over the window. The ratio of the response's to the drive's
//! lock-in is the plant's complex H(jωᵢ) from valve command to the tracked motion, whatever
//! the loop and whatever filters both went through alike. Where eq 30's λ* gives the tones'
//! powers (|H|²), the lock-in keeps their phase, and two complex values fix one mode:
//!
//!   1/H(jω) = A (ω_n² − ω² + 2j s ω),  s = ζ ω_n,  A complex (the rest of the plant)
//!
//! has four real unknowns and two complex data: with gᵢ = 1/H(jωᵢ), Im(gᵢ e^{−jφ})/ωᵢ must
//! agree, so φ = arg(g₁/ω₁ − g₂/ω₂); then |A|, ω_n² and s follow from the real and imaginary
//! parts. No prior shape is needed: one window after a resonance moved finds it wherever it
//! went, not only near the tones.

use nalgebra::Complex;

/// Per-hop lock-in sums at the two tones: Σ y pᵢ and Σ u pᵢ, pᵢ = e^{−jωᵢkT} the phasor.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LockInSums {
    /// Response at tone 0 and 1.
    pub y: [Complex<f64>; 2],
    /// Drive at tone 0 and 1.
    pub u: [Complex<f64>; 2],
    /// The phasors at the first sample (of a window: of its oldest hop).
    pub start: [Complex<f64>; 2],
    /// Samples summed.
    pub n: u64,
}

impl LockInSums {
    /// Appends the next hop's sums (the start stays this one's).
    pub fn add(&mut self, o: &Self) {
        if self.n == 0 {
            self.start = o.start;
        }
        for i in 0..2 {
            self.y[i] += o.y[i];
            self.u[i] += o.u[i];
        }
        self.n += o.n;
    }
}

/// Σ_{k=0}^{n−1} qᵏ for any complex q, in closed form.
fn power_sum(q: Complex<f64>, n: u64) -> Complex<f64> {
    let one = Complex::new(1.0, 0.0);
    if (q - one).norm() < 1e-12 {
        return Complex::new(n as f64, 0.0);
    }
    (one - q.powu(n as u32)) / (one - q)
}

/// Σ_{k=0}^{n−1} e^{jθk}, in closed form.
fn geometric(theta: f64, n: u64) -> Complex<f64> {
    let half = 0.5 * theta;
    if half.sin().abs() < 1e-12 {
        return Complex::new(n as f64, 0.0);
    }
    let mag = (n as f64 * half).sin() / half.sin();
    Complex::from_polar(mag, half * (n as f64 - 1.0))
}

/// Two reference phasors e^{−jωᵢkT}, advanced by a rotation per sample and renormalised.
#[derive(Debug, Clone, Copy)]
pub struct LockIn {
    phasor: [Complex<f64>; 2],
    rotation: [Complex<f64>; 2],
    /// ωᵢT, rad per sample.
    step_rad: [f64; 2],
}

impl LockIn {
    /// Phasors at `f_hz` (the tones), sample period `period_s`.
    pub fn new(f_hz: [f64; 2], period_s: f64) -> Self {
        let rot = |f: f64| Complex::from_polar(1.0, -core::f64::consts::TAU * f * period_s);
        Self {
            phasor: [Complex::new(1.0, 0.0); 2],
            rotation: [rot(f_hz[0]), rot(f_hz[1])],
            step_rad: f_hz.map(|f| core::f64::consts::TAU * f * period_s),
        }
    }

    /// H(jωᵢ) = (response's tone i) / (drive's tone i) over the window `w`.
    ///
    /// A real signal's lock-in at ωᵢ also holds the other tone and both tones' images at
    /// −ω (a few % over a window of ten cycles); with x_k = Re Σₘ cₘ e^{jωₘk} the sums are
    /// linear in (c₀, c₁, c̄₀, c̄₁) through geometric sums known in closed form, so the
    /// amplitudes come out exactly for two pure tones, of response and drive alike.
    pub fn response(&self, w: &LockInSums) -> Option<[Complex<f64>; 2]> {
        if w.n < 2 {
            return None;
        }
        let th = self.step_rad;
        // Rows: Y'ᵢ = Yᵢ/startᵢ = ½ Σₘ [cₘ S(ωₘ − ωᵢ) + c̄ₘ S(−ωₘ − ωᵢ)], and its conjugate.
        let mut m = nalgebra::Matrix4::<Complex<f64>>::zeros();
        for i in 0..2 {
            for k in 0..2 {
                m[(i, k)] = 0.5 * geometric(th[k] - th[i], w.n);
                m[(i, k + 2)] = 0.5 * geometric(-th[k] - th[i], w.n);
                m[(i + 2, k)] = 0.5 * geometric(th[k] + th[i], w.n);
                m[(i + 2, k + 2)] = 0.5 * geometric(th[i] - th[k], w.n);
            }
        }
        let lu = m.lu();
        let rhs = |x: &[Complex<f64>; 2]| {
            let a = [x[0] / w.start[0], x[1] / w.start[1]];
            nalgebra::Vector4::new(a[0], a[1], a[0].conj(), a[1].conj())
        };
        let cy = lu.solve(&rhs(&w.y))?;
        let cu = lu.solve(&rhs(&w.u))?;
        let h = [cy[0] / cu[0], cy[1] / cu[1]];
        h.iter()
            .all(|h| h.re.is_finite() && h.im.is_finite())
            .then_some(h)
    }

    /// H(jωᵢ) at the two tones from the window's hops (oldest first), with a decaying
    /// component z₃ = e^{(−σ + jω_d)T} in the model besides the tones: the free ring of a mode
    /// that just stepped (or was disturbed), which leaks into the tones' sums.
    ///
    /// Each hop's sums at the tones are linear in the components' amplitudes (c₀, c₁, c₃ and
    /// conjugates) through geometric sums in closed form, so the per-hop sums of the window
    /// give 4 equations per hop for 6 unknowns; their least-squares solution is exact for
    /// two pure tones plus one damped sinusoid of known z₃.
    pub fn response_with_decay(
        &self,
        hops: &[LockInSums],
        z3: Complex<f64>,
    ) -> Option<[Complex<f64>; 2]> {
        use nalgebra::{SMatrix, SVector};
        let z = [
            Complex::from_polar(1.0, self.step_rad[0]),
            Complex::from_polar(1.0, self.step_rad[1]),
            z3,
        ];
        let mut ata = SMatrix::<Complex<f64>, 6, 6>::zeros();
        let (mut aty, mut atu) = (
            SVector::<Complex<f64>, 6>::zeros(),
            SVector::<Complex<f64>, 6>::zeros(),
        );
        let mut offset = 0u64;
        for h in hops {
            if h.n == 0 {
                return None;
            }
            for i in 0..2 {
                let rot = Complex::from_polar(1.0, -self.step_rad[i]);
                // Row for Yᵢ/startᵢ: ½ Σₘ cₘ zₘ^o S(zₘ rot) + c̄ₘ z̄ₘ^o S(z̄ₘ rot).
                let mut row = SVector::<Complex<f64>, 6>::zeros();
                for (m, zm) in z.iter().enumerate() {
                    row[m] = 0.5 * zm.powu(offset as u32) * power_sum(zm * rot, h.n);
                    let zc = zm.conj();
                    row[m + 3] = 0.5 * zc.powu(offset as u32) * power_sum(zc * rot, h.n);
                }
                // The conjugate row, for (c̄, c): the same unknowns in swapped halves.
                let mut conj_row = SVector::<Complex<f64>, 6>::zeros();
                for m in 0..3 {
                    conj_row[m] = row[m + 3].conj();
                    conj_row[m + 3] = row[m].conj();
                }
                let (yb, ub) = (h.y[i] / h.start[i], h.u[i] / h.start[i]);
                for (r, yv, uv) in [(row, yb, ub), (conj_row, yb.conj(), ub.conj())] {
                    let rc = r.conjugate();
                    ata += rc * r.transpose();
                    aty += rc * yv;
                    atu += rc * uv;
                }
            }
            offset += h.n;
        }
        let lu = ata.lu();
        let cy = lu.solve(&aty)?;
        let cu = lu.solve(&atu)?;
        let h = [cy[0] / cu[0], cy[1] / cu[1]];
        h.iter()
            .all(|h| h.re.is_finite() && h.im.is_finite())
            .then_some(h)
    }

    /// Adds y_k and u_k to `sums` and advances the phasors.
    #[inline]
    pub fn push(&mut self, y: f64, u: f64, sums: &mut LockInSums) {
        if sums.n == 0 {
            sums.start = self.phasor;
        }
        sums.n += 1;
        for i in 0..2 {
            let p = self.phasor[i];
            sums.y[i] += p * y;
            sums.u[i] += p * u;
            let next = p * self.rotation[i];
            // One Newton step towards |p| = 1 keeps the rotation from drifting.
            self.phasor[i] = next * (1.5 - 0.5 * next.norm_sqr());
        }
    }

    /// Advances the phasors without measuring (settling).
    #[inline]
    pub fn advance(&mut self) {
        for i in 0..2 {
            let next = self.phasor[i] * self.rotation[i];
            self.phasor[i] = next * (1.5 - 0.5 * next.norm_sqr());
        }
    }
}

/// One mode fitted through the complex response at two frequencies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeFit {
    /// Natural frequency ω_n/2π, Hz.
    pub natural_hz: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Peak of |H|: ω_n √(1 − 2ζ²)/2π, Hz.
    pub peak_hz: f64,
}

/// The pole pair of `mode` with unit static gain at `f_hz`:
/// D̃(jω) = 1 − (ω/ω_n)² + 2jζω/ω_n, as eq 35 writes each factor.
pub fn unit_factor(mode: &ModeFit, f_hz: f64) -> Complex<f64> {
    let x = f_hz / mode.natural_hz;
    Complex::new(1.0 - x * x, 2.0 * mode.zeta * x)
}

/// A plant near one mode: H(f) = c/D̃(f) ([`unit_factor`]), with c what the other factors
/// make there, taken as constant across the mode's band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeModel {
    /// The mode's pole pair.
    pub mode: ModeFit,
    /// c, in the units of the response it was fitted to.
    pub c: Complex<f64>,
}

impl ModeModel {
    /// The mode through two points of H ([`fit_mode`]), c the mean of H·D̃ at both.
    pub fn through(h: [(f64, Complex<f64>); 2]) -> Option<Self> {
        let mode = fit_mode(h)?;
        let c = h
            .iter()
            .map(|(f, v)| v * unit_factor(&mode, *f))
            .sum::<Complex<f64>>()
            * 0.5;
        (c.re.is_finite() && c.im.is_finite()).then_some(Self { mode, c })
    }

    /// The model's H at `f_hz`.
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        self.c / unit_factor(&self.mode, f_hz)
    }
}

/// The mode through H at two frequencies (`h[i]` = (f Hz, H(j2πf))); None if no positively
/// damped mode with a peak fits.
pub fn fit_mode(h: [(f64, Complex<f64>); 2]) -> Option<ModeFit> {
    let w = h.map(|(f, _)| core::f64::consts::TAU * f);
    let g = h.map(|(_, v)| v.inv());
    if (w[0] - w[1]).abs() < 1e-12 || !g.iter().all(|g| g.re.is_finite() && g.im.is_finite()) {
        return None;
    }
    let d = g[0] / w[0] - g[1] / w[1];
    let rot = Complex::from_polar(1.0, -d.arg());
    let mut r = g.map(|g| g * rot);
    let mut a = (r[0].re - r[1].re) / (w[1] * w[1] - w[0] * w[0]);
    if a < 0.0 {
        a = -a;
        r = r.map(|r| -r);
    }
    let wn2 = r[0].re / a + w[0] * w[0];
    let s = 0.5 * (r[0].im / w[0] + r[1].im / w[1]) / (2.0 * a);
    let peak2 = wn2 - 2.0 * s * s;
    let ok = a > 0.0 && s > 0.0 && wn2 > 0.0 && peak2 > 0.0 && a.is_finite();
    ok.then(|| {
        let wn = wn2.sqrt();
        ModeFit {
            natural_hz: wn / core::f64::consts::TAU,
            zeta: s / wn,
            peak_hz: peak2.sqrt() / core::f64::consts::TAU,
        }
    })
    .filter(|m| m.peak_hz.is_finite())
}

/// The peak of |H| from H at four frequencies (two tone positions): 1/H fitted by a general
/// complex quadratic in frequency by least squares, whose |·| is least at the peak; searched
/// within `range_hz`. Where the constrained mode of [`fit_mode`] carries the bias of what
/// else shapes the plant nearby (eq 35's anti-resonance at 60 Hz moves its 66.31 Hz peak to
/// 66.6–67.0 Hz through two tones 4 Hz apart), the quadratic's extra freedom takes it up
/// (66.1–66.5 Hz). None if the least is at the range's edge or the data are not finite.
pub fn fit_quadratic(points: &[(f64, Complex<f64>); 4], range_hz: (f64, f64)) -> Option<f64> {
    let mid = points.iter().map(|p| p.0).sum::<f64>() / 4.0;
    let scale = (points.iter().map(|p| (p.0 - mid).abs()).fold(0.0, f64::max)).max(1e-9);
    let mut m = nalgebra::Matrix3::<Complex<f64>>::zeros();
    let mut r = nalgebra::Vector3::<Complex<f64>>::zeros();
    for (f, h) in points {
        let x = (f - mid) / scale;
        let row = nalgebra::Vector3::new(1.0, x, x * x).map(|v| Complex::new(v, 0.0));
        m += row * row.transpose();
        r += row * h.inv();
    }
    let c = m.lu().solve(&r)?;
    let model = |f: f64| {
        let x = (f - mid) / scale;
        c[0] + c[1] * x + c[2] * x * x
    };
    let q = |f: f64| model(f).norm_sqr();
    const GRID: usize = 240;
    let (lo, hi) = range_hz;
    let step = (hi - lo) / GRID as f64;
    let (best, best_q) = (0..=GRID)
        .map(|i| (i, q(lo + i as f64 * step)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if best == 0 || best == GRID || !best_q.is_finite() {
        return None;
    }
    // A parabola through the least and its neighbours.
    let f0 = lo + best as f64 * step;
    let (qm, qp) = (q(f0 - step), q(f0 + step));
    let den = qm - 2.0 * best_q + qp;
    let shift = if den > 0.0 {
        0.5 * (qm - qp) / den
    } else {
        0.0
    };
    Some(f0 + shift.clamp(-1.0, 1.0) * step).filter(|f| f.is_finite())
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_mode_model_through_two_points_predicts_the_response_between_and_beside_them() {
        // One mode, H = c/D̃ with c complex (an independent closed form): the model through
        // H at 37 and 41 Hz gives H at 40 and at 44 Hz exactly.
        let c = Complex::new(0.3, -1.2);
        let d = |f: f64| {
            let x = f / 39.0;
            Complex::new(1.0 - x * x, 2.0 * 0.035 * x)
        };
        let h = |f: f64| c / d(f);
        let m = ModeModel::through([(37.0, h(37.0)), (41.0, h(41.0))]).unwrap();
        assert!((m.mode.natural_hz - 39.0).abs() < 1e-9);
        assert!((m.c - c).norm() < 1e-9 * c.norm());
        for f in [40.0, 44.0] {
            assert!((m.response(f) / h(f) - 1.0).norm() < 1e-9, "{f}");
        }
    }
    use super::*;

    /// H of one mode with a complex gain: K e^{jθ} / (ω_n² − ω² + 2jζω_nω).
    fn mode(f: f64, fn_hz: f64, zeta: f64, k: Complex<f64>) -> Complex<f64> {
        let (w, wn) = (core::f64::consts::TAU * f, core::f64::consts::TAU * fn_hz);
        k / Complex::new(wn * wn - w * w, 2.0 * zeta * wn * w)
    }

    #[test]
    fn two_points_anywhere_on_one_mode_give_it_back_exactly() {
        let k = Complex::from_polar(3.7e4, 2.1);
        for (fn_hz, zeta) in [(39.0, 0.035), (84.0, 0.12), (36.0, 0.03)] {
            // Tones on either side, both below, both far above.
            for c in [fn_hz, fn_hz - 3.0, fn_hz + 5.0, fn_hz + 1.2] {
                let f = [c - 2.0, c + 2.0];
                let fit = fit_mode([
                    (f[0], mode(f[0], fn_hz, zeta, k)),
                    (f[1], mode(f[1], fn_hz, zeta, k)),
                ])
                .unwrap();
                let peak = fn_hz * (1.0 - 2.0 * zeta * zeta).sqrt();
                assert!((fit.natural_hz - fn_hz).abs() < 1e-9, "{fit:?}");
                assert!((fit.zeta - zeta).abs() < 1e-9, "{fit:?}");
                assert!((fit.peak_hz - peak).abs() < 1e-9, "{fit:?}");
            }
        }
    }

    #[test]
    fn lock_in_over_a_beat_period_gives_each_tones_amplitude_exactly() {
        let period = 1e-4;
        let f = [37.0, 41.0];
        let mut li = LockIn::new(f, period);
        // A window that starts mid-stream, split in hops: y = 2 cos(ω₀kT + 0.3) +
        // 5 cos(ω₁kT − 1), u the same tones at other amplitudes and phases.
        let tone = |k: u64, a: f64, f: f64, ph: f64| {
            a * (core::f64::consts::TAU * f * k as f64 * period + ph).cos()
        };
        for _ in 0..1234 {
            li.advance();
        }
        let mut w = LockInSums::default();
        for hop in 0..8 {
            let mut h = LockInSums::default();
            for j in 0..312 {
                let k = 1234 + hop * 312 + j;
                let y = tone(k, 2.0, f[0], 0.3) + tone(k, 5.0, f[1], -1.0);
                let u = tone(k, 0.5, f[0], -0.4) + tone(k, 0.1, f[1], 2.0);
                li.push(y, u, &mut h);
            }
            w.add(&h);
        }
        let h = li.response(&w).unwrap();
        let expect = [
            Complex::from_polar(4.0, 0.7),
            Complex::from_polar(50.0, -3.0),
        ];
        for i in 0..2 {
            assert!(
                (h[i] - expect[i]).norm() < 1e-6 * expect[i].norm(),
                "{i}: {} vs {}",
                h[i],
                expect[i]
            );
        }
        assert!(
            fit_mode([
                (1.0, Complex::new(f64::NAN, 0.0)),
                (2.0, Complex::new(1.0, 0.0))
            ])
            .is_none()
        );
    }

    #[test]
    fn the_quadratic_through_four_points_takes_up_a_nearby_anti_resonance() {
        // Eq 35 in s: (s² + 2ζ_z ω_z s + ω_z²) / ((s² + 2ζ₁ω₁s + ω₁²)(s² + 2ζ₂ω₂s + ω₂²)),
        // its second |H| peak at 66.31 Hz (a 60 Hz zero pair 6 Hz below it).
        let h = |f: f64| {
            let s = Complex::new(0.0, core::f64::consts::TAU * f);
            let q = |fh: f64, z: f64| {
                let w = core::f64::consts::TAU * fh;
                s * s + s * (2.0 * z * w) + w * w
            };
            q(60.0, 0.01) / (q(39.0, 0.035) * q(65.0, 0.05))
        };
        let pts = [63.0, 67.0, 65.0, 69.0].map(|f| (f, h(f)));
        let quad = fit_quadratic(&pts, (55.0, 77.0)).unwrap();
        let pair = fit_mode([(65.0, h(65.0)), (69.0, h(69.0))])
            .unwrap()
            .peak_hz;
        assert!((quad - 66.31).abs() < 0.2, "{quad}");
        assert!((pair - 66.31).abs() > 0.25, "{pair}");
        // On one mode it is exact to the grid's refinement.
        let one = |f: f64| mode(f, 39.0, 0.035, Complex::new(1.0, 0.0));
        let pts = [37.0, 41.0, 38.0, 42.0].map(|f| (f, one(f)));
        let peak = 39.0 * (1.0f64 - 2.0 * 0.035 * 0.035).sqrt();
        assert!((fit_quadratic(&pts, (30.0, 50.0)).unwrap() - peak).abs() < 0.01);
    }

    #[test]
    fn a_decaying_ring_beside_the_tones_is_separated_when_its_pole_is_known() {
        // The free ring of a mode that stepped to 36 Hz (ζ 0.035), 3x the tones at first.
        let period = 1e-4;
        let f = [37.0, 41.0];
        let (fd, sigma) = (
            36.0 * (1.0f64 - 0.035 * 0.035).sqrt(),
            0.035 * core::f64::consts::TAU * 36.0,
        );
        let z3 = Complex::from_polar(
            (-sigma * period).exp(),
            core::f64::consts::TAU * fd * period,
        );
        let li0 = LockIn::new(f, period);
        let mut li = li0;
        let tone = |k: u64, a: f64, f: f64, ph: f64| {
            a * (core::f64::consts::TAU * f * k as f64 * period + ph).cos()
        };
        let ring = |k: u64| {
            6.0 * (-sigma * k as f64 * period).exp()
                * (core::f64::consts::TAU * fd * k as f64 * period + 0.4).cos()
        };
        let mut hops = [LockInSums::default(); 8];
        let mut w = LockInSums::default();
        for (j, h) in hops.iter_mut().enumerate() {
            for k in (j as u64 * 312)..((j as u64 + 1) * 312) {
                let y = tone(k, 2.0, f[0], 0.3) + tone(k, 5.0, f[1], -1.0) + ring(k);
                let u = tone(k, 0.5, f[0], -0.4) + tone(k, 0.1, f[1], 2.0);
                li.push(y, u, h);
            }
            w.add(h);
        }
        let expect = [
            Complex::from_polar(4.0, 0.7),
            Complex::from_polar(50.0, -3.0),
        ];
        let plain = li0.response(&w).unwrap();
        let with = li0.response_with_decay(&hops, z3).unwrap();
        for i in 0..2 {
            assert!(
                (plain[i] - expect[i]).norm() > 0.05 * expect[i].norm(),
                "{i}: {}",
                plain[i]
            );
            assert!(
                (with[i] - expect[i]).norm() < 1e-6 * expect[i].norm(),
                "{i}: {}",
                with[i]
            );
        }
    }
}

//! The peak of one mode from |H|² at tone pairs: a least-squares fit of 1/|H|² that gives
//! the peak's place and sharpness, and the vertex through one pair given that sharpness.

/// A fitted peak: where it is and how sharp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakFit {
    /// Where the peak is, Hz.
    pub peak_hz: f64,
    /// q = (α/γ_min)·v*², dimensionless.
    pub shape_q: f64,
}

/// Least-squares fit of 1/P = α v² + β v + γ = α (v − v*)² + γ_min, v = (f/c)², through
/// `points`; the peak of P if the parabola opens upwards above zero.
pub fn fit_peak(points: &[(f64, f64); 4], c: f64) -> Option<PeakFit> {
    let scale = points.iter().map(|p| 1.0 / p.1).sum::<f64>() / 4.0;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (f, p) in points {
        let v = (f / c) * (f / c);
        let row = nalgebra::Vector3::new(v * v, v, 1.0);
        m += row * row.transpose();
        r += row * (1.0 / (p * scale));
    }
    let x = m.lu().solve(&r)?;
    let (alpha, beta, gamma) = (x[0], x[1], x[2]);
    if alpha.is_nan() || alpha <= 0.0 {
        return None;
    }
    let v_star = -beta / (2.0 * alpha);
    let gamma_min = gamma - alpha * v_star * v_star;
    let fit = PeakFit {
        peak_hz: c * v_star.max(0.0).sqrt(),
        shape_q: alpha / gamma_min * v_star * v_star,
    };
    (v_star > 0.0 && gamma_min > 0.0 && fit.peak_hz.is_finite() && fit.shape_q.is_finite())
        .then_some(fit)
}

/// The vertex v* of 1/P = γ (r (v − v*)² + 1), v = (f/c)², through the two tones of one
/// block, given the sharpness r (γ cancels in the ratio ρ = P₋/P₊ of the two powers).
///
/// With a = v₋ − v* and d = v₊ − v₋: r(1 − ρ) a² + 2 r d a + r d² + 1 − ρ = 0; of its two
/// roots the one whose vertex is nearer the pair's middle.
pub fn pair_vertex(tones: [(f64, f64); 2], c: f64, r: f64) -> Option<f64> {
    let v_lo = (tones[0].0 / c).powi(2);
    let d = (tones[1].0 / c).powi(2) - v_lo;
    let rho = tones[0].1 / tones[1].1;
    let (qa, qb, qc) = (r * (1.0 - rho), 2.0 * r * d, r * d * d + 1.0 - rho);
    let a = if qa.abs() <= 1e-12 * qb.abs() {
        -qc / qb
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let roots = [
            (-qb + disc.sqrt()) / (2.0 * qa),
            (-qb - disc.sqrt()) / (2.0 * qa),
        ];
        let middle = -0.5 * d;
        if (roots[0] - middle).abs() <= (roots[1] - middle).abs() {
            roots[0]
        } else {
            roots[1]
        }
    };
    let v_star = v_lo - a;
    (v_star > 0.0)
        .then(|| c * v_star.sqrt())
        .filter(|f| f.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1/|H|² of one mode ω_n, ζ (unit gain), at f.
    fn inverse_power(f: f64, fn_hz: f64, zeta: f64) -> f64 {
        let (w, wn) = (f * f, fn_hz * fn_hz);
        (wn - w).powi(2) + (2.0 * zeta * fn_hz * f).powi(2)
    }

    /// Closed form of one mode's |H| peak: f_n √(1 − 2ζ²).
    fn peak_hz(fn_hz: f64, zeta: f64) -> f64 {
        fn_hz * (1.0 - 2.0 * zeta * zeta).sqrt()
    }

    #[test]
    fn fit_and_pair_vertex_find_one_modes_peak_in_closed_form() {
        let (fn_hz, zeta) = (42.0, 0.035);
        let p = |f: f64| 1.0 / inverse_power(f, fn_hz, zeta);
        let points = [39.0, 43.0, 40.0, 44.0].map(|f| (f, p(f)));
        let fit = fit_peak(&points, 41.5).unwrap();
        assert!((fit.peak_hz - peak_hz(fn_hz, zeta)).abs() < 1e-9, "{fit:?}");
        // q = v*² / (4ζ²(1 − ζ²)) in units of the peak: exactly, with v = (f/c)².
        let v_star = (peak_hz(fn_hz, zeta) / 41.5).powi(2);
        let v_n = (fn_hz / 41.5).powi(2);
        let q = v_star * v_star / (4.0 * zeta * zeta * (1.0 - zeta * zeta) * v_n * v_n);
        assert!(
            (fit.shape_q / q - 1.0).abs() < 1e-9,
            "{} vs {q}",
            fit.shape_q
        );
        // One pair, anywhere around the peak, with that sharpness gives the same vertex.
        for c in [40.0, 41.2, 42.0, 43.5] {
            let tones = [(c - 2.0, p(c - 2.0)), (c + 2.0, p(c + 2.0))];
            let r = fit.shape_q / (v_star * 41.5 * 41.5 / (c * c)).powi(2);
            let f = pair_vertex(tones, c, r).unwrap();
            assert!((f - peak_hz(fn_hz, zeta)).abs() < 1e-9, "c {c}: {f}");
        }
    }

    #[test]
    fn pair_vertex_of_a_balanced_pair_is_its_middle_and_bad_input_gives_none() {
        let tones = [(40.0, 1.0), (44.0, 1.0)];
        let f = pair_vertex(tones, 42.0, 50.0).unwrap();
        let middle = 42.0 * (0.5 * ((40.0f64 / 42.0).powi(2) + (44.0f64 / 42.0).powi(2))).sqrt();
        assert!((f - middle).abs() < 1e-12, "{f} vs {middle}");
        assert_eq!(
            pair_vertex([(40.0, f64::NAN), (44.0, 1.0)], 42.0, 50.0),
            None
        );
        assert!(fit_peak(&[(40.0, 1.0); 4], 42.0).is_none());
    }
}

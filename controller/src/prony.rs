//! The steady state of a sequence of phasors that settle as a constant plus decaying rings
//! (Prony's method, first and second order), for APC's measurement blocks: after a new
//! command a linear loop's error phasor is its steady state plus one decaying exponential
//! per pole near the tone, and the steady state follows from a linear least-squares fit of
//! the recurrence the exponentials obey.

use nalgebra::Complex;

type C = Complex<f64>;

/// The steady state of block phasors `e` that settle as the sum of a constant and up to two
/// decaying rings (Prony): second order, e_{b+1} = α + a₁ e_b + a₂ e_{b−1}, steady state
/// α / (1 − a₁ − a₂), where there are enough blocks (five) and both poles decay; else first
/// order, e_{b+1} = α + z e_b, steady state α / (1 − z). None when no fit describes
/// decaying rings with every pole below `max_pole` (a ring too slow to extrapolate, growth,
/// or no transient at all).
pub fn steady_state(e: &[C], max_pole: f64) -> Option<C> {
    let one = C::new(1.0, 0.0);
    let finite = |x: C| (x.re.is_finite() && x.im.is_finite()).then_some(x);
    if let Some((alpha, a1, a2)) = ring_fit2(e) {
        // Poles: z² − a₁ z − a₂ = 0.
        let d = (a1 * a1 + a2 * 4.0).sqrt();
        let (z1, z2) = ((a1 + d) * 0.5, (a1 - d) * 0.5);
        if z1.norm() < max_pole && z2.norm() < max_pole {
            return finite(alpha / (one - a1 - a2));
        }
    }
    let (alpha, z) = ring_fit(e)?;
    if z.norm().is_nan() || z.norm() >= max_pole {
        return None;
    }
    finite(alpha / (one - z))
}

/// The least-squares (α, a₁, a₂) of e_{b+1} = α + a₁ e_b + a₂ e_{b−1} (at least five
/// phasors); None when the normal equations are singular.
pub fn ring_fit2(e: &[C]) -> Option<(C, C, C)> {
    use nalgebra::{Matrix3, Vector3};
    if e.len() < 5 {
        return None;
    }
    let mut a = Matrix3::<C>::zeros();
    let mut b = Vector3::<C>::zeros();
    for w in e.windows(3) {
        let phi = Vector3::new(C::new(1.0, 0.0), w[1], w[0]);
        a += phi.conjugate() * phi.transpose();
        b += phi.conjugate() * w[2];
    }
    let scale = a[(1, 1)].re.max(a[(2, 2)].re) * a[(0, 0)].re;
    let lu = a.lu();
    let det = lu.determinant().norm();
    if det.is_nan() || det <= 1e-12 * scale * a[(1, 1)].re.max(f64::MIN_POSITIVE) {
        return None;
    }
    let x = lu.solve(&b)?;
    Some((x[0], x[1], x[2]))
}

/// The least-squares (α, z) of e_{b+1} = α + z e_b over consecutive pairs of `e` (at least
/// three phasors); None when the normal equations are singular (no transient).
pub fn ring_fit(e: &[C]) -> Option<(C, C)> {
    if e.len() < 3 {
        return None;
    }
    let m = (e.len() - 1) as f64;
    let zero = C::new(0.0, 0.0);
    let (mut sx, mut sy, mut sxx, mut sxy) = (zero, zero, 0.0, zero);
    for w in e.windows(2) {
        sx += w[0];
        sy += w[1];
        sxx += w[0].norm_sqr();
        sxy += w[0].conj() * w[1];
    }
    // [m, Σx; Σx*, Σ|x|²] [α; z] = [Σy; Σx* y].
    let det = m * sxx - sx.norm_sqr();
    if det.is_nan() || det <= 1e-9 * m * sxx || !det.is_finite() {
        return None;
    }
    let z = (sxy * m - sx.conj() * sy) / det;
    let alpha = (sy - sx * z) / m;
    Some((alpha, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steady_state_under_one_or_two_decaying_rings_is_exact() {
        let x = C::new(0.7, -1.3);
        let (r1, z1) = (C::new(2.0, 1.0), C::from_polar(0.8, -0.17));
        let (r2, z2) = (C::new(-0.5, 0.9), C::from_polar(0.55, 0.4));
        let two: Vec<C> = (0..6)
            .map(|b| x + r1 * z1.powi(b) + r2 * z2.powi(b))
            .collect();
        let got = steady_state(&two, 0.9).unwrap();
        assert!((got - x).norm() < 1e-9, "{got}");
        // Three blocks: first order only, exact for one ring.
        let one: Vec<C> = (0..3).map(|b| x + r1 * z1.powi(b)).collect();
        let got = steady_state(&one, 0.9).unwrap();
        assert!((got - x).norm() < 1e-9, "{got}");
        // A ring that grows, or one too slow to extrapolate, is not trusted.
        let grow: Vec<C> = (0..6).map(|b| x + r1 * (z1 * 1.3).powi(b)).collect();
        assert_eq!(steady_state(&grow, 0.9), None);
        // No transient at all: nothing to fit.
        assert_eq!(steady_state(&[x; 6], 0.9), None);
    }
}

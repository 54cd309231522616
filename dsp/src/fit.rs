//! Least-squares fit of a sine at known phases: x_k ≈ α sin φ_k + β cos φ_k + γ. The
//! phasor of x at φ is α + jβ (x = Im((α + jβ) e^{jφ}) + γ). For judging a sine or a
//! sweep from a recording independently of the tracking filter the controller runs.

/// The fitted phasor (α, β) of `x` at the phases `phase_rad` (equal lengths, at least 3
/// samples spanning some of a period); None for a singular fit.
pub fn sine_phasor(x: &[f64], phase_rad: &[f64]) -> Option<(f64, f64)> {
    if x.len() != phase_rad.len() || x.len() < 3 {
        return None;
    }
    // The normal equations A p = b of the basis (sin φ, cos φ, 1).
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    for (&v, &p) in x.iter().zip(phase_rad) {
        let (s, c) = p.sin_cos();
        let basis = [s, c, 1.0];
        for i in 0..3 {
            b[i] += basis[i] * v;
            for j in 0..3 {
                a[i][j] += basis[i] * basis[j];
            }
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if d.is_nan() || d.abs() <= 1e-12 * (x.len() as f64).powi(3) {
        return None;
    }
    // Cramer's rule for the first two unknowns.
    let solve = |col: usize| {
        let mut m = a;
        for (row, bv) in m.iter_mut().zip(b) {
            row[col] = bv;
        }
        det(&m) / d
    };
    Some((solve(0), solve(1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_sine_with_an_offset() {
        let phase: Vec<f64> = (0..250).map(|k| 0.01 * k as f64 + 0.2).collect();
        let x: Vec<f64> = phase
            .iter()
            .map(|p| 0.3 * p.sin() - 0.4 * p.cos() + 0.05)
            .collect();
        let (a, b) = sine_phasor(&x, &phase).unwrap();
        assert!((a - 0.3).abs() < 1e-9 && (b + 0.4).abs() < 1e-9, "{a} {b}");
    }

    #[test]
    fn refuses_what_it_cannot_fit() {
        assert_eq!(sine_phasor(&[1.0, 2.0], &[0.0, 1.0]), None);
        assert_eq!(sine_phasor(&[1.0; 4], &[0.5; 4]), None);
        assert_eq!(sine_phasor(&[1.0; 4], &[0.5; 3]), None);
    }
}

//! One biquad section in direct form I. The state is the last two inputs and outputs — the
//! signals themselves — so a new coefficient set can take over a running state without a
//! jump (the idsp way: coefficients are configuration, the state is separate).

use protocol::BiquadCoeffs;

/// Direct-form-I state: x[k−1], x[k−2], y[k−1], y[k−2].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Df1State {
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Df1State {
    /// y[k] = α₂x[k] + α₁x[k−1] + α₀x[k−2] − β₁y[k−1] − β₀y[k−2] (eq 21 in z⁻¹ form).
    ///
    /// ```
    /// use protocol::BiquadCoeffs;
    /// use shaketable_dsp::biquad::Df1State;
    /// // y[k] = x[k−1]: a one-sample delay.
    /// let delay = BiquadCoeffs { alpha2: 0.0, alpha1: 1.0, ..BiquadCoeffs::IDENTITY };
    /// let mut s = Df1State::default();
    /// let y: Vec<f64> = [1.0, 2.0, 3.0].iter().map(|&x| s.process(&delay, x)).collect();
    /// assert_eq!(y, [0.0, 1.0, 2.0]);
    /// ```
    #[inline]
    pub fn process(&mut self, c: &BiquadCoeffs, x: f64) -> f64 {
        let y = c.alpha2 * x + c.alpha1 * self.x1 + c.alpha0 * self.x2
            - c.beta1 * self.y1
            - c.beta0 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }

    /// The last output.
    pub fn last_output(&self) -> f64 {
        self.y1
    }
}

/// Frequency response H(e^{jωT}) of `c` at `f_hz` for sample period `period_s`: (|H|, ∠H).
///
/// ```
/// use protocol::BiquadCoeffs;
/// use shaketable_dsp::biquad::response;
/// // A one-sample delay: |H| = 1, ∠H = −ωT.
/// let delay = BiquadCoeffs { alpha2: 0.0, alpha1: 1.0, ..BiquadCoeffs::IDENTITY };
/// let (mag, phase) = response(&delay, 100.0, 1e-3);
/// assert!((mag - 1.0).abs() < 1e-12);
/// assert!((phase + std::f64::consts::TAU * 0.1).abs() < 1e-12);
/// ```
pub fn response(c: &BiquadCoeffs, f_hz: f64, period_s: f64) -> (f64, f64) {
    let w = core::f64::consts::TAU * f_hz * period_s;
    let (s1, c1) = (-w).sin_cos();
    let (s2, c2) = (-2.0 * w).sin_cos();
    let nr = c.alpha2 + c.alpha1 * c1 + c.alpha0 * c2;
    let ni = c.alpha1 * s1 + c.alpha0 * s2;
    let dr = 1.0 + c.beta1 * c1 + c.beta0 * c2;
    let di = c.beta1 * s1 + c.beta0 * s2;
    let mag = ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt();
    (mag, ni.atan2(nr) - di.atan2(dr))
}

/// Group delay at DC in samples: Σk·b_k/Σb_k − Σk·a_k/Σa_k.
///
/// ```
/// use protocol::BiquadCoeffs;
/// use shaketable_dsp::biquad::dc_group_delay_samples;
/// // The symmetric FIR (1, 2, 1)/4 is delayed by its centre tap.
/// let fir = BiquadCoeffs { alpha2: 0.25, alpha1: 0.5, alpha0: 0.25, beta1: 0.0, beta0: 0.0 };
/// assert!((dc_group_delay_samples(&fir) - 1.0).abs() < 1e-12);
/// ```
pub fn dc_group_delay_samples(c: &BiquadCoeffs) -> f64 {
    let nb = c.alpha2 + c.alpha1 + c.alpha0;
    let na = 1.0 + c.beta1 + c.beta0;
    if nb.abs() < 1e-12 || na.abs() < 1e-12 {
        return 0.0;
    }
    (c.alpha1 + 2.0 * c.alpha0) / nb - (c.beta1 + 2.0 * c.beta0) / na
}

//! The FIR frequency estimator of eqs 24–32.
//!
//! H(z) = 1 − 2λz⁻¹ + z⁻² (eq 24) has |H(e^{jωT})| = 2|cos ωT − λ| (eq 25): a null at
//! ω = acos(λ)/T. LMS on the output power J (eq 27) drives λ to the power-weighted mean
//! λ* = Σ aᵢ² cos ωᵢT / Σ aᵢ² (eq 30), ≈ cos ω_r T when the resonance dominates (eq 31).
//! The update is eq 32, λ ← λ + ½ μ y_k x_{k−1}, here optionally normalised by a running
//! power estimate of x so that convergence does not depend on the signal amplitude.

/// λ for a null at `f_hz` (eq 25): cos(2π f T).
pub fn hz_to_lambda(f_hz: f64, period_s: f64) -> f64 {
    (core::f64::consts::TAU * f_hz * period_s).cos()
}

/// Null frequency of λ, Hz: acos(λ)/(2πT), λ clamped to [−1, 1].
pub fn lambda_to_hz(lambda: f64, period_s: f64) -> f64 {
    lambda.clamp(-1.0, 1.0).acos() / (core::f64::consts::TAU * period_s)
}

/// Eq 30: the optimal λ* for components of amplitudes `a` at frequencies `f_hz`.
pub fn optimal_lambda(a: &[f64], f_hz: &[f64], period_s: f64) -> f64 {
    let num: f64 = a
        .iter()
        .zip(f_hz)
        .map(|(a, f)| a * a * hz_to_lambda(*f, period_s))
        .sum();
    let den: f64 = a.iter().map(|a| a * a).sum();
    num / den
}

/// The adaptive FIR of eq 24 with the LMS update of eq 32.
#[derive(Debug, Clone)]
pub struct FirLms {
    lambda: f64,
    x1: f64,
    x2: f64,
    power: f64,
    mu: f64,
    power_alpha: f64,
    normalised: bool,
    lambda_min: f64,
    lambda_max: f64,
}

impl FirLms {
    /// Starts at λ₀ with adaptive gain `mu`. `normalised`: divide the step by the running
    /// power of x (time constant `power_tau_samples`). λ is kept in [λ_min, λ_max].
    pub fn new(
        lambda0: f64,
        mu: f64,
        normalised: bool,
        power_tau_samples: f64,
        lambda_range: (f64, f64),
    ) -> Self {
        Self {
            lambda: lambda0,
            x1: 0.0,
            x2: 0.0,
            power: 0.0,
            mu,
            power_alpha: 1.0 / power_tau_samples.max(1.0),
            normalised,
            lambda_min: lambda_range.0,
            lambda_max: lambda_range.1,
        }
    }

    /// Current λ.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Moves λ (re-centring), keeping the signal history.
    pub fn set_lambda(&mut self, lambda: f64) {
        self.lambda = lambda.clamp(self.lambda_min, self.lambda_max);
    }

    /// Takes x_k; returns y_k (eq 24) and updates λ (eq 32).
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let y = x - 2.0 * self.lambda * self.x1 + self.x2;
        self.power += self.power_alpha * (self.x1 * self.x1 - self.power);
        let gain = if self.normalised {
            self.mu / (self.power + 1e-30)
        } else {
            self.mu
        };
        let next = self.lambda + 0.5 * gain * y * self.x1;
        if next.is_finite() {
            self.lambda = next.clamp(self.lambda_min, self.lambda_max);
        }
        self.x2 = self.x1;
        self.x1 = x;
        y
    }
}

/// The minimiser of eq 27's J over a block of samples, in closed form (eq 29 set to zero
/// over the block): λ* = Σ x_{k−1}(x_k + x_{k−2}) / (2 Σ x²_{k−1}). The LMS of eq 32
/// converges to it; computed directly it carries no misadjustment.
#[derive(Debug, Clone, Default)]
pub struct BlockLambda {
    x1: f64,
    x2: f64,
    sxx: f64,
    sxy: f64,
}

impl BlockLambda {
    /// Adds x_k.
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.sxx += self.x1 * self.x1;
        self.sxy += self.x1 * (x + self.x2);
        self.x2 = self.x1;
        self.x1 = x;
    }

    /// Follows x without accumulating (the samples before a block's measurement window).
    #[inline]
    pub fn restart(&mut self, x: f64) {
        self.x2 = self.x1;
        self.x1 = x;
    }

    /// The block's sums (Σ x²_{k−1}, Σ x_{k−1}(x_k + x_{k−2})), and a new block starts; sums
    /// of consecutive blocks add to those of the whole (λ* of a sliding window from its
    /// parts, [`lambda_of_sums`]).
    pub fn take_sums(&mut self) -> (f64, f64) {
        let sums = (self.sxx, self.sxy);
        self.sxx = 0.0;
        self.sxy = 0.0;
        sums
    }

    /// λ* of the block so far, and a new block starts (the signal history is kept).
    pub fn take(&mut self) -> Option<f64> {
        let (sxx, sxy) = self.take_sums();
        lambda_of_sums(sxx, sxy)
    }
}

/// λ* = Σ x_{k−1}(x_k + x_{k−2}) / (2 Σ x²_{k−1}) from the sums of [`BlockLambda::take_sums`].
pub fn lambda_of_sums(sxx: f64, sxy: f64) -> Option<f64> {
    (sxx > 0.0)
        .then(|| sxy / (2.0 * sxx))
        .filter(|v| v.is_finite())
}

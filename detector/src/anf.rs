//! The sin/cos LMS adaptive notch of eqs 13–20, used as a second frequency estimator.
//!
//! Eq 13 with the two reference inputs of eq 14, x₁ = C sin(ω̂kT), x₂ = C cos(ω̂kT): the
//! weights w₁, w₂ cancel the component of d at ω̂, and from d to ε the loop is the notch of
//! eq 20. When the signal's frequency ω differs from ω̂, the weight vector rotates at
//! (ω − ω̂) rad per sample (d = A sin(ω̂k + Δk) gives w = A(cos Δk, sin Δk)); measuring that
//! rotation over `update_every` samples and moving ω̂ by it makes the notch a frequency
//! estimator (a phase-locked loop around the LMS canceller).

/// The estimator.
#[derive(Debug, Clone)]
pub struct SinCosAnf {
    omega: f64,
    phase: f64,
    w1: f64,
    w2: f64,
    alpha: f64,
    amplitude_c: f64,
    beta: f64,
    update_every: u32,
    count: u32,
    last_angle: f64,
    period_s: f64,
    omega_range: (f64, f64),
}

impl SinCosAnf {
    /// Starts at `f0_hz`; `alpha` is eq 13's convergence factor, `c` eq 14's reference
    /// amplitude, `beta` ∈ (0, 1] the share of the measured rotation applied each update.
    /// `beta = 0` keeps ω̂ fixed: the plain adaptive notch of eq 20.
    pub fn new(
        f0_hz: f64,
        period_s: f64,
        alpha: f64,
        c: f64,
        beta: f64,
        update_every: u32,
        f_range_hz: (f64, f64),
    ) -> Self {
        let w = |f: f64| core::f64::consts::TAU * f * period_s;
        Self {
            omega: w(f0_hz),
            phase: 0.0,
            w1: 0.0,
            w2: 0.0,
            alpha,
            amplitude_c: c,
            beta,
            update_every: update_every.max(1),
            count: 0,
            last_angle: 0.0,
            period_s,
            omega_range: (w(f_range_hz.0), w(f_range_hz.1)),
        }
    }

    /// The frequency estimate, Hz.
    pub fn estimate_hz(&self) -> f64 {
        self.omega / (core::f64::consts::TAU * self.period_s)
    }

    /// One sample d_k; returns ε_k (eq 13).
    #[inline]
    pub fn step(&mut self, d: f64) -> f64 {
        let (s, c) = self.phase.sin_cos();
        let (x1, x2) = (self.amplitude_c * s, self.amplitude_c * c);
        let eps = d - (self.w1 * x1 + self.w2 * x2);
        self.w1 += self.alpha * eps * x1;
        self.w2 += self.alpha * eps * x2;
        self.phase = (self.phase + self.omega) % core::f64::consts::TAU;
        self.count += 1;
        if self.count >= self.update_every {
            self.count = 0;
            let angle = self.w2.atan2(self.w1);
            let mut d_angle = angle - self.last_angle;
            d_angle -= core::f64::consts::TAU * (d_angle / core::f64::consts::TAU).round();
            self.last_angle = angle;
            if self.beta > 0.0 && (self.w1 != 0.0 || self.w2 != 0.0) {
                let next = self.omega + self.beta * d_angle / f64::from(self.update_every);
                if next.is_finite() {
                    self.omega = next.clamp(self.omega_range.0, self.omega_range.1);
                }
            }
        }
        eps
    }
}

//! Rational continuous transfer functions from drive to table displacement, discretised
//! exactly with a zero-order hold (matrix exponential), e.g. the paper's eq 35.
//!
//! Realisation: observable canonical form (the numerator in B) in time scaled by ω_ref = a₀^(1/n) (the geometric
//! mean of the pole magnitudes), so the matrices are of order one even when the raw
//! coefficients span ten decades (eq 35's constant term is 1e10). Matrices are padded to
//! [`MAX_TF_ORDER`] and statically sized, so re-discretising under a drift schedule does not
//! allocate. Outputs: displacement y = C x, velocity ẏ = C A x, acceleration
//! ÿ = C A² x + C A B u (relative degree ≥ 2 is required so that these exist).
//!
//! When a mode's frequency changes while running, the state is mapped so that the output
//! and its first n − 1 derivatives under the held drive stay continuous
//! (x ← O_new⁻¹ (O_old x + (m_old − m_new) u), O the observability matrix, m the drive's
//! share): the table does not jump when the specimen drifts. When a zero changes, the state
//! goes on (the numerator is in B): the output and its first two derivatives stay
//! continuous, and a mode hidden by a zero at its frequency appears as its participation
//! grows.

use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_positive, check_range};
use crate::truth::{Resonance, Resonances};

/// Highest denominator degree accepted.
pub const MAX_TF_ORDER: usize = 8;
/// Most second-order factors in the factored form.
pub const MAX_FACTORS: usize = MAX_TF_ORDER / 2;

type Mat = SMatrix<f64, MAX_TF_ORDER, MAX_TF_ORDER>;
type Vect = SVector<f64, MAX_TF_ORDER>;
type Aug = SMatrix<f64, { MAX_TF_ORDER + 1 }, { MAX_TF_ORDER + 1 }>;
/// Polynomial coefficients, ascending powers of s.
type Poly = [f64; MAX_TF_ORDER + 1];

/// State of a transfer-function model (padded to [`MAX_TF_ORDER`]).
pub type TfState = Vect;

/// A second-order factor s² + 2ζω s + ω² with ω = 2π f.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mode {
    /// Natural frequency f, Hz.
    pub f_hz: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
}

/// One parameter of a second-order factor of a factored model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Factor {
    /// A pole factor's natural frequency, Hz.
    PoleFrequency,
    /// A pole factor's damping ratio.
    PoleDamping,
    /// A zero factor's natural frequency, Hz.
    ZeroFrequency,
    /// A zero factor's damping ratio.
    ZeroDamping,
}

/// A transfer function from the config: either `num`/`den` (descending powers of s, as
/// MATLAB's `tf`) or `poles`/`zeros` as second-order factors with a DC gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TfConfig {
    /// Numerator coefficients, highest power first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub num: Vec<f64>,
    /// Denominator coefficients, highest power first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub den: Vec<f64>,
    /// Static gain G(0) the model is scaled to; for `num`/`den`, omit it to keep the raw gain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dc_gain: Option<f64>,
    /// Denominator second-order factors (the resonances). Written out even when empty:
    /// the default has eq 35's, and a process reading a num/den run's file would otherwise
    /// get them back and refuse the model.
    pub poles: Vec<Mode>,
    /// Numerator second-order factors (the antiresonances; written out even when empty).
    pub zeros: Vec<Mode>,
}

impl Default for TfConfig {
    fn default() -> Self {
        Self::paper_eq35()
    }
}

impl TfConfig {
    /// Eq 35: poles 39 Hz (ζ 0.035) and 65 Hz (ζ 0.05), zeros 60 Hz (ζ 0.01). The paper
    /// prints it with a DC gain of (2π60)²/((2π39)²(2π65)²) ≈ 1.4e-6; here it is scaled to a
    /// unit DC gain so that a drive of 1 m holds the table at 1 m.
    pub fn paper_eq35() -> Self {
        Self {
            num: Vec::new(),
            den: Vec::new(),
            dc_gain: Some(1.0),
            poles: vec![
                Mode {
                    f_hz: 39.0,
                    zeta: 0.035,
                },
                Mode {
                    f_hz: 65.0,
                    zeta: 0.05,
                },
            ],
            zeros: vec![Mode {
                f_hz: 60.0,
                zeta: 0.01,
            }],
        }
    }

    /// The numerator and denominator (ascending), validated.
    fn polynomials(&self, prefix: &str) -> Result<(Poly, Poly, usize), ConfigError> {
        let factored = !self.poles.is_empty() || !self.zeros.is_empty();
        let coeffs = !self.num.is_empty() || !self.den.is_empty();
        if factored && coeffs {
            return Err(ConfigError::invalid(
                prefix,
                "give either num/den or poles/zeros, not both",
            ));
        }
        let (mut num, den, n) = if factored {
            self.factored_polynomials(prefix)?
        } else {
            self.coefficient_polynomials(prefix)?
        };
        if let Some(g) = self.dc_gain {
            check_range(&format!("{prefix}.dc_gain"), g, -1e12, 1e12)?;
            if num[0] == 0.0 || g == 0.0 {
                return Err(ConfigError::invalid(
                    format!("{prefix}.dc_gain"),
                    "cannot scale to a DC gain: zero at s = 0 or zero gain requested",
                ));
            }
            let scale = g * den[0] / num[0];
            num.iter_mut().for_each(|c| *c *= scale);
        }
        Ok((num, den, n))
    }

    fn factored_polynomials(&self, prefix: &str) -> Result<(Poly, Poly, usize), ConfigError> {
        if self.poles.is_empty() || self.poles.len() > MAX_FACTORS {
            return Err(ConfigError::invalid(
                format!("{prefix}.poles"),
                format!("1 to {MAX_FACTORS} second-order factors required"),
            ));
        }
        if self.zeros.len() >= self.poles.len() {
            return Err(ConfigError::invalid(
                format!("{prefix}.zeros"),
                "need fewer zero factors than pole factors (relative degree >= 2)",
            ));
        }
        for (name, modes) in [("poles", &self.poles), ("zeros", &self.zeros)] {
            for (i, m) in modes.iter().enumerate() {
                check_range(&format!("{prefix}.{name}[{i}].f_hz"), m.f_hz, 1e-3, 1e5)?;
                let lo = if name == "poles" { 1e-4 } else { 0.0 };
                check_range(&format!("{prefix}.{name}[{i}].zeta"), m.zeta, lo, 10.0)?;
            }
        }
        let den = product(&self.poles);
        let num = product(&self.zeros);
        Ok((num, den, 2 * self.poles.len()))
    }

    fn coefficient_polynomials(&self, prefix: &str) -> Result<(Poly, Poly, usize), ConfigError> {
        let n = self.den.len().saturating_sub(1);
        if n == 0 || n > MAX_TF_ORDER {
            return Err(ConfigError::invalid(
                format!("{prefix}.den"),
                format!(
                    "degree 1 to {MAX_TF_ORDER} required (got {} coefficients)",
                    self.den.len()
                ),
            ));
        }
        if self.num.is_empty() || self.num.len() + 1 > self.den.len() {
            return Err(ConfigError::invalid(
                format!("{prefix}.num"),
                "degree must be at most deg(den) - 2 (table acceleration must be defined)",
            ));
        }
        for (name, c) in [("num", &self.num), ("den", &self.den)] {
            for (i, v) in c.iter().enumerate() {
                check_range(&format!("{prefix}.{name}[{i}]"), *v, -1e300, 1e300)?;
            }
        }
        if self.den[0] == 0.0 {
            return Err(ConfigError::invalid(
                format!("{prefix}.den[0]"),
                "leading coefficient must be non-zero",
            ));
        }
        let first_nonzero = self
            .num
            .iter()
            .position(|c| *c != 0.0)
            .unwrap_or(self.num.len());
        if self.num.len() - first_nonzero + 1 > n {
            return Err(ConfigError::invalid(
                format!("{prefix}.num"),
                "degree must be at most deg(den) - 2 (table acceleration must be defined)",
            ));
        }
        let mut num = [0.0; MAX_TF_ORDER + 1];
        let mut den = [0.0; MAX_TF_ORDER + 1];
        for (i, c) in self.num.iter().rev().enumerate() {
            num[i] = *c;
        }
        for (i, c) in self.den.iter().rev().enumerate() {
            den[i] = *c;
        }
        Ok((num, den, n))
    }
}

/// Π (s² + 2ζω s + ω²), ascending coefficients.
fn product(modes: &[Mode]) -> Poly {
    let mut p = [0.0; MAX_TF_ORDER + 1];
    p[0] = 1.0;
    for (k, m) in modes.iter().enumerate() {
        let w = core::f64::consts::TAU * m.f_hz;
        let f = [w * w, 2.0 * m.zeta * w, 1.0];
        let deg = 2 * k;
        let mut out = [0.0; MAX_TF_ORDER + 1];
        for i in 0..=deg {
            for (j, fj) in f.iter().enumerate() {
                out[i + j] += p[i] * fj;
            }
        }
        p = out;
    }
    p
}

/// The discretised model. The state is kept by the caller (see [`TfState`]).
#[derive(Debug, Clone)]
pub struct TfModel {
    order: usize,
    period_s: f64,
    /// Factored form, when the config gave one (needed to move a mode).
    factored: Option<TfConfig>,
    a: Mat,
    b: Vect,
    c: Vect,
    phi: Mat,
    gamma: Vect,
    c_vel: Vect,
    c_acc: Vect,
    d_acc: f64,
    resonances: Resonances,
}

impl TfModel {
    /// Builds and discretises `cfg` at `period_s`; errors name the field under `prefix`.
    pub fn new(cfg: &TfConfig, period_s: f64, prefix: &str) -> Result<Self, ConfigError> {
        check_positive("period_s", period_s)?;
        let (num, den, order) = cfg.polynomials(prefix)?;
        let factored = (!cfg.poles.is_empty()).then(|| cfg.clone());
        let mut m = Self {
            order,
            period_s,
            factored,
            a: Mat::zeros(),
            b: Vect::zeros(),
            c: Vect::zeros(),
            phi: Mat::identity(),
            gamma: Vect::zeros(),
            c_vel: Vect::zeros(),
            c_acc: Vect::zeros(),
            d_acc: 0.0,
            resonances: Resonances::default(),
        };
        m.realise(&num, &den);
        let poles = m.continuous_poles();
        if let Some(p) = poles.iter().find(|p| p.re >= 0.0 || !p.re.is_finite()) {
            return Err(ConfigError::invalid(
                format!("{prefix}.den"),
                format!(
                    "unstable: pole at {:.4} {:+.4}i rad/s; every pole needs Re < 0",
                    p.re, p.im
                ),
            ));
        }
        m.resonances = match &m.factored {
            Some(f) => factored_resonances(f),
            None => Resonances::from_eigenvalues(&poles),
        };
        m.discretise();
        Ok(m)
    }

    /// Denominator degree n.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The plant's lightly damped modes now.
    pub fn resonances(&self) -> &Resonances {
        &self.resonances
    }

    /// Poles of the continuous model, rad/s (uses the heap; not for the loop).
    pub fn continuous_poles(&self) -> nalgebra::DVector<nalgebra::Complex<f64>> {
        let n = self.order;
        let a = DMatrix::from_fn(n, n, |i, j| self.a[(i, j)]);
        a.complex_eigenvalues()
    }

    /// Fills A, B, C (scaled observable canonical form) and the output rows.
    fn realise(&mut self, num: &Poly, den: &Poly) {
        let n = self.order;
        let lead = den[n];
        let omega_ref = (den[0] / lead).abs().powf(1.0 / n as f64).max(1e-9);
        self.a = Mat::zeros();
        self.b = Vect::zeros();
        self.c = Vect::zeros();
        for i in 0..n {
            let scale = omega_ref.powi(i as i32 - n as i32) / lead;
            if i + 1 < n {
                self.a[(i, i + 1)] = omega_ref;
            }
            self.a[(n - 1, i)] = -den[i] * scale * omega_ref;
            self.c[i] = num[i] * scale;
        }
        self.b[n - 1] = omega_ref;
        // The dual (observable) form: the same G(s) with the numerator in B and the
        // denominator in A, so that a zero that moves changes how the drive enters the
        // state and not how the state is read: the output goes on continuously (a mode
        // whose participation grows), where a moving C stepped it.
        self.a = self.a.transpose();
        core::mem::swap(&mut self.b, &mut self.c);
        let ct = self.c.transpose();
        self.c_vel = (ct * self.a).transpose();
        self.c_acc = (ct * self.a * self.a).transpose();
        self.d_acc = (ct * self.a * self.b)[0];
    }

    /// Φ = e^{AT}, Γ = ∫₀ᵀ e^{Aτ} dτ B from one exponential of the augmented matrix.
    fn discretise(&mut self) {
        let t = self.period_s;
        let mut m = Aug::zeros();
        m.fixed_view_mut::<MAX_TF_ORDER, MAX_TF_ORDER>(0, 0)
            .copy_from(&(self.a * t));
        m.fixed_view_mut::<MAX_TF_ORDER, 1>(0, MAX_TF_ORDER)
            .copy_from(&(self.b * t));
        let e = m.exp();
        self.phi = e
            .fixed_view::<MAX_TF_ORDER, MAX_TF_ORDER>(0, 0)
            .into_owned();
        self.gamma = e
            .fixed_view::<MAX_TF_ORDER, 1>(0, MAX_TF_ORDER)
            .into_owned();
    }

    /// The map from (state, held drive) to the output and its first n − 1 derivatives with
    /// the drive held: y⁽ⁱ⁾ = C Aⁱ x + C Aⁱ⁻¹ B u. Returns (O, m); O is the observability
    /// matrix, padded with identity.
    fn derivative_map(&self) -> (Mat, Vect) {
        let mut o = Mat::identity();
        let mut m = Vect::zeros();
        let mut row = self.c.transpose();
        for i in 0..self.order {
            o.set_row(i, &row);
            if i + 1 < self.order {
                m[i + 1] = (row * self.b)[0];
            }
            row *= self.a;
        }
        (o, m)
    }

    /// Moves pole factor `index` to `f_hz` (factored models only), keeping the output and
    /// its first n − 1 derivatives continuous under the `held` drive. Returns false (and
    /// changes nothing) if not applicable.
    pub fn set_pole_frequency(
        &mut self,
        index: usize,
        f_hz: f64,
        x: &mut TfState,
        held: f64,
    ) -> bool {
        self.set_factor(Factor::PoleFrequency, index, f_hz, x, held)
    }

    /// Sets one parameter of a second-order factor (factored models only): a pole's keeps
    /// the output and its first n − 1 derivatives continuous under the `held` drive, a
    /// zero's keeps the state (the input map alone changes). Returns
    /// false (and changes nothing) if not applicable: no such factor, a value out of its
    /// range (a frequency must be positive, a pole's damping too, a zero's not negative).
    pub fn set_factor(
        &mut self,
        which: Factor,
        index: usize,
        value: f64,
        x: &mut TfState,
        held: f64,
    ) -> bool {
        let Some(mut f) = self.factored.take() else {
            return false;
        };
        let (list, frequency) = match which {
            Factor::PoleFrequency => (&mut f.poles, true),
            Factor::PoleDamping => (&mut f.poles, false),
            Factor::ZeroFrequency => (&mut f.zeros, true),
            Factor::ZeroDamping => (&mut f.zeros, false),
        };
        let pole = matches!(which, Factor::PoleFrequency | Factor::PoleDamping);
        let valid = value.is_finite() && (value > 0.0 || (!frequency && !pole && value == 0.0));
        let Some(m) = list.get_mut(index).filter(|_| valid) else {
            self.factored = Some(f);
            return false;
        };
        if frequency {
            m.f_hz = value;
        } else {
            m.zeta = value;
        }
        let (o_old, m_old) = self.derivative_map();
        let mut num = product(&f.zeros);
        let den = product(&f.poles);
        if let Some(g) = f.dc_gain {
            let s = g * den[0] / num[0];
            num.iter_mut().for_each(|c| *c *= s);
        }
        self.realise(&num, &den);
        self.discretise();
        if pole {
            let (o_new, m_new) = self.derivative_map();
            if let Some(inv) = o_new.try_inverse() {
                *x = inv * (o_old * *x + (m_old - m_new) * held);
            }
        }
        // A zero moves the input map only (A and C of the observable form are the
        // denominator's): the state goes on, and with it the output. (Matching the output's
        // derivatives instead needs the observability matrix, singular while a zero cancels
        // a pole: a hidden mode appearing made a 50 m/s² jump.)
        self.resonances = factored_resonances(&f);
        self.factored = Some(f);
        true
    }

    /// Current frequency of pole factor `index`, if the model is factored.
    pub fn pole_frequency(&self, index: usize) -> Option<f64> {
        self.factor(Factor::PoleFrequency, index)
    }

    /// Current value of one parameter of a second-order factor, if the model is factored.
    pub fn factor(&self, which: Factor, index: usize) -> Option<f64> {
        let f = self.factored.as_ref()?;
        match which {
            Factor::PoleFrequency => f.poles.get(index).map(|m| m.f_hz),
            Factor::PoleDamping => f.poles.get(index).map(|m| m.zeta),
            Factor::ZeroFrequency => f.zeros.get(index).map(|m| m.f_hz),
            Factor::ZeroDamping => f.zeros.get(index).map(|m| m.zeta),
        }
    }

    /// One loop period with `drive` held: x ← Φ x + Γ u.
    #[inline]
    pub fn step(&self, x: &mut TfState, drive: f64) {
        *x = self.phi * *x + self.gamma * drive;
    }

    /// Output velocity ẏ = C A x at the sample instant.
    #[inline]
    pub fn velocity(&self, x: &TfState) -> f64 {
        self.c_vel.dot(x)
    }

    /// (displacement, velocity, acceleration) at the sample instant, the acceleration with
    /// the drive `held` that is acting at that instant.
    #[inline]
    pub fn outputs(&self, x: &TfState, held: f64) -> (f64, f64, f64) {
        (
            self.c.dot(x),
            self.c_vel.dot(x),
            self.c_acc.dot(x) + self.d_acc * held,
        )
    }

    /// The continuous response G(jω) = C (jωI − A)⁻¹ B at `f_hz` (uses the heap).
    pub fn continuous_response(&self, f_hz: f64) -> nalgebra::Complex<f64> {
        let s = nalgebra::Complex::new(0.0, core::f64::consts::TAU * f_hz);
        solve_response(
            self.order,
            s,
            |i, j| self.a[(i, j)],
            |i| self.b[i],
            |i| self.c[i],
        )
    }

    /// The discrete frequency response C (e^{jωT} I − Φ)⁻¹ Γ at `f_hz` (uses the heap).
    pub fn discrete_response(&self, f_hz: f64) -> nalgebra::Complex<f64> {
        let z = nalgebra::Complex::from_polar(1.0, core::f64::consts::TAU * f_hz * self.period_s);
        self.discrete_responses_z(z).0
    }

    /// The discrete transfer functions of the sampled output and of its velocity ẏ = C A x,
    /// C (zI − Φ)⁻¹ Γ and C A (zI − Φ)⁻¹ Γ, at any complex z (uses the heap).
    pub fn discrete_responses_z(
        &self,
        z: nalgebra::Complex<f64>,
    ) -> (nalgebra::Complex<f64>, nalgebra::Complex<f64>) {
        let of = |c: &Vect| {
            solve_response(
                self.order,
                z,
                |i, j| self.phi[(i, j)],
                |i| self.gamma[i],
                |i| c[i],
            )
        };
        (of(&self.c), of(&self.c_vel))
    }
}

/// c (s I − M)⁻¹ b for an n-state system given element-wise (uses the heap).
pub(crate) fn solve_response(
    n: usize,
    s: nalgebra::Complex<f64>,
    m: impl Fn(usize, usize) -> f64,
    b: impl Fn(usize) -> f64,
    c: impl Fn(usize) -> f64,
) -> nalgebra::Complex<f64> {
    use nalgebra::Complex;
    let zero = Complex::new(0.0, 0.0);
    let mat = DMatrix::from_fn(
        n,
        n,
        |i, j| if i == j { s } else { zero } - Complex::new(m(i, j), 0.0),
    );
    let rhs = nalgebra::DVector::from_fn(n, |i, _| Complex::new(b(i), 0.0));
    match mat.lu().solve(&rhs) {
        Some(x) => (0..n).map(|i| x[i] * c(i)).sum(),
        None => Complex::new(f64::INFINITY, 0.0),
    }
}

fn factored_resonances(f: &TfConfig) -> Resonances {
    let mut r = Resonances::default();
    for m in f
        .poles
        .iter()
        .filter(|m| m.zeta < crate::truth::RESONANCE_MAX_ZETA && !hidden(m, &f.zeros))
    {
        r.push(Resonance {
            f_hz: m.f_hz,
            zeta: m.zeta,
        });
    }
    r
}

/// Most a zero factor at a pole's frequency may be damped, against the pole, for the pole
/// to count as hidden: the mode then rises at most this ratio (6 dB) above the response
/// around it (|N/D| at ω_n is ζ_z/ζ_p).
pub const HIDDEN_ZETA_RATIO: f64 = 2.0;

/// A pole factor that a zero factor at its frequency (within 1 %) all but cancels: a mode
/// not (yet) in the response, as one that appears when a specimen starts to rock (its zero
/// damping grows, and with it the mode's residue).
fn hidden(pole: &Mode, zeros: &[Mode]) -> bool {
    zeros.iter().any(|z| {
        (z.f_hz - pole.f_hz).abs() <= 0.01 * pole.f_hz && z.zeta <= HIDDEN_ZETA_RATIO * pole.zeta
    })
}

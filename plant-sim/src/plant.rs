//! The plant as the loop sees it: a model, its sensors, the drift schedule, the fault latch.
//!
//! One cycle k: [`Plant::sample`] reads the transducers at t = kT, then [`Plant::step`]
//! applies the drive over [kT, (k+1)T] (zero-order hold). Neither allocates.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_range};
use crate::faults::{SensorFault, SensorFaults};
use crate::hydraulic::{HydraulicModel, HydraulicParams, HydraulicState};
use crate::schedule::{DriftEvent, DriftParam, Segment, resolve};
use crate::sensors::{Measurements, SensorConfig, Sensors};
use crate::tf::{TfConfig, TfModel, TfState};
use crate::truth::Resonances;

/// Loop rates the plant accepts, Hz.
pub const RATE_RANGE_HZ: (f64, f64) = (10.0, 1.0e6);

/// Which model stands for the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The paper's eq 35 transfer function, unit DC gain (the simulation of section 5.1).
    PaperEq35,
    /// The transfer function of `[plant.tf]`.
    Tf,
    /// The nonlinear hydraulic model of section 2 with `[plant.hydraulic]`.
    Hydraulic,
}

/// The `[plant]` table of the run configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// The model.
    pub model: ModelKind,
    /// Parameters of the hydraulic model.
    pub hydraulic: HydraulicParams,
    /// The transfer function for `model = "tf"`.
    pub tf: TfConfig,
    /// Transfer-function models: table displacement per unit drive at DC, m. A drive of ±1
    /// is full valve command; 0.1 m is the table's half stroke.
    pub tf_drive_gain_m: f64,
    /// Longest RK4 sub-step of the hydraulic model, s.
    pub max_substep_s: f64,
    /// Transducers.
    pub sensors: SensorConfig,
    /// How often the drift schedule is evaluated (a ramp is a staircase of this period), s.
    pub schedule_update_s: f64,
    /// Parameter drift events.
    pub schedule: Vec<DriftEvent>,
    /// Sensor faults injected into the published readings (testing the interlocks).
    pub faults: Vec<SensorFault>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::PaperEq35,
            hydraulic: HydraulicParams::default(),
            tf: TfConfig::paper_eq35(),
            tf_drive_gain_m: 0.1,
            max_substep_s: 1e-4,
            sensors: SensorConfig::default(),
            schedule_update_s: 1e-3,
            schedule: Vec::new(),
            faults: Vec::new(),
        }
    }
}

/// Why the plant closed its valve. Latched until [`Plant::clear_fault`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Fault {
    /// A NaN or infinite drive arrived.
    DriveNotFinite,
    /// A drive outside [-1, 1] arrived.
    DriveOutOfRange,
    /// The model state became non-finite; it was reset to rest.
    StateNotFinite,
}

// The TF variant carries its padded matrices inline (no pointer chase per cycle); a plant
// is built once and never moved in the loop, so the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Model {
    Hydraulic {
        model: HydraulicModel,
        x: HydraulicState,
        substeps: u32,
    },
    Tf {
        model: TfModel,
        x: TfState,
        gain_m: f64,
    },
}

/// A running plant.
#[derive(Debug, Clone)]
pub struct Plant {
    model: Model,
    sensors: Sensors,
    faults: SensorFaults,
    segments: Vec<Segment>,
    schedule_every: u64,
    period_s: f64,
    cycle: u64,
    held_drive: f64,
    /// TF models: the (unscaled) output velocity at the previous sample.
    last_velocity: f64,
    fault: Option<Fault>,
    resonances: Resonances,
}

impl Plant {
    /// A plant at rest, running at `rate_hz`. Every field is checked; the error names it.
    pub fn new(cfg: &PlantConfig, rate_hz: f64) -> Result<Self, ConfigError> {
        let rate_hz = check_range("rate_hz", rate_hz, RATE_RANGE_HZ.0, RATE_RANGE_HZ.1)?;
        let period_s = 1.0 / rate_hz;
        check_range("plant.max_substep_s", cfg.max_substep_s, 1e-7, 1e-2)?;
        check_range("plant.tf_drive_gain_m", cfg.tf_drive_gain_m, 1e-6, 10.0)?;
        check_range("plant.schedule_update_s", cfg.schedule_update_s, 0.0, 10.0)?;
        let model = match cfg.model {
            ModelKind::Hydraulic => Model::Hydraulic {
                model: HydraulicModel::new(cfg.hydraulic.clone())?,
                x: HydraulicState::zeros(),
                substeps: (period_s / cfg.max_substep_s).ceil().max(1.0) as u32,
            },
            ModelKind::PaperEq35 | ModelKind::Tf => {
                let tf = if cfg.model == ModelKind::PaperEq35 {
                    TfConfig::paper_eq35()
                } else {
                    cfg.tf.clone()
                };
                Model::Tf {
                    model: TfModel::new(&tf, period_s, "plant.tf")?,
                    x: TfState::zeros(),
                    gain_m: cfg.tf_drive_gain_m,
                }
            }
        };
        let segments = resolve(&cfg.schedule, |param, index| match (&model, param) {
            (Model::Hydraulic { model, .. }, DriftParam::SpecimenStiffness) => {
                Some(model.params().k_n_m)
            }
            (Model::Hydraulic { model, .. }, DriftParam::SpecimenMass) => {
                Some(model.params().specimen_mass_kg)
            }
            (Model::Tf { model, .. }, p) => model.factor(p.factor()?, index),
            _ => None,
        })?;
        let mut plant = Self {
            model,
            sensors: Sensors::new(&cfg.sensors)?,
            faults: SensorFaults::new(&cfg.faults, rate_hz)?,
            segments,
            schedule_every: ((cfg.schedule_update_s * rate_hz).round() as u64).max(1),
            period_s,
            cycle: 0,
            held_drive: 0.0,
            last_velocity: 0.0,
            fault: None,
            resonances: Resonances::default(),
        };
        plant.update_resonances();
        plant.apply_schedule();
        Ok(plant)
    }

    /// Loop period T, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Cycles stepped so far (the index k of the next sample).
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// Clears the fault latch; the valve follows the drive again.
    pub fn clear_fault(&mut self) {
        self.fault = None;
    }

    /// Ground truth: the plant's resonances at this instant (natural frequencies, Hz).
    pub fn resonances(&self) -> &Resonances {
        &self.resonances
    }

    /// Table motion per unit drive, (jω)ⁿ X_p(jω)/U(jω) (n = 0 displacement, 1 velocity,
    /// 2 acceleration), of the model linearised at rest (uses the heap: for reports and
    /// ground truth, not for the loop).
    pub fn motion_response(&self, f_hz: f64, derivative: i32) -> nalgebra::Complex<f64> {
        let s = nalgebra::Complex::new(0.0, core::f64::consts::TAU * f_hz);
        let g = match &self.model {
            Model::Hydraulic { model, .. } => {
                let (a, b) = model.linearise(&HydraulicState::zeros(), 0.0);
                let rated = model.params().rated_current_a;
                crate::tf::solve_response(
                    7,
                    s,
                    |i, j| a[(i, j)],
                    |i| b[i] * rated,
                    |i| {
                        if i == crate::hydraulic::IX_XP {
                            1.0
                        } else {
                            0.0
                        }
                    },
                )
            }
            Model::Tf { model, gain_m, .. } => model.continuous_response(f_hz) * *gain_m,
        };
        g * s.powi(derivative)
    }

    /// What the controller samples per unit drive at `f_hz`, exactly for the model
    /// linearised at rest and driven through the zero-order hold: (displacement, m;
    /// acceleration, m/s²) as read at the sample instants (transfer-function models read the
    /// mean acceleration over the last period, as [`Plant::exact`] does). For loop analysis
    /// (uses the heap; not for the loop).
    pub fn sampled_response(&self, f_hz: f64) -> (nalgebra::Complex<f64>, nalgebra::Complex<f64>) {
        let w_t = core::f64::consts::TAU * f_hz * self.period_s;
        self.sampled_response_z(nalgebra::Complex::from_polar(1.0, w_t))
    }

    /// [`Plant::sampled_response`] as transfer functions of z, at any complex z.
    pub fn sampled_response_z(
        &self,
        z: nalgebra::Complex<f64>,
    ) -> (nalgebra::Complex<f64>, nalgebra::Complex<f64>) {
        match &self.model {
            Model::Hydraulic { model, .. } => {
                let (a, b) = model.linearise(&HydraulicState::zeros(), 0.0);
                let rated = model.params().rated_current_a;
                let n = crate::hydraulic::HYDRAULIC_STATES;
                // Φ, Γ of the zero-order hold from one exponential of the augmented matrix.
                let mut m = nalgebra::DMatrix::<f64>::zeros(n + 1, n + 1);
                for i in 0..n {
                    for j in 0..n {
                        m[(i, j)] = a[(i, j)] * self.period_s;
                    }
                    m[(i, n)] = b[i] * rated * self.period_s;
                }
                let e = m.exp();
                let response = |c: &dyn Fn(usize) -> f64| {
                    crate::tf::solve_response(n, z, |i, j| e[(i, j)], |i| e[(i, n)], c)
                };
                let d = response(&|i| {
                    if i == crate::hydraulic::IX_XP {
                        1.0
                    } else {
                        0.0
                    }
                });
                // ẍ_p is row IX_VP of the linear model (no feedthrough of the current).
                let acc = response(&|j| a[(crate::hydraulic::IX_VP, j)]);
                (d, acc)
            }
            Model::Tf { model, gain_m, .. } => {
                let (d, v) = model.discrete_responses_z(z);
                let one = nalgebra::Complex::new(1.0, 0.0);
                (d * *gain_m, v * *gain_m * (one - z.inv()) / self.period_s)
            }
        }
    }

    /// Ground truth for a detector: the frequency of the peak of |(jω)ⁿ X_p/U| near each
    /// resonance, Hz (a notch must sit on the response peak, which the zeros and the other
    /// modes move away from the natural frequency: eq 35's displacement response peaks at
    /// 38.9 and 66.3 Hz, not 39 and 65). Scans ±20 % around each mode at 0.05 Hz, then
    /// refines by golden section (heap; not for the loop).
    pub fn resonance_peaks_hz(&self, derivative: i32) -> Vec<f64> {
        let modes = self.resonances.as_slice();
        let mag = |f: f64| self.motion_response(f, derivative).norm();
        modes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let lo_n = if i > 0 {
                    0.5 * (m.f_hz + modes[i - 1].f_hz)
                } else {
                    0.0
                };
                let hi_n = modes
                    .get(i + 1)
                    .map_or(f64::INFINITY, |n| 0.5 * (m.f_hz + n.f_hz));
                let (lo, hi) = ((0.8 * m.f_hz).max(lo_n), (1.2 * m.f_hz).min(hi_n));
                let steps = ((hi - lo) / 0.05).ceil() as usize;
                let best = (0..=steps)
                    .map(|k| lo + (hi - lo) * k as f64 / steps as f64)
                    .fold((m.f_hz, 0.0), |b, f| {
                        let v = mag(f);
                        if v > b.1 { (f, v) } else { b }
                    })
                    .0;
                golden_max(&mag, best - 0.05, best + 0.05)
            })
            .collect()
    }

    /// The exact physical quantities at t = kT (no noise, no quantisation).
    pub fn exact(&self) -> Measurements {
        match &self.model {
            Model::Hydraulic { model, x, .. } => {
                let (a_p, a_s) = model.accelerations(x);
                Measurements {
                    displacement_m: x[3],
                    velocity_m_s: x[4],
                    acceleration_m_s2: a_p,
                    specimen_acceleration_m_s2: a_s,
                    load_pressure_pa: x[2],
                    spool_a: x[0],
                }
            }
            Model::Tf { model, x, gain_m } => {
                let (d, v, a) = model.outputs(x, self.held_drive);
                // A relative-degree-2 G(s) (eq 35) turns every step of the held drive into a
                // step of acceleration; a real accelerometer's anti-alias filter does not pass
                // that. The transducer therefore reads the mean acceleration over the last
                // period, (v_k − v_{k−1})/T (an integrating converter), from cycle 1 on.
                let mean_a = if self.cycle == 0 {
                    a
                } else {
                    (v - self.last_velocity) / self.period_s
                };
                Measurements {
                    displacement_m: d * gain_m,
                    velocity_m_s: v * gain_m,
                    acceleration_m_s2: mean_a * gain_m,
                    ..Measurements::default()
                }
            }
        }
    }

    /// Reads the transducers at t = kT (noise and ADC applied, then the scheduled sensor
    /// faults). Transfer-function models have no specimen, pressure or spool transducer:
    /// those read 0.
    pub fn sample(&mut self) -> Measurements {
        let exact = self.exact();
        let channels = match self.model {
            Model::Hydraulic { .. } => 6,
            Model::Tf { .. } => 3,
        };
        let mut m = self.sensors.measure(&exact, channels);
        self.faults.apply(self.cycle, &mut m);
        m
    }

    /// Applies `drive` (normalised valve command in [-1, 1]) over one period and advances
    /// to cycle k + 1. A NaN or out-of-range drive closes the valve and latches a fault.
    pub fn step(&mut self, drive: f64) {
        if !drive.is_finite() {
            self.fault = Some(Fault::DriveNotFinite);
        } else if drive.abs() > 1.0 {
            self.fault = Some(Fault::DriveOutOfRange);
        }
        let u = if self.fault.is_some() { 0.0 } else { drive };
        self.held_drive = u;
        if let Model::Tf { model, x, .. } = &self.model {
            self.last_velocity = model.velocity(x);
        }
        let finite = match &mut self.model {
            Model::Hydraulic { model, x, substeps } => {
                model.advance(
                    x,
                    u * model.params().rated_current_a,
                    self.period_s,
                    *substeps,
                );
                let ok = x.iter().all(|v| v.is_finite());
                if !ok {
                    *x = HydraulicState::zeros();
                }
                ok
            }
            Model::Tf { model, x, .. } => {
                model.step(x, u);
                let ok = x.iter().all(|v| v.is_finite());
                if !ok {
                    *x = TfState::zeros();
                }
                ok
            }
        };
        if !finite {
            self.fault = Some(Fault::StateNotFinite);
            self.held_drive = 0.0;
        }
        self.cycle += 1;
        if self.cycle.is_multiple_of(self.schedule_every) && !self.segments.is_empty() {
            self.apply_schedule();
        }
    }

    fn apply_schedule(&mut self) {
        let t_s = self.cycle as f64 * self.period_s;
        let mut changed = false;
        for seg in self.segments.iter_mut() {
            let Some(v) = seg.value_at(t_s) else { continue };
            changed = true;
            match (&mut self.model, seg.param) {
                (Model::Hydraulic { model, .. }, DriftParam::SpecimenStiffness) => {
                    model.set_specimen_stiffness(v)
                }
                (Model::Hydraulic { model, .. }, DriftParam::SpecimenMass) => {
                    model.set_specimen_mass(v)
                }
                (Model::Tf { model, x, .. }, p) => {
                    if let Some(which) = p.factor() {
                        model.set_factor(which, seg.index, v, x, self.held_drive);
                    }
                }
                _ => {}
            }
        }
        if changed {
            self.update_resonances();
        }
    }

    fn update_resonances(&mut self) {
        self.resonances = match &self.model {
            Model::Hydraulic { model, .. } => hydraulic_resonances(model),
            Model::Tf { model, .. } => *model.resonances(),
        };
    }
}

/// Maximiser of a unimodal `f` on [a, b] by golden-section search (to 1e-6 Hz).
fn golden_max(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    while b - a > 1e-6 {
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
        c = b - r * (b - a);
        d = a + r * (b - a);
    }
    0.5 * (a + b)
}

/// Lightly damped modes of the hydraulic model linearised at rest (statically sized Schur
/// decomposition: no heap).
fn hydraulic_resonances(model: &HydraulicModel) -> Resonances {
    let (a, _) = model.linearise(&HydraulicState::zeros(), 0.0);
    match nalgebra::linalg::Schur::try_new(a, f64::EPSILON, 10_000) {
        Some(s) => Resonances::from_eigenvalues(&s.complex_eigenvalues()),
        None => Resonances::default(),
    }
}

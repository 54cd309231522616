//! The nonlinear valve-controlled hydraulic actuator with a spring–mass–damper specimen
//! (paper section 2, eqs 4–11, parameters of Table 2).
//!
//! State, in this order (see [`HydraulicState`]):
//!
//! | index | symbol | meaning | unit |
//! |---|---|---|---|
//! | 0 | x_v | spool position, in ampere-equivalent (the current that holds it there) | A |
//! | 1 | ẋ_v | spool rate | A/s |
//! | 2 | p_L | load pressure p1 − p2 | Pa |
//! | 3 | x_p | table (actuator) displacement | m |
//! | 4 | ẋ_p | table velocity | m/s |
//! | 5 | x_s | specimen displacement | m |
//! | 6 | ẋ_s | specimen velocity | m/s |
//!
//! Equations:
//! - eq 4, servo valve as a second-order lag from current I to spool x_v:
//!   ẍ_v = ω_sv² (I − x_v) − 2 ζ_sv ω_sv ẋ_v, with x_v limited to ± the rated current
//!   (spool travel end stops). The spool is measured in ampere-equivalent, so the valve gain
//!   of eq 4 is 1 A/A and Table 2's flow gain K_q (m³/s/A) applies to it directly.
//! - eqs 5–6, the sharp-edged orifice whose partial derivatives are eq 6's K_q and K_c:
//!   q_L = K_q0 x_v √((p_s − sgn(x_v) p_L)/p_s) − K_c0 p_L, with K_q0 = C_d W √(p_s/ρ) the
//!   null-pressure flow gain (Table 2's K_q) and K_c0 the null flow–pressure coefficient
//!   (Table 2's K_c; eq 6 gives zero at x_v = 0, a real valve's null clearance does not).
//!   The radicand is clipped at 0 and p_L is bounded to ±p_s.
//! - eq 9, continuity of both chambers: (V_t/4β_e) ṗ_L = q_L − A ẋ_p − C_t p_L.
//! - eqs 10–11, force balance: m ẍ_p = A p_L − B(ẋ_p − ẋ_s) − K(x_p − x_s) and
//!   m_s ẍ_s = K(x_p − x_s) + B(ẋ_p − ẋ_s).
//!
//! Integration: classic RK4 with the drive held over the loop period (zero-order hold), in
//! equal sub-steps no longer than `max_substep_s`.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_positive, check_range};

/// Number of state variables of the hydraulic model.
pub const HYDRAULIC_STATES: usize = 7;

/// The state vector, in the order of the module table.
pub type HydraulicState = SVector<f64, HYDRAULIC_STATES>;

/// Index of the table displacement x_p in [`HydraulicState`].
pub const IX_XP: usize = 3;
/// Index of the table velocity ẋ_p.
pub const IX_VP: usize = 4;
/// Index of the spool position x_v.
pub const IX_XV: usize = 0;

/// Physical parameters. Defaults: Table 2 of the paper where it gives a value; the rest
/// chosen as documented on each field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HydraulicParams {
    /// Null-pressure flow gain K_q, m³/s/A (Table 2: 2e-3).
    pub kq_m3_s_a: f64,
    /// Null flow–pressure coefficient K_c, m³/s/Pa (Table 2: 3e-12).
    pub kc_m3_s_pa: f64,
    /// Piston effective area A, m² (Table 2: 1.9e-3).
    pub area_m2: f64,
    /// Total leakage coefficient C_t = C_i + C_e/2, m³/s/Pa (Table 2: 9e-17).
    pub ct_m3_s_pa: f64,
    /// Total chamber volume V_t, m³ (Table 2: 3.78e-4).
    pub vt_m3: f64,
    /// Effective bulk modulus β_e, Pa (Table 2: 6.9e8).
    pub beta_e_pa: f64,
    /// Specimen viscous damping B, N·s/m (Table 2: 3.2e3).
    pub b_n_s_m: f64,
    /// Specimen spring stiffness K, N/m (Table 2: 1.7e6).
    pub k_n_m: f64,
    /// Table (platen + piston) mass m, kg. Not in the paper; 100 kg puts the oil-column mode
    /// at 84 Hz, inside the paper's 20–100 Hz band.
    pub table_mass_kg: f64,
    /// Specimen mass m_s, kg. Not in the paper; 50 kg puts the specimen mode at 28 Hz
    /// (ζ ≈ 0.16 with Table 2's B), inside the band.
    pub specimen_mass_kg: f64,
    /// Supply pressure p_s, Pa. Not in the paper; 21 MPa is the common industrial supply.
    pub supply_pressure_pa: f64,
    /// Servo-valve natural frequency ω_sv/2π, Hz. Not in the paper; 150 Hz is a typical
    /// two-stage valve, above the table's modes so that they, not the valve, dominate.
    pub valve_natural_freq_hz: f64,
    /// Servo-valve damping ζ_sv. Not in the paper; 0.7 is typical.
    pub valve_damping: f64,
    /// Rated valve current, A: a drive of ±1 is ± this current, and the spool stops at it.
    /// Not in the paper; 0.3 A gives a no-load table speed K_q·I/A of 0.32 m/s, enough for
    /// the paper's 3 m/s² sine at 3 Hz (0.16 m/s).
    pub rated_current_a: f64,
}

impl Default for HydraulicParams {
    fn default() -> Self {
        Self {
            kq_m3_s_a: 2e-3,
            kc_m3_s_pa: 3e-12,
            area_m2: 1.9e-3,
            ct_m3_s_pa: 9e-17,
            vt_m3: 3.78e-4,
            beta_e_pa: 6.9e8,
            b_n_s_m: 3.2e3,
            k_n_m: 1.7e6,
            table_mass_kg: 100.0,
            specimen_mass_kg: 50.0,
            supply_pressure_pa: 21e6,
            valve_natural_freq_hz: 150.0,
            valve_damping: 0.7,
            rated_current_a: 0.3,
        }
    }
}

impl HydraulicParams {
    /// Checks every field; the error names the first bad one (`prefix.field`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{prefix}.{name}");
        check_positive(&f("kq_m3_s_a"), self.kq_m3_s_a)?;
        check_range(&f("kc_m3_s_pa"), self.kc_m3_s_pa, 0.0, 1e-6)?;
        check_positive(&f("area_m2"), self.area_m2)?;
        check_range(&f("ct_m3_s_pa"), self.ct_m3_s_pa, 0.0, 1e-6)?;
        check_positive(&f("vt_m3"), self.vt_m3)?;
        check_positive(&f("beta_e_pa"), self.beta_e_pa)?;
        check_range(&f("b_n_s_m"), self.b_n_s_m, 0.0, 1e9)?;
        check_positive(&f("k_n_m"), self.k_n_m)?;
        check_positive(&f("table_mass_kg"), self.table_mass_kg)?;
        check_positive(&f("specimen_mass_kg"), self.specimen_mass_kg)?;
        check_positive(&f("supply_pressure_pa"), self.supply_pressure_pa)?;
        check_range(
            &f("valve_natural_freq_hz"),
            self.valve_natural_freq_hz,
            1.0,
            1e5,
        )?;
        check_range(&f("valve_damping"), self.valve_damping, 0.01, 10.0)?;
        check_positive(&f("rated_current_a"), self.rated_current_a)?;
        Ok(())
    }

    /// Hydraulic spring stiffness K_h = 4 β_e A² / V_t, N/m (below eq 12).
    pub fn hydraulic_stiffness_n_m(&self) -> f64 {
        4.0 * self.beta_e_pa * self.area_m2 * self.area_m2 / self.vt_m3
    }
}

/// The hydraulic model: parameters plus the integrator settings. The state lives outside,
/// so one model can advance any number of states (reference runs, linearisation).
#[derive(Debug, Clone)]
pub struct HydraulicModel {
    params: HydraulicParams,
    /// 4 β_e / V_t, Pa/m³ (cached).
    four_beta_over_vt: f64,
    omega_sv: f64,
}

impl HydraulicModel {
    /// A model of validated parameters.
    pub fn new(params: HydraulicParams) -> Result<Self, ConfigError> {
        params.validate("plant.hydraulic")?;
        Ok(Self {
            four_beta_over_vt: 4.0 * params.beta_e_pa / params.vt_m3,
            omega_sv: core::f64::consts::TAU * params.valve_natural_freq_hz,
            params,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &HydraulicParams {
        &self.params
    }

    /// Changes the specimen stiffness K (N/m) under running state (the drift schedule).
    pub fn set_specimen_stiffness(&mut self, k_n_m: f64) {
        self.params.k_n_m = k_n_m;
    }

    /// Changes the specimen mass m_s (kg) under running state (the drift schedule).
    pub fn set_specimen_mass(&mut self, m_s_kg: f64) {
        self.params.specimen_mass_kg = m_s_kg;
    }

    /// Load flow q_L of eq 5 with the orifice law behind eq 6, m³/s.
    fn load_flow(&self, x_v: f64, p_l: f64) -> f64 {
        let p = &self.params;
        let sign = if x_v >= 0.0 { 1.0 } else { -1.0 };
        let drop = (p.supply_pressure_pa - sign * p_l).max(0.0);
        p.kq_m3_s_a * x_v * (drop / p.supply_pressure_pa).sqrt() - p.kc_m3_s_pa * p_l
    }

    /// Time derivative of the state for a valve current `current_a` (eqs 4, 5, 9, 10, 11).
    pub fn derivative(&self, x: &HydraulicState, current_a: f64) -> HydraulicState {
        let p = &self.params;
        let (x_v, xv_rate, p_l) = (x[0], x[1], x[2]);
        let (v_p, x_rel, v_rel) = (x[4], x[3] - x[5], x[4] - x[6]);
        let w = self.omega_sv;
        let spool_acc = w * w * (current_a - x_v) - 2.0 * p.valve_damping * w * xv_rate;
        let q_l = self.load_flow(x_v, p_l);
        let p_l_rate = self.four_beta_over_vt * (q_l - p.area_m2 * v_p - p.ct_m3_s_pa * p_l);
        let spring_damper_n = p.k_n_m * x_rel + p.b_n_s_m * v_rel;
        let a_p = (p.area_m2 * p_l - spring_damper_n) / p.table_mass_kg;
        let a_s = spring_damper_n / p.specimen_mass_kg;
        HydraulicState::from([xv_rate, spool_acc, p_l_rate, v_p, a_p, x[6], a_s])
    }

    /// Advances `x` by `dt_s` with `substeps` RK4 steps, the current held (zero-order hold).
    pub fn advance(&self, x: &mut HydraulicState, current_a: f64, dt_s: f64, substeps: u32) {
        let h = dt_s / f64::from(substeps.max(1));
        for _ in 0..substeps.max(1) {
            let k1 = self.derivative(x, current_a);
            let k2 = self.derivative(&(*x + k1 * (0.5 * h)), current_a);
            let k3 = self.derivative(&(*x + k2 * (0.5 * h)), current_a);
            let k4 = self.derivative(&(*x + k3 * h), current_a);
            *x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            self.enforce_limits(x);
        }
    }

    /// Spool end stops at ± rated current, load pressure within ± supply pressure.
    fn enforce_limits(&self, x: &mut HydraulicState) {
        let stop = self.params.rated_current_a;
        if x[0].abs() > stop {
            x[0] = x[0].clamp(-stop, stop);
            x[1] = 0.0;
        }
        let ps = self.params.supply_pressure_pa;
        x[2] = x[2].clamp(-ps, ps);
    }

    /// Jacobian of [`Self::derivative`] at (`x0`, `current0`) by central differences, with
    /// steps scaled to each state's natural size. Returns (∂f/∂x, ∂f/∂I).
    pub fn linearise(
        &self,
        x0: &HydraulicState,
        current0: f64,
    ) -> (
        SMatrix<f64, HYDRAULIC_STATES, HYDRAULIC_STATES>,
        HydraulicState,
    ) {
        let p = &self.params;
        let scale = [
            p.rated_current_a,
            p.rated_current_a * self.omega_sv,
            p.supply_pressure_pa,
            1e-3,
            1e-2,
            1e-3,
            1e-2,
        ];
        let mut a = SMatrix::<f64, HYDRAULIC_STATES, HYDRAULIC_STATES>::zeros();
        for (j, s) in scale.iter().enumerate() {
            let h = 1e-6 * s;
            let (mut xp, mut xm) = (*x0, *x0);
            xp[j] += h;
            xm[j] -= h;
            let col = (self.derivative(&xp, current0) - self.derivative(&xm, current0)) / (2.0 * h);
            a.set_column(j, &col);
        }
        let h = 1e-6 * p.rated_current_a;
        let b = (self.derivative(x0, current0 + h) - self.derivative(x0, current0 - h)) / (2.0 * h);
        (a, b)
    }

    /// Table acceleration ẍ_p and specimen acceleration ẍ_s at state `x`, m/s².
    pub fn accelerations(&self, x: &HydraulicState) -> (f64, f64) {
        let d = self.derivative(x, 0.0);
        (d[4], d[6])
    }
}

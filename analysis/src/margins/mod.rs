//! `shaketable margins`: the loop's gain and phase margins and its closed-loop acceleration
//! bandwidth, without notches and with the notch set the detector converges to — from the
//! linearised loop ([`linear`]) and measured through the real process set ([`measure`]) —
//! and their Bode plot ([`plot`]).

pub mod linear;
pub mod measure;
pub mod plot;

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

use linear::{LinearLoop, Margins, bandwidth_hz, log_grid, margins};
use shaketable_bench::config::RunConfig;

/// The tracking bandwidth is read above this frequency (below it the input filter of eq 1
/// shapes the reference), Hz.
pub const BANDWIDTH_FROM_HZ: f64 = 1.0;

/// T = L / (1 + L): the feedback loop's closed-loop response (the same for displacement,
/// velocity and acceleration).
pub fn complementary(l: &[Complex<f64>]) -> Vec<Complex<f64>> {
    l.iter().map(|l| l / (1.0 + l)).collect()
}

/// Margins and bandwidth of one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// −20 log₁₀|L| at the phase crossover nearest instability, dB; null: no phase
    /// crossover (an infinite margin). An unstable loop reports ≤ 0.
    pub gain_margin_db: Option<f64>,
    /// 180° + ∠L at the gain crossover with the least margin, deg; null: |L| < 1
    /// everywhere.
    pub phase_margin_deg: Option<f64>,
    /// The feedback loop's closed-loop bandwidth: where |L / (1 + L)| first falls below
    /// −3 dB, Hz (what the feedback gains buy; null without a feedback loop).
    pub bandwidth_hz: Option<f64>,
    /// The table's: where |a / a_r| (feedforward and feedback, eqs 2–3) first falls below
    /// −3 dB above 1 Hz, Hz (a notch's dip counts).
    pub tracking_bandwidth_hz: Option<f64>,
    /// Where |L| = 1, Hz.
    pub gain_crossover_hz: Option<f64>,
    /// Where ∠L = −180°, Hz.
    pub phase_crossover_hz: Option<f64>,
}

impl Figures {
    fn of(
        m: Margins,
        loop_hz: &[f64],
        loop_gain: &[Complex<f64>],
        tracking_hz: &[f64],
        tracking: &[Complex<f64>],
    ) -> Self {
        Self {
            gain_margin_db: m.gain_margin_db,
            phase_margin_deg: m.phase_margin_deg,
            bandwidth_hz: bandwidth_hz(loop_hz, &complementary(loop_gain), 0.0),
            tracking_bandwidth_hz: bandwidth_hz(tracking_hz, tracking, BANDWIDTH_FROM_HZ),
            gain_crossover_hz: m.gain_crossover_hz,
            phase_crossover_hz: m.phase_crossover_hz,
        }
    }
}

/// One case: the model's figures (the top-level keys), its stability, and the measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// From the linearised loop.
    #[serde(flatten)]
    pub model: Figures,
    /// The linearised closed loop has no pole outside the unit circle.
    pub stable: bool,
    /// Its closed-loop poles outside the unit circle (argument principle).
    pub unstable_poles: i64,
    /// Centres of the notches in the loop, Hz (empty without notches).
    pub notch_centres_hz: Vec<f64>,
    /// Measured through the process set (lockstep); null when not measured.
    pub measured: Option<MeasuredCase>,
}

/// A measured case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuredCase {
    /// The figures from the measured responses (null when the run tripped).
    pub figures: Option<Figures>,
    /// The trip that ended the measurement run (an unstable loop trips).
    pub trip: Option<protocol::Trip>,
    /// Injected tones / reference tones.
    pub tones: [usize; 2],
}

/// `shaketable margins --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Plant model.
    pub plant_model: String,
    /// The loop without notches.
    pub without_notches: Case,
    /// The loop with the notch set the detector converged to (in `sim`, which the lockstep
    /// process set equals bit for bit).
    pub with_notches: Case,
}

/// The responses behind a case, for the plot.
#[derive(Debug, Clone)]
pub struct Curves {
    /// Frequencies, Hz.
    pub f_hz: Vec<f64>,
    /// L on them.
    pub loop_gain: Vec<Complex<f64>>,
    /// T_a on them.
    pub tracking: Vec<Complex<f64>>,
    /// The measurement, if any.
    pub measured: Option<measure::Measured>,
}

/// The notch set the detector converges to: the reference simulation of `cfg` with the
/// reference off, run to the end of `plan`'s identification.
pub fn converged_notches(
    cfg: &RunConfig,
    plan: &measure::Plan,
) -> anyhow::Result<Vec<protocol::BiquadCoeffs>> {
    let mut c = cfg.clone();
    c.controller.reference = controller::reference::ReferenceKind::None;
    c.controller.notches_enabled = true;
    c.detector.excite_until_s = plan.identify_s;
    let mut sim = shaketable_bench::sim::Simulation::new(&c)?;
    sim.run((plan.start_s * c.rate_hz) as u64, |_| {});
    if let Some(t) = sim.guard().tripped() {
        anyhow::bail!("the identification run tripped before a notch set converged: {t}");
    }
    let sections = sim.controller().notches().sections().to_vec();
    anyhow::ensure!(
        !sections.is_empty(),
        "the detector published no notch set within {} s",
        plan.start_s
    );
    Ok(sections)
}

/// The analysis of one case; `measure` also runs it through the process set.
pub fn case(
    cfg: &RunConfig,
    sections: &[protocol::BiquadCoeffs],
    measure_it: bool,
) -> anyhow::Result<(Case, Curves)> {
    let model = LinearLoop::new(cfg, sections)?;
    let f_hz = log_grid(0.1, 0.45 * cfg.rate_hz, 6000);
    let loop_gain: Vec<_> = f_hz
        .iter()
        .map(|f| model.loop_gain(model.z_of(*f)))
        .collect();
    let tracking: Vec<_> = f_hz.iter().map(|f| model.tracking(*f)).collect();
    let m = margins(&f_hz, &loop_gain);
    let figures = Figures::of(m, &f_hz, &loop_gain, &f_hz, &tracking);
    let unstable_poles = model.unstable_poles();
    let period = 1.0 / cfg.rate_hz;
    let notch_centres_hz = sections
        .iter()
        .filter_map(controller::notch_cascade::notch_centre_cos)
        .map(|l| l.clamp(-1.0, 1.0).acos() / (core::f64::consts::TAU * period))
        .collect();
    let mut case = Case {
        model: figures.clone(),
        stable: unstable_poles == 0,
        unstable_poles,
        notch_centres_hz,
        measured: None,
    };
    let mut curves = Curves {
        f_hz,
        loop_gain,
        tracking,
        measured: None,
    };
    if measure_it {
        let mut c = cfg.clone();
        c.controller.notches_enabled = !sections.is_empty();
        let plan = measure::Plan::for_config(&c);
        let top = (0.4 * cfg.rate_hz).min(400.0);
        let mut wanted = log_grid(1.0, top, 48);
        for f in [
            m.gain_crossover_hz,
            m.phase_crossover_hz,
            figures.bandwidth_hz,
            figures.tracking_bandwidth_hz,
        ]
        .into_iter()
        .flatten()
        {
            wanted.extend([0.97 * f, 0.99 * f, f, 1.01 * f, 1.03 * f]);
        }
        let (loop_hz, tracking_hz) = measure::tone_grids(&wanted, plan.resolution_hz);
        let exp = measure::experiment(&c, &plan, &model, &loop_hz, &[]);
        let mut got = measure::run(&exp, &plan, &loop_hz, &[])?;
        if got.trip.is_none() {
            let exp = measure::experiment(&c, &plan, &model, &[], &tracking_hz);
            let t = measure::run(&exp, &plan, &[], &tracking_hz)?;
            got.tracking_hz = t.tracking_hz;
            got.tracking = t.tracking;
            got.trip = t.trip;
        }
        let figures = got.trip.is_none().then(|| {
            Figures::of(
                margins(&got.loop_hz, &got.loop_gain),
                &got.loop_hz,
                &got.loop_gain,
                &got.tracking_hz,
                &got.tracking,
            )
        });
        case.measured = Some(MeasuredCase {
            figures,
            trip: got.trip.clone(),
            tones: [loop_hz.len(), tracking_hz.len()],
        });
        curves.measured = Some(got);
    }
    Ok((case, curves))
}

/// Both cases of `cfg`.
pub fn report(cfg: &RunConfig, measure_it: bool) -> anyhow::Result<(Report, [Curves; 2])> {
    let plan = measure::Plan::for_config(cfg);
    let sections = converged_notches(cfg, &plan)?;
    let (without, c0) = case(cfg, &[], measure_it)?;
    let (with, c1) = case(cfg, &sections, measure_it)?;
    Ok((
        Report {
            rate_hz: cfg.rate_hz,
            plant_model: format!("{:?}", cfg.plant.model),
            without_notches: without,
            with_notches: with,
        },
        [c0, c1],
    ))
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "none".to_owned(), |x| format!("{x:.2} {unit}"))
}

impl Report {
    /// The text table.
    pub fn render(&self) -> String {
        let mut out = format!(
            "margins of the {} loop at {} Hz, broken at the valve\n",
            self.plant_model, self.rate_hz
        );
        for (name, c) in [
            ("without notches", &self.without_notches),
            ("with notches", &self.with_notches),
        ] {
            out += &format!(
                "{name:<16} model:    gain margin {} (at {}), phase margin {} (at {}), bandwidth {} (tracking {}), {}\n",
                opt(c.model.gain_margin_db, "dB"),
                opt(c.model.phase_crossover_hz, "Hz"),
                opt(c.model.phase_margin_deg, "deg"),
                opt(c.model.gain_crossover_hz, "Hz"),
                opt(c.model.bandwidth_hz, "Hz"),
                opt(c.model.tracking_bandwidth_hz, "Hz"),
                if c.stable {
                    "stable".to_owned()
                } else {
                    format!(
                        "UNSTABLE ({} poles outside the unit circle)",
                        c.unstable_poles
                    )
                }
            );
            match &c.measured {
                Some(MeasuredCase {
                    figures: Some(f),
                    tones,
                    ..
                }) => {
                    out += &format!(
                        "{:<16} measured: gain margin {} (at {}), phase margin {} (at {}), bandwidth {} (tracking {}) ({} + {} tones, lockstep)\n",
                        "",
                        opt(f.gain_margin_db, "dB"),
                        opt(f.phase_crossover_hz, "Hz"),
                        opt(f.phase_margin_deg, "deg"),
                        opt(f.gain_crossover_hz, "Hz"),
                        opt(f.bandwidth_hz, "Hz"),
                        opt(f.tracking_bandwidth_hz, "Hz"),
                        tones[0],
                        tones[1]
                    );
                }
                Some(MeasuredCase { trip: Some(t), .. }) => {
                    out += &format!("{:<16} measured: the run tripped, {t}\n", "");
                }
                _ => {}
            }
            if !c.notch_centres_hz.is_empty() {
                let hz: Vec<String> = c
                    .notch_centres_hz
                    .iter()
                    .map(|f| format!("{f:.2}"))
                    .collect();
                out += &format!("{:<16} notches at {} Hz\n", "", hz.join(", "));
            }
        }
        out
    }
}

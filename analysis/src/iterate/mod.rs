//! `shaketable iterate`: iterative replication of a time-history reference (an earthquake
//! record) by time-waveform replication ([`twr`]).
//!
//! The desired motion d is the record as the controller asks for it: the configured
//! reference through the input filter of eq 1 (a_r; its 0.4 Hz corner keeps the
//! displacement bounded), which is also what `tracking_error` measures. Run 0 plays the
//! record; after each run the command → acceleration frequency response is re-estimated from
//! every run so far, and the command is corrected by its regularised inverse applied to the
//! error d − a. Run i's command is written as `iteration-i.txt` (one value per line, the
//! sample interval in `iteration-i.toml`, a configuration `shaketable run` accepts as it
//! is), and the errors of every run to `iterate.json`.
//!
//! Each run uses another sensor-noise seed: noise is not repeatable on a rig, and an
//! iteration must not learn to cancel it.

pub mod twr;

use std::path::{Path, PathBuf};

use anyhow::Context;
use controller::input_filter::InputFilter;
use controller::reference::{Reference, ReferenceKind};
use serde::{Deserialize, Serialize};

use shaketable_bench::config::RunConfig;
use twr::{FrfEstimate, UpdateSettings, band_limited, correction, rms_and_peak};

use crate::response_spectrum::rrs::{self, RrsJudgement};

/// After the record, the run goes on this long (the table's settling is corrected too), s.
pub const TAIL_S: f64 = 1.0;
/// Command files are written at this rate when the loop rate is a multiple of it, Hz.
pub const COMMAND_RATE_HZ: f64 = 1000.0;

/// Where each run happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunMode {
    /// The reference simulation (one process, bit-for-bit equal to lockstep).
    Sim,
    /// The process set in lockstep.
    Lockstep,
    /// The process set in real time.
    Realtime,
}

/// The error d − a of one run over the record and its tail.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorFigures {
    /// RMS of d − a, m/s².
    pub rms_error_m_s2: f64,
    /// Max |d − a|, m/s².
    pub max_error_m_s2: f64,
    /// RMS of d − a in the judged band (content above `judged_band_hz` removed), m/s².
    pub rms_error_in_band_m_s2: f64,
    /// Max |d − a| in the judged band, m/s².
    pub max_error_in_band_m_s2: f64,
}

impl ErrorFigures {
    fn of(e: &[f64], rate_hz: f64, band_hz: f64) -> Self {
        let (rms, max) = rms_and_peak(e);
        let (rms_in_band, max_in_band) = rms_and_peak(&band_limited(e, rate_hz, band_hz));
        Self {
            rms_error_m_s2: rms,
            max_error_m_s2: max,
            rms_error_in_band_m_s2: rms_in_band,
            max_error_in_band_m_s2: max_in_band,
        }
    }
}

/// One run's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationResult {
    /// 0: the record as it is; i: after i corrections.
    pub iteration: usize,
    /// Its error.
    #[serde(flatten)]
    pub error: ErrorFigures,
    /// The command this run played.
    pub command_file: String,
    /// The configuration that plays it (`shaketable run --config …`).
    pub config_file: String,
    /// The interlock that tripped, if one did (the iteration stops there).
    pub trip: Option<protocol::Trip>,
    /// Cycles whose acceleration was not in the recording (real time), filled by the last.
    pub missing_cycles: u64,
    /// Cycles whose drive missed its deadline (real time; the plant held the last one).
    pub deadline_misses: u64,
    /// An `rrs` reference: the TRS of this run's measured motion against the RRS.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trs: Option<RrsJudgement>,
}

/// `iterate.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterateReport {
    /// Where the runs happened.
    pub mode: RunMode,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Length of the record and its tail, s.
    pub window_s: f64,
    /// RMS of the desired motion over the window, m/s².
    pub reference_rms_m_s2: f64,
    /// Peak of the desired motion, m/s².
    pub reference_peak_m_s2: f64,
    /// The band errors are also judged in: the record's own (half its sample rate), Hz.
    pub judged_band_hz: f64,
    /// The loop's own motion without a reference (a run with the reference off, the same
    /// window): sensor noise measured, and the real motion the feedback makes of the
    /// displacement and velocity sensors' noise. No iteration can go below it.
    pub floor: ErrorFigures,
    /// The interlock that tripped in the floor's run, if one did (its figures are then
    /// meaningless: the loop is unstable by itself).
    pub floor_trip: Option<protocol::Trip>,
    /// The update's settings.
    pub settings: UpdateSettings,
    /// Frequency resolution of the response estimate, Hz.
    pub resolution_hz: f64,
    /// Every run, the uncorrected one first.
    pub iterations: Vec<IterationResult>,
    /// An `rrs` reference: the last run's TRS against the RRS, drawn (`trs.png`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trs_figure: Option<String>,
}

impl IterateReport {
    /// Whether a run (or the floor's) tripped.
    pub fn tripped(&self) -> bool {
        self.floor_trip.is_some() || self.iterations.iter().any(|i| i.trip.is_some())
    }

    /// A table for the terminal.
    pub fn render(&self) -> String {
        let mut s = format!(
            "desired     rms {:.4} m/s², peak {:.3} m/s² over {:.2} s ({:?}, {} Hz)\n\
             error       in % of the desired rms and peak; in band: below {:.1} Hz\n\
             run         rms      max   | in band: rms      max\n",
            self.reference_rms_m_s2,
            self.reference_peak_m_s2,
            self.window_s,
            self.mode,
            self.rate_hz,
            self.judged_band_hz
        );
        let row = |name: String, e: &ErrorFigures, note: String| {
            format!(
                "{name:<9} {:>6.2} %  {:>6.2} %  |       {:>6.2} %  {:>6.2} %{note}\n",
                100.0 * e.rms_error_m_s2 / self.reference_rms_m_s2,
                100.0 * e.max_error_m_s2 / self.reference_peak_m_s2,
                100.0 * e.rms_error_in_band_m_s2 / self.reference_rms_m_s2,
                100.0 * e.max_error_in_band_m_s2 / self.reference_peak_m_s2,
            )
        };
        for r in &self.iterations {
            let mut note = r
                .trip
                .as_ref()
                .map_or(String::new(), |t| format!("  TRIP {}", t.signal));
            if r.deadline_misses > 0 {
                note += &format!("  ({} deadline misses)", r.deadline_misses);
            }
            if let Some(t) = &r.trs {
                note += &format!(
                    "  TRS/RRS {:.0}-{:.0} % {}",
                    100.0 * t.ratio_min,
                    100.0 * t.ratio_max,
                    if t.pass { "PASS" } else { "FAIL" }
                );
            }
            s += &row(format!("{}", r.iteration), &r.error, note);
        }
        let note = match &self.floor_trip {
            Some(t) => format!("  TRIP {} (reference off: unstable by itself)", t.signal),
            None => "  (reference off: the loop's own motion)".to_owned(),
        };
        s += &row("floor".to_owned(), &self.floor, note);
        s
    }
}

/// What `iterate` was asked to do.
#[derive(Debug, Clone)]
pub struct Request {
    /// The configuration with a time-history reference.
    pub cfg: RunConfig,
    /// Corrections (runs: one more).
    pub iterations: usize,
    /// Where the runs happen.
    pub mode: RunMode,
    /// Output directory.
    pub out: PathBuf,
    /// The update.
    pub settings: UpdateSettings,
}

/// The fixed parts of every run: window, desired motion, command sampling.
struct Window {
    rate_hz: f64,
    /// First cycle of the window (the reference's start).
    k0: u64,
    /// Cycles in the window.
    n: usize,
    /// Loop cycles per command sample.
    decim: usize,
    /// d over the window.
    desired: Vec<f64>,
}

impl Window {
    fn new(cfg: &RunConfig, reference: &Reference) -> anyhow::Result<Self> {
        let rate_hz = cfg.rate_hz;
        let record_s = reference.duration_s().context(
            "controller.reference: iterate needs a time history (kind = \"elcentro\", \"file\" or \"rrs\")",
        )?;
        let k0 = (reference.start_s() * rate_hz).round() as u64;
        let n = ((record_s + TAIL_S) * rate_hz).round() as usize;
        let period_s = 1.0 / rate_hz;
        let mut filter = InputFilter::new(&cfg.controller.input_filter, period_s);
        // The filter sees zeros before the start, as in the controller.
        let desired = (0..n)
            .map(|i| {
                let t = (k0 + i as u64) as f64 * period_s;
                filter.step(reference.value(t)).a_m_s2
            })
            .collect();
        let ratio = rate_hz / COMMAND_RATE_HZ;
        let decim = if ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9 {
            ratio.round() as usize
        } else {
            1
        };
        Ok(Self {
            rate_hz,
            k0,
            n,
            decim,
            desired,
        })
    }

    fn command_dt_s(&self) -> f64 {
        self.decim as f64 / self.rate_hz
    }

    fn start_s(&self) -> f64 {
        self.k0 as f64 / self.rate_hz
    }

    /// The command the controller plays from `reference`, at every cycle of the window.
    fn played(&self, reference: &Reference) -> Vec<f64> {
        (0..self.n)
            .map(|i| reference.value((self.k0 + i as u64) as f64 / self.rate_hz))
            .collect()
    }
}

/// Runs the iteration; writes the command files, their configurations and `iterate.json`
/// into `req.out`. `progress(iteration, runs)` is called before each run.
pub fn iterate(
    req: &Request,
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<IterateReport> {
    req.settings.validate().map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create {}", req.out.display()))?;
    let out = std::fs::canonicalize(&req.out)?;
    let cfg0 = &req.cfg;
    let reference0 = build_reference(cfg0)?;
    let w = Window::new(cfg0, &reference0)?;
    let (reference_rms, reference_peak) = rms_and_peak(&w.desired);
    // Iteration 0's command: the record as played (with its fade-in), at the command rate.
    let played0 = w.played(&reference0);
    let mut command: Vec<f64> = played0.iter().step_by(w.decim).copied().collect();
    let band_hz = reference0
        .sample_interval_s()
        .map_or(req.settings.max_hz, |dt| 0.5 / dt);
    let segment = req.settings.segment_samples(w.rate_hz);
    let mut frf = FrfEstimate::new(segment, w.rate_hz);
    let (floor, floor_trip) = floor(cfg0, &w, req.mode, band_hz)?;
    let mut report = IterateReport {
        mode: req.mode,
        rate_hz: w.rate_hz,
        window_s: w.n as f64 / w.rate_hz,
        reference_rms_m_s2: reference_rms,
        reference_peak_m_s2: reference_peak,
        judged_band_hz: band_hz,
        floor,
        floor_trip,
        settings: req.settings,
        resolution_hz: frf.df_hz(),
        iterations: Vec::new(),
        trs_figure: None,
    };
    let mut last_a = Vec::new();
    let runs = req.iterations + 1;
    for i in 0..runs {
        progress(i, runs);
        let command_file = out.join(format!("iteration-{i}.txt"));
        let text: String = command.iter().map(|v| format!("{v:e}\n")).collect();
        std::fs::write(&command_file, text)
            .with_context(|| format!("cannot write {}", command_file.display()))?;
        let cfg = run_config(cfg0, &w, &command_file, i);
        let config_file = out.join(format!("iteration-{i}.toml"));
        std::fs::write(&config_file, cfg.to_toml())
            .with_context(|| format!("cannot write {}", config_file.display()))?;
        let reference = build_reference(&cfg)?;
        let played = w.played(&reference);
        let Measured {
            a,
            trip,
            missing_cycles,
            deadline_misses,
        } = measure(&cfg, &w, req.mode)?;
        let e: Vec<f64> = w.desired.iter().zip(&a).map(|(d, a)| d - a).collect();
        let error = ErrorFigures::of(&e, w.rate_hz, band_hz);
        tracing::info!(iteration = i, ?error, "iterate: run done");
        let tripped = trip.is_some();
        let trs = rrs::judge(&a, 1.0 / w.rate_hz, &cfg0.controller.reference);
        report.iterations.push(IterationResult {
            iteration: i,
            error,
            command_file: command_file.display().to_string(),
            config_file: config_file.display().to_string(),
            trip,
            missing_cycles,
            deadline_misses,
            trs,
        });
        if tripped {
            break;
        }
        frf.add(&played, &a);
        last_a.clone_from(&a);
        if i + 1 < runs {
            let dc = correction(&e, &frf, w.rate_hz, &req.settings);
            for (j, c) in command.iter_mut().enumerate() {
                *c += dc[j * w.decim];
            }
        }
    }
    if report.iterations.last().is_some_and(|r| r.trs.is_some()) {
        let path = out.join("trs.png");
        draw_trs(cfg0, &w, last_a, report.iterations.len() - 1, &path)?;
        report.trs_figure = Some(path.display().to_string());
    }
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(out.join("iterate.json"), json)?;
    Ok(report)
}

/// The TRS of run `i`'s measured motion `a` against the RRS, beside the desired motion's.
fn draw_trs(
    cfg0: &RunConfig,
    w: &Window,
    a: Vec<f64>,
    i: usize,
    path: &Path,
) -> anyhow::Result<()> {
    let kind = &cfg0.controller.reference;
    let (points, settings) = kind.rrs_settings().context("not an rrs reference")?;
    let (lo, hi) = (points[0].0, points[points.len() - 1].0);
    let motion = crate::response_spectrum::Motion {
        source: format!("iteration {i}, the table's measured acceleration"),
        samples_m_s2: a,
        dt_s: 1.0 / w.rate_hz,
        reference_m_s2: Some(w.desired.clone()),
        missing_samples: 0,
        damage: None,
        reference_kind: Some(kind.clone()),
    };
    let freqs = crate::response_spectrum::frequencies_hz(lo, hi)?;
    let spectrum = crate::response_spectrum::compute(&motion, freqs, settings.zeta)?;
    crate::response_spectrum::draw(&spectrum, path)
}

/// The window's error with the reference off: what the loop does by itself.
fn floor(
    cfg0: &RunConfig,
    w: &Window,
    mode: RunMode,
    band_hz: f64,
) -> anyhow::Result<(ErrorFigures, Option<protocol::Trip>)> {
    let mut cfg = cfg0.clone();
    cfg.duration_s = w.start_s() + w.n as f64 / w.rate_hz;
    cfg.controller.reference = ReferenceKind::None;
    let Measured { a, trip, .. } = measure(&cfg, w, mode)?;
    let e: Vec<f64> = a.iter().map(|a| -a).collect();
    Ok((ErrorFigures::of(&e, w.rate_hz, band_hz), trip))
}

fn build_reference(cfg: &RunConfig) -> anyhow::Result<Reference> {
    let c = &cfg.controller;
    let history = shaketable_bench::sim::load_history(cfg)?;
    Reference::new(
        &c.reference,
        c.reference_start_s,
        c.reference_fade_s,
        history,
    )
    .map_err(anyhow::Error::msg)
}

/// Run i's configuration: run 0 plays the configured reference; later runs play the command
/// file (no second fade-in: run 0's command holds it). The run ends with the window; each
/// run its own noise seed.
fn run_config(cfg0: &RunConfig, w: &Window, command_file: &Path, i: usize) -> RunConfig {
    let mut cfg = cfg0.clone();
    cfg.duration_s = w.start_s() + w.n as f64 / w.rate_hz;
    cfg.plant.sensors.seed = cfg0.plant.sensors.seed.wrapping_add(i as u64);
    if i > 0 {
        let path = command_file.display().to_string();
        cfg.controller.reference = match &cfg0.controller.reference {
            // An RRS judges the command's run too.
            ReferenceKind::Rrs { .. } => {
                let mut kind = cfg0.controller.reference.clone();
                if let ReferenceKind::Rrs { command, .. } = &mut kind {
                    *command = Some(controller::reference::RrsCommand {
                        path,
                        dt_s: w.command_dt_s(),
                    });
                }
                kind
            }
            _ => ReferenceKind::File {
                path,
                dt_s: Some(w.command_dt_s()),
                scale: 1.0,
            },
        };
        cfg.controller.reference_start_s = w.start_s();
        cfg.controller.reference_fade_s = 0.0;
    }
    cfg
}

/// One run as `iterate` sees it.
struct Measured {
    /// The measured acceleration over the window.
    a: Vec<f64>,
    trip: Option<protocol::Trip>,
    /// Cycles missing from the recording (filled by the last value).
    missing_cycles: u64,
    deadline_misses: u64,
}

fn measure(cfg: &RunConfig, w: &Window, mode: RunMode) -> anyhow::Result<Measured> {
    let mut a = vec![0.0; w.n];
    let in_window = |k: u64| {
        (k >= w.k0)
            .then(|| (k - w.k0) as usize)
            .filter(|i| *i < w.n)
    };
    match mode {
        RunMode::Sim => {
            let mut sim = shaketable_bench::sim::Simulation::new(cfg)?;
            sim.run(cfg.cycles(), |r| {
                if let Some(i) = in_window(r.cycle) {
                    a[i] = r.measurements.acceleration_m_s2;
                }
            });
            Ok(Measured {
                a,
                trip: sim.guard().tripped().cloned(),
                missing_cycles: 0,
                deadline_misses: 0,
            })
        }
        RunMode::Lockstep | RunMode::Realtime => {
            let mut cfg = cfg.clone();
            cfg.pipeline.mode = if mode == RunMode::Lockstep {
                runtime::Mode::Lockstep
            } else {
                runtime::Mode::Realtime
            };
            let (summary, recording) = shaketable_bench::launcher::run_recorded(&cfg)?;
            let mut seen = vec![false; w.n];
            for s in &recording.sensors {
                if s.flags & protocol::flags::STOP != 0 {
                    continue;
                }
                if let Some(i) = in_window(s.cycle) {
                    a[i] = s.acceleration_m_s2;
                    seen[i] = true;
                }
            }
            let mut missing = 0;
            for i in 0..w.n {
                if !seen[i] {
                    missing += 1;
                    a[i] = if i > 0 { a[i - 1] } else { 0.0 };
                }
            }
            Ok(Measured {
                a,
                trip: summary.trip,
                missing_cycles: missing,
                deadline_misses: summary.deadline_misses,
            })
        }
    }
}

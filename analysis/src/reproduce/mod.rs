//! `shaketable reproduce [--out DIR] [--quick]`: every experiment of the paper's section 5
//! run through the real process set (lockstep: exact, and as fast as the processes go),
//! each recorded (`DIR/<name>.mcap`) and drawn (`DIR/<name>/index.html`, the `report`
//! figures), the Bode plots of `hydraulic` and eq 35 (`DIR/margins.png`, `margins-eq35.png`), and `DIR/REPRODUCTION.md`: one row
//! per reported result, the paper's value beside ours, the difference and why. Every number
//! in the table is computed from the recordings (the margins from their own lockstep
//! measurement); `DIR/reproduction.json` holds the same rows for machines.

mod assumptions;
pub mod experiments;
pub mod iteration;
mod rows;
pub mod sensitivity;
mod sines;
mod sweeps;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::report::{self, Collected, Options};
use experiments::{Experiment, Measure};
use shaketable_bench::launcher::{self, Launch};
use shaketable_bench::summary::Summary;

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Stable key (`fig10_notches_apc_max`, …).
    pub id: String,
    /// The paper's figure or table.
    pub figure: String,
    /// What is compared.
    pub result: String,
    /// The paper's value.
    pub paper: String,
    /// Ours.
    pub ours: String,
    /// Ours − the paper's, where the paper gives a number.
    pub difference: String,
    /// Why they differ (or agree).
    pub why: String,
    /// "reproduced", "reproduced under other conditions (which)", "not reproduced (why)",
    /// or "not in the paper" for what the paper claims without showing.
    #[serde(default)]
    pub verdict: String,
    /// The number the row is about, in its unit (for tests and machines).
    pub value: Option<f64>,
    /// The recording it was computed from.
    pub recording: Option<String>,
    /// The loop's linear model's prediction of `value`, where the row has one (a sine's
    /// steady error, 3·|1 − T(f)|): an independent check of the measurement.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<f64>,
}

/// What one experiment produced.
#[derive(Debug)]
pub struct Outcome {
    /// The experiment.
    pub experiment: Experiment,
    /// The run's summary.
    pub summary: Summary,
    /// The recording read back.
    pub collected: Collected,
    /// Its recording.
    pub recording: PathBuf,
}

/// `reproduce.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reproduction {
    /// Shortened runs (`--quick`).
    pub quick: bool,
    /// The rows.
    pub rows: Vec<Row>,
    /// Experiments: (name, what it runs).
    pub experiments: Vec<(String, String)>,
}

/// Runs `e` through the process set in lockstep into `out/<name>.mcap` and draws it.
fn run_one(e: &Experiment, out: &Path) -> anyhow::Result<Outcome> {
    let mut cfg = e.cfg.clone();
    cfg.pipeline.mode = runtime::Mode::Lockstep;
    cfg.pipeline.record = true;
    let mut launch = Launch::new(None)?;
    let recording = out.join(format!("{}.mcap", e.name));
    launch.out = Some(recording.clone());
    let summary = launcher::run(&cfg, &launch)
        .map_err(|err| anyhow::anyhow!("experiment {}: {err:#}", e.name))?;
    let options = match e.measure {
        Measure::SweepPeaks => Options {
            probe_hz: sweeps::probe_frequencies_hz(
                &plant_sim::Plant::new(&cfg.plant, cfg.rate_hz)?
                    .resonance_peaks_hz(cfg.truth_derivative()),
            ),
            probe_from_s: cfg.controller.reference_start_s,
        },
        _ => Options::default(),
    };
    let collected = report::collect_with(&recording, &options, |_, _| {})?;
    report::write(&collected, &recording, &out.join(&e.name))?;
    Ok(Outcome {
        experiment: e.clone(),
        summary,
        collected,
        recording,
    })
}

/// Runs everything into `out`; `progress` gets (done, total, name) before each run.
pub fn reproduce(
    out: &Path,
    quick: bool,
    mut progress: impl FnMut(usize, usize, &str),
) -> anyhow::Result<Reproduction> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    let list = experiments::all(quick);
    // The first runs, the notches shaped from their identified damping (two shapes × the
    // sweep and the sine), the iteration and its run, the margins, the table.
    let total = list.len() + 2 * sensitivity::SHAPES.len() + 4;
    let mut outcomes = Vec::new();
    for (i, e) in list.iter().enumerate() {
        progress(i, total, &e.name);
        outcomes.push(run_one(e, out)?);
    }
    for e in sensitivity::shaped(&outcomes) {
        progress(outcomes.len(), total, &e.name);
        outcomes.push(run_one(&e, out)?);
    }
    progress(outcomes.len(), total, "iterate");
    let iterated = match iteration::run(&outcomes, out, quick)? {
        Some((report, e)) => {
            progress(outcomes.len() + 1, total, &e.name);
            outcomes.push(run_one(&e, out)?);
            Some(report)
        }
        None => None,
    };
    progress(total - 2, total, "margins");
    let mut hydraulic = shaketable_bench::config::RunConfig::preset("hydraulic")?;
    hydraulic.detector.initial_notches = false; // as the paper's method starts
    let (margins, curves) = crate::margins::report(&hydraulic, true)?;
    crate::margins::plot::png(&margins, &curves, &out.join("margins.png"))?;
    // Fig. 8, the amplitude-phase characteristic of eq 35, without and with the notches.
    let eq35 = shaketable_bench::config::RunConfig::preset("paper-eq35")?;
    let (bode_eq35, curves) = crate::margins::report(&eq35, true)?;
    crate::margins::plot::png(&bode_eq35, &curves, &out.join("margins-eq35.png"))?;
    progress(total - 1, total, "table");
    let compared = compare_pairs(&outcomes, out)?;
    let mut rows = rows::all(&outcomes, &margins, &bode_eq35);
    if let Some(row) = iterated
        .as_ref()
        .and_then(|r| iteration::row_of(r, rows::find(&outcomes, iteration::NAME)))
    {
        // After the El Centro rows of eq 35.
        let at = rows
            .iter()
            .position(|r| r.id == "fig15_eq35_rms_pct")
            .map_or(rows.len(), |i| i + 1);
        rows.insert(at, row);
    }
    let r = Reproduction {
        quick,
        rows,
        experiments: outcomes
            .iter()
            .map(|o| (o.experiment.name.clone(), o.experiment.what.clone()))
            .collect(),
    };
    std::fs::write(
        out.join("reproduction.json"),
        serde_json::to_string_pretty(&r)?,
    )?;
    std::fs::write(
        out.join("REPRODUCTION.md"),
        markdown(&r, &outcomes) + &paired_markdown(&compared),
    )?;
    Ok(r)
}

/// The paired figures: (figure, what, the runs, directory under `out`, the figures in the
/// paper's format that REPRODUCTION.md shows; the directory holds the others too).
type Pair = (
    &'static str,
    &'static str,
    &'static [&'static str],
    &'static str,
    &'static [&'static str],
);

const PAIRS: [Pair; 9] = [
    (
        "Figs. 8–9",
        "eq 35's sweep without and with notches: the gain and the phase of a/a_r along the sweep",
        &["sweep-paper-eq35-no-notches", "sweep-paper-eq35-notches"],
        "compare/fig9-eq35-sweep",
        &["compare_sweep_gain.png"],
    ),
    (
        "Figs. 8–9 (sensitivity)",
        "eq 35's sweep with the notches alone: the fixed notch, the depth from the identified damping, the width 0.7 and the depth from it",
        &[
            "sweep-paper-eq35-notches",
            "sweep-paper-eq35-notches-depth",
            "sweep-paper-eq35-notches-width",
        ],
        "compare/fig9-eq35-sweep-shaped",
        &["compare_sweep_gain.png"],
    ),
    (
        "Fig. 10 (sensitivity)",
        "the 40 Hz sine on eq 35 with the notches alone: the fixed notch and the two shaped from the identified damping",
        &[
            "sine40-eq35-notches",
            "sine40-eq35-notches-depth",
            "sine40-eq35-notches-width",
        ],
        "compare/fig10-eq35-sine40-shaped",
        &["compare_error.png"],
    ),
    (
        "Fig. 10",
        "the 40 Hz sine on eq 35: bare, the notches alone, notches + APC",
        &[
            "sine40-eq35-bare",
            "sine40-eq35-notches",
            "sine40-eq35-notches-apc",
        ],
        "compare/fig10-eq35-sine40",
        &["compare_error.png"],
    ),
    (
        "Figs. 12–13",
        "`hydraulic-gentle`'s sweep without and with notches: the gain and the spectra",
        &[
            "sweep-hydraulic-gentle-no-notches",
            "sweep-hydraulic-gentle-notches",
        ],
        "compare/fig12-13-gentle-sweep",
        &["compare_sweep_gain.png", "compare_spectra.png"],
    ),
    (
        "Fig. 14",
        "the 3 Hz sine on `hydraulic`: bare (trips), the notches alone, notches + APC",
        &[
            "sine3-hydraulic-bare",
            "sine3-hydraulic-notches",
            "sine3-hydraulic-notches-apc",
        ],
        "compare/fig14-hydraulic-sine3",
        &["compare_error.png"],
    ),
    (
        "Fig. 14",
        "the 3 Hz sine on `hydraulic-gentle`: bare, the notches alone, notches + APC",
        &[
            "sine3-gentle-bare",
            "sine3-gentle-notches",
            "sine3-gentle-notches-apc",
        ],
        "compare/fig14-gentle-sine3",
        &["compare_error.png"],
    ),
    (
        "Fig. 15",
        "El Centro on eq 35 without and with notches",
        &["elcentro-eq35-no-notches", "elcentro-eq35-notches"],
        "compare/fig15-eq35-elcentro",
        &["compare_acceleration.png", "compare_error.png"],
    ),
    (
        "Fig. 15",
        "El Centro on eq 35 without and with notches, and with notches after iteration (the record in grey; the iterated run's a_r is its corrected command, so only its acceleration is compared)",
        &[
            "elcentro-eq35-no-notches",
            "elcentro-eq35-notches",
            "elcentro-eq35-notches-iterated",
        ],
        "compare/fig15-eq35-elcentro-iterated",
        &["compare_acceleration.png"],
    ),
];

/// Draws [`PAIRS`] from the recordings; returns (figure, what, figure paths relative to
/// `out`).
fn compare_pairs(
    outcomes: &[Outcome],
    out: &Path,
) -> anyhow::Result<Vec<(String, String, Vec<String>)>> {
    let mut done = Vec::new();
    for (figure, what, names, dir, shown) in PAIRS {
        let files: Vec<PathBuf> = names
            .iter()
            .filter_map(|n| outcomes.iter().find(|o| o.experiment.name == *n))
            .map(|o| o.recording.clone())
            .collect();
        if files.len() != names.len() {
            continue;
        }
        let paths = report::compare::run(&files, &out.join(dir))?;
        let rel = paths
            .iter()
            .filter(|p| p.file_name().is_some_and(|n| shown.iter().any(|s| n == *s)))
            .filter_map(|p| p.strip_prefix(out).ok())
            .map(|p| p.display().to_string())
            .collect();
        done.push((figure.to_owned(), what.to_owned(), rel));
    }
    Ok(done)
}

/// The paired figures' section.
fn paired_markdown(compared: &[(String, String, Vec<String>)]) -> String {
    let mut md = String::from(
        "\n## Paired figures\n\nEach drawn by `shaketable report A.mcap B.mcap … --out DIR` \
         from the recordings above, the runs overlaid in one colour each (the directories hold \
         the acceleration, error and spectra of every pair).\n",
    );
    for (figure, what, paths) in compared {
        md += &format!("\n{figure}, {what}:\n\n");
        for p in paths {
            md += &format!("![{figure}]({p})\n");
        }
    }
    md
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// `REPRODUCTION.md`.
pub fn markdown(r: &Reproduction, outcomes: &[Outcome]) -> String {
    let mut md = String::from("# The paper's section 5, reproduced\n\n");
    md += &format!(
        "Written by `shaketable reproduce{}`: every experiment below ran through the real \
         process set (plant-sim, controller, detector, recorder over iceoryx2) in lockstep, \
         was recorded, and every number of the table is computed from its recording (the \
         margins from their own lockstep sweep). {}\n\n",
        if r.quick { " --quick" } else { "" },
        if r.quick {
            "`--quick` shortens the identification, the sweeps, the El Centro record and the \
             drift: its figures are the CI's check, not the results."
        } else {
            ""
        }
    );
    md += "Each result has a row per method: the paper's method as the paper ran it (the \
           notches alone), then each of our additions (amplitude-phase control, iteration) in \
           a row of its own. Sensitivity rows run the paper's own estimator as the paper did, \
           the readings of eq 35 that could give the paper's bare 40 Hz error, and the notch \
           shaped from the identified damping. The verdict says whether the paper's figure is \
           reproduced, under which other conditions, or why not.\n\n";
    md += "| figure | result | paper | ours | difference | why | verdict |\n|---|---|---|---|---|---|---|\n";
    for row in &r.rows {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            cell(&row.figure),
            cell(&row.result),
            cell(&row.paper),
            cell(&row.ours),
            cell(&row.difference),
            cell(&row.why),
            cell(&row.verdict)
        );
    }
    md += &assumptions::markdown();
    md += "\n## Runs\n\nEach run's recording is `<run>.mcap` and its figures (resonance \
           estimates against the truth, tracking, spectra, notch sets, drive, faults) are on \
           its page `<run>/index.html`, both beside this file where the command wrote it.\n\n\
           | run | what |\n|---|---|\n";
    for o in outcomes {
        let e = &o.experiment;
        md += &format!("| `{}` | {} |\n", e.name, cell(&e.what));
    }
    md += "\n## Figures\n\n\
           Fig. 7, estimates converging on eq 35:\n\n![Fig. 7](identify-eq35/estimates.png)\n\n\
           Fig. 7 with the paper's estimator, eq 32's LMS, started 20 % outside the peaks:\n\n\
           ![Fig. 7, LMS](identify-eq35-lms-far/estimates.png)\n\n\
           Fig. 8, eq 35's amplitude-phase characteristic without and with notches (model \
           lines, lockstep points):\n\n![Fig. 8](margins-eq35.png)\n\n\
           Fig. 11, estimates converging on `hydraulic`:\n\n![Fig. 11](identify-hydraulic/estimates.png)\n\n\
           Figs. 8–9, the sweep with notches:\n\n![Figs. 8-9](sweep-paper-eq35-notches/tracking.png)\n\n\
           Fig. 10, 40 Hz sine with notches and APC:\n\n![Fig. 10](sine40-eq35-notches-apc/tracking.png)\n\n\
           Fig. 12, the `hydraulic` loop's margins:\n\n![Fig. 12](margins.png)\n\n\
           Fig. 13, the response spectrum with notches:\n\n![Fig. 13](sweep-hydraulic-gentle-notches/spectra.png)\n\n\
           Fig. 15, El Centro on eq 35 with notches:\n\n![Fig. 15](elcentro-eq35-notches/tracking.png)\n";
    md
}

/// `shaketable reproduce`, with a progress bar on stderr.
pub fn run(out: &Path, quick: bool) -> anyhow::Result<Reproduction> {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("reproduce [{bar:30}] {pos}/{len} {msg}")
            .map_err(|e| anyhow::anyhow!("{e}"))?,
    );
    let r = reproduce(out, quick, |done, total, name| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(name.to_owned());
    })?;
    bar.finish_and_clear();
    Ok(r)
}

//! `shaketable psd`: a closed-loop random test judged from its recording (issue #33 item
//! 3): the PSD of the table's measured acceleration over the cycles the controller marked
//! equalised (`RANDOM_JUDGED`), by Welch's method on this crate's own FFT (Hann segments of
//! a power of two, half overlapping: frames and lines of its own, not the controller's),
//! against the target profile, line by line, with the rms, the degrees of freedom, the
//! equalisation time and any trip.

mod plot;

use std::path::Path;

use anyhow::Context;
use controller::random::{Profile, RandomControl, RandomTest, welch_dof};
use controller::reference::ReferenceKind;
use protocol::flags;
use serde::{Deserialize, Serialize};

pub use plot::draw;

use crate::response_spectrum::by_cycle;
use crate::spectral::Welch;

/// The part of a recording judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// The cycles the controller marked equalised (`RANDOM_JUDGED`): the test's own.
    Equalised,
    /// Never equalised long enough: from the test level's first frame to the end.
    TestLevel,
    /// No test level either: the whole recording.
    Whole,
}

impl Window {
    /// In words.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Equalised => "equalised",
            Self::TestLevel => "at the test level, never equalised for one segment",
            Self::Whole => "the whole recording (the test level never reached)",
        }
    }
}

/// A random test's recording, by cycle.
#[derive(Debug, Clone)]
pub struct RandomRun {
    /// The file's name.
    pub source: String,
    /// The loop's rate, Hz.
    pub rate_hz: f64,
    /// The test's settings (the recorded configuration's reference).
    pub test: RandomTest,
    /// The measured table acceleration from `first_cycle` on, m/s².
    pub acceleration_m_s2: Vec<f64>,
    /// The first sensor cycle.
    pub first_cycle: u64,
    /// The cycles marked `RANDOM_JUDGED`, [from, to).
    pub judged: Option<(u64, u64)>,
    /// The first cycle marked `TEST_LEVEL` (the identification over).
    pub test_level_cycle: Option<u64>,
    /// The run's trips, (signal, cycle).
    pub trips: Vec<(String, u64)>,
    /// Cycles absent within the range (held).
    pub missing_samples: u64,
    /// A recording that ends early: where and why.
    pub damage: Option<String>,
}

/// One line of the judged PSD.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PsdLine {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// The control PSD, (m/s²)²/Hz.
    pub psd_m2_s4_hz: f64,
    /// The target, (m/s²)²/Hz.
    pub target_m2_s4_hz: f64,
    /// Control re target, dB.
    pub db: f64,
    /// Within ± tolerance.
    pub pass: bool,
}

/// The judged test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsdReport {
    /// What was judged.
    pub source: String,
    /// Every line of the profile's band.
    pub lines: Vec<PsdLine>,
    /// The frequencies of `lines`, Hz (the key lists of equal length).
    pub frequency_hz: Vec<f64>,
    /// The control PSD per line, (m/s²)²/Hz.
    pub psd_m2_s4_hz: Vec<f64>,
    /// The target per line, (m/s²)²/Hz.
    pub target_m2_s4_hz: Vec<f64>,
    /// The profile's breakpoints with their levels, (Hz, (m/s²)²/Hz).
    pub profile: Vec<[f64; 2]>,
    /// The bands, dB.
    pub tolerance_db: f64,
    /// …
    pub abort_db: f64,
    /// Lines within ± tolerance, and their share.
    pub lines_within: usize,
    /// …
    pub share_within: f64,
    /// The share a pass needs.
    pub pass_share: f64,
    /// Lines outside ± abort.
    pub lines_outside_abort: usize,
    /// This estimate's resolution, Hz, and the controller's.
    pub resolution_hz: f64,
    /// …
    pub controller_resolution_hz: f64,
    /// The time-domain rms of the judged window, m/s², the target's, and the error (a
    /// share of the target's).
    pub rms_m_s2: f64,
    /// …
    pub target_rms_m_s2: f64,
    /// …
    pub rms_error: f64,
    /// The rms tolerance (a share).
    pub rms_tolerance: f64,
    /// This estimate's statistical degrees of freedom, and what the test asks for.
    pub dof: f64,
    /// …
    pub dof_required: f64,
    /// The judged window, s from the recording's first cycle.
    pub window_s: [f64; 2],
    /// Which window that is.
    pub window: Window,
    /// From the test level's first frame to equalised, s (None: never equalised).
    pub equalisation_s: Option<f64>,
    /// The pre-test identification, s.
    pub identification_s: Option<f64>,
    /// The first trip, named.
    pub trip: Option<String>,
    /// Where a damaged recording was cut.
    pub damage: Option<String>,
    /// Everything passed.
    pub pass: bool,
}

/// Reads a random test's recording; the error says why it is not one.
pub fn read(path: &Path) -> anyhow::Result<RandomRun> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let rec =
        recorder::reader::read(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let cfg = rec
        .meta("config")
        .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())
        .with_context(|| {
            format!(
                "{}: the recording holds no readable configuration",
                path.display()
            )
        })?;
    let ReferenceKind::Random(test) = cfg.controller.reference.clone() else {
        anyhow::bail!(
            "{}: its reference is not a random test (kind = \"random\")",
            path.display()
        );
    };
    let samples: Vec<(u64, f64)> = rec
        .sensors
        .iter()
        .filter(|s| s.flags & flags::STOP == 0)
        .map(|s| (s.cycle, s.acceleration_m_s2))
        .collect();
    let (acceleration_m_s2, missing_samples) = by_cycle(&samples);
    let first_cycle = samples.iter().map(|s| s.0).min().unwrap_or(0);
    let judged_cycles = || {
        rec.drives
            .iter()
            .filter(|d| d.flags & flags::RANDOM_JUDGED != 0)
            .map(|d| d.cycle)
    };
    let judged = judged_cycles()
        .min()
        .zip(judged_cycles().max())
        .map(|(a, b)| (a, b + 1));
    let test_level_cycle = rec
        .drives
        .iter()
        .filter(|d| d.flags & flags::TEST_LEVEL != 0)
        .map(|d| d.cycle)
        .min();
    let trips = rec
        .events
        .iter()
        .filter(|e| e.kind == protocol::event::TRIP)
        .map(|e| (e.signal(), e.cycle))
        .collect();
    Ok(RandomRun {
        source: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        ),
        rate_hz: cfg.rate_hz,
        test,
        acceleration_m_s2,
        first_cycle,
        judged,
        test_level_cycle,
        trips,
        missing_samples,
        damage: rec.damage,
    })
}

/// The largest power of two ≤ `n` (≥ 16).
fn pow2_at_most(n: f64) -> usize {
    let n = n.max(16.0) as usize;
    1 << (usize::BITS - 1 - n.leading_zeros())
}

/// Judges `run`: the judged window's PSD (or, never equalised, the test level's part, or
/// the whole recording) against the target.
pub fn judge(run: &RandomRun) -> anyhow::Result<PsdReport> {
    let profile: Profile = run
        .test
        .checked_profile()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let controller =
        RandomControl::new(&run.test, 0.0, run.rate_hz).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (controller_df, frame) = controller.resolution();
    let last = run.first_cycle + run.acceleration_m_s2.len() as u64;
    // Segments no longer than the controller's frame: as fine as it, or coarser.
    let len = pow2_at_most(frame as f64);
    // The equalised cycles; a test stopped before they hold one segment is judged on its
    // part at the test level, or whole.
    let windows = [
        (run.judged, Window::Equalised),
        (run.test_level_cycle.map(|c| (c, last)), Window::TestLevel),
        (Some((run.first_cycle, last)), Window::Whole),
    ];
    let Some(((from, to), window)) = windows.into_iter().find_map(|(w, name)| {
        let (from, to) = w?;
        let (from, to) = (from.max(run.first_cycle), to.min(last));
        (to >= from + len as u64).then_some(((from, to), name))
    }) else {
        anyhow::bail!(
            "{}: the recording holds {} samples; one segment of the estimate needs {len}",
            run.source,
            run.acceleration_m_s2.len()
        );
    };
    let x =
        &run.acceleration_m_s2[(from - run.first_cycle) as usize..(to - run.first_cycle) as usize];
    let mut welch = Welch::new(len);
    for v in x {
        welch.push(*v);
    }
    let (lo, hi) = profile.band_hz();
    let lines: Vec<PsdLine> = welch
        .density(run.rate_hz)
        .into_iter()
        .filter(|(f, _)| (lo..=hi).contains(f))
        .map(|(f, p)| {
            let t = profile.level(f);
            let db = 10.0 * (p / t).log10();
            PsdLine {
                frequency_hz: f,
                psd_m2_s4_hz: p,
                target_m2_s4_hz: t,
                db,
                pass: db.abs() <= run.test.tolerance_db,
            }
        })
        .collect();
    let lines_within = lines.iter().filter(|l| l.pass).count();
    let share_within = lines_within as f64 / lines.len().max(1) as f64;
    let lines_outside_abort = lines
        .iter()
        .filter(|l| l.db.abs() > run.test.abort_db)
        .count();
    let rms_m_s2 = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    let target_rms_m_s2 = profile.rms_m_s2();
    let rms_error = rms_m_s2 / target_rms_m_s2 - 1.0;
    let dof = welch_dof(welch.segments() as f64);
    let secs = |c: u64| c as f64 / run.rate_hz;
    let equalisation_s = run
        .judged
        .zip(run.test_level_cycle)
        .map(|((j, _), t)| secs(j.saturating_sub(t)));
    let trip = run.trips.first().map(|(s, _)| s.clone());
    let pass = window == Window::Equalised
        && trip.is_none()
        && run.damage.is_none()
        && share_within >= run.test.pass_share
        && rms_error.abs() <= run.test.rms_tolerance
        && dof >= run.test.dof;
    Ok(PsdReport {
        source: run.source.clone(),
        frequency_hz: lines.iter().map(|l| l.frequency_hz).collect(),
        psd_m2_s4_hz: lines.iter().map(|l| l.psd_m2_s4_hz).collect(),
        target_m2_s4_hz: lines.iter().map(|l| l.target_m2_s4_hz).collect(),
        lines,
        profile: profile.points().iter().map(|p| [p.0, p.1]).collect(),
        tolerance_db: run.test.tolerance_db,
        abort_db: run.test.abort_db,
        lines_within,
        share_within,
        pass_share: run.test.pass_share,
        lines_outside_abort,
        resolution_hz: run.rate_hz / len as f64,
        controller_resolution_hz: controller_df,
        rms_m_s2,
        target_rms_m_s2,
        rms_error,
        rms_tolerance: run.test.rms_tolerance,
        dof,
        dof_required: run.test.dof,
        window_s: [secs(from - run.first_cycle), secs(to - run.first_cycle)],
        window,
        equalisation_s,
        identification_s: run
            .test_level_cycle
            .map(|t| secs(t.saturating_sub(run.first_cycle))),
        trip,
        damage: run.damage.clone(),
        pass,
    })
}

impl PsdReport {
    /// The summary and the lines outside tolerance, as text.
    pub fn render(&self) -> String {
        use std::fmt::Write;
        let mut s = format!(
            "random test {}: {}\n",
            self.source,
            if self.pass { "PASS" } else { "FAIL" }
        );
        let _ = writeln!(
            s,
            "lines       {} of {} within ±{} dB ({:.1} %, {:.0} % to pass), {} outside ±{} dB",
            self.lines_within,
            self.lines.len(),
            self.tolerance_db,
            100.0 * self.share_within,
            100.0 * self.pass_share,
            self.lines_outside_abort,
            self.abort_db
        );
        let _ = writeln!(
            s,
            "rms         {:.4} m/s2 against {:.4} m/s2 ({:+.1} %, ±{:.0} % to pass)",
            self.rms_m_s2,
            self.target_rms_m_s2,
            100.0 * self.rms_error,
            100.0 * self.rms_tolerance
        );
        let _ = writeln!(
            s,
            "estimate    {:.3} Hz lines (the controller's {:.3} Hz), {:.0} dof ({:.0} asked), {:.1}-{:.1} s: {}",
            self.resolution_hz,
            self.controller_resolution_hz,
            self.dof,
            self.dof_required,
            self.window_s[0],
            self.window_s[1],
            self.window.describe()
        );
        let _ = writeln!(
            s,
            "equalised   {}",
            self.equalisation_s.map_or_else(
                || "never".into(),
                |e| format!(
                    "{e:.2} s after the test level began (identification {:.2} s)",
                    self.identification_s.unwrap_or(0.0)
                )
            )
        );
        let _ = writeln!(s, "trip        {}", self.trip.as_deref().unwrap_or("none"));
        if let Some(d) = &self.damage {
            let _ = writeln!(s, "recording   cut: {d}");
        }
        for l in self.lines.iter().filter(|l| !l.pass) {
            let _ = writeln!(
                s,
                "  out of tolerance {:>8.2} Hz {:+6.2} dB",
                l.frequency_hz, l.db
            );
        }
        s
    }
}

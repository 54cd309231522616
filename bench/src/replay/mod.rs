//! Recordings: `shaketable info` (what a file holds, truncated or not) and
//! `shaketable replay --verify`: a lockstep recording is re-simulated whole in one thread
//! ([`resim`]); a real-time one has its controller and detector re-run on what they received
//! ([`inputs`]). Either compares every drive and notch set bit for bit.

use std::path::Path;

use anyhow::Context;
use recorder::reader::{Recording, read};

use crate::config::RunConfig;

pub mod inputs;
pub mod resim;

/// How a recording was verified, and what it held.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Verification {
    /// Cycles whose drive was re-computed and found equal.
    pub cycles: u64,
    /// Whether the plant was re-simulated too (a lockstep recording), or the controller and
    /// detector re-run on their recorded inputs.
    pub resimulated: bool,
    /// Cycles the controller stepped through without a drive (its catch-up after a stall):
    /// re-run from their sensors, with no drive to compare.
    pub skipped_cycles: u64,
    /// Notch sets and excitation plans found equal.
    pub notch_sets: u64,
    /// Excitation plans found equal (re-run only).
    pub plans: u64,
    /// Notch sets that reached the controller after the cycle they named (read from the
    /// drives: the first cycle each was in force).
    pub late_sets: u64,
    /// Excitation plans that reached the controller after the cycle they named (read from
    /// the excitation the drives carry).
    pub late_plans: u64,
    /// Cycles the detector was re-run on (re-run only).
    pub detector_cycles: u64,
    /// Why the detector's output was taken as input rather than verified, if it was.
    pub detector_unverified: Option<String>,
}

impl Verification {
    /// One paragraph for the terminal.
    pub fn render(&self) -> String {
        if self.resimulated {
            return format!(
                "{} cycles, every drive and notch set equal bit for bit (plant, controller and detector re-simulated)",
                self.cycles
            );
        }
        let mut s = format!(
            "{} cycles, every drive equal bit for bit (the controller re-run on the recorded sensors; {} cycles it stepped through without a drive after a stall, re-run too)",
            self.cycles, self.skipped_cycles
        );
        match &self.detector_unverified {
            None => {
                s += &format!(
                    "; the detector re-run on {} cycles: {} notch sets and {} excitation plans equal bit for bit",
                    self.detector_cycles, self.notch_sets, self.plans
                );
            }
            Some(why) => s += &format!("; the detector not verified: {why}"),
        }
        if self.late_sets + self.late_plans > 0 {
            s += &format!(
                "; {} notch sets and {} plans reached the controller after the cycle they named (inputs)",
                self.late_sets, self.late_plans
            );
        }
        s
    }
}

/// The whole recording's peaks, from its first sample: the largest |a| measured against the
/// largest |a_r| commanded (what the summary's `whole_run` says of a run).
fn whole_run(r: &Recording) -> String {
    let live = |f: u32| f & protocol::flags::STOP == 0;
    let mut w = plant_sim::WholeRun::default();
    for s in r.sensors.iter().filter(|s| live(s.flags)) {
        w.measured(s.cycle, s.acceleration_m_s2);
    }
    for d in r.drives.iter().filter(|d| live(d.flags)) {
        w.commanded(d.reference_m_s2, d.acceleration_m_s2);
    }
    let rate_hz = r
        .meta("config")
        .and_then(|t| RunConfig::parse(t).ok())
        .map_or(f64::NAN, |c| c.rate_hz);
    format!("whole run   {}\n", w.render(rate_hz))
}

/// Verifies a recording: lockstep by re-simulation, real time by re-running the controller
/// and detector on their recorded inputs (`inputs_only` forces that on a lockstep one).
/// `progress(done, total)` is called now and then.
pub fn verify(
    path: &Path,
    inputs_only: bool,
    progress: impl FnMut(u64, u64),
) -> anyhow::Result<Verification> {
    let r = load(path)?;
    let text = r
        .meta("config")
        .context("the recording has no config metadata")?;
    let cfg = RunConfig::parse(text).context("the recorded config")?;
    let lockstep = r.meta("mode") == Some("lockstep");
    if lockstep && !inputs_only {
        resim::verify(&r, &cfg, progress)
    } else {
        inputs::verify(&r, &cfg, lockstep, progress)
    }
}

/// Reads a recording file (the readable prefix of a damaged one).
pub fn load(path: &Path) -> anyhow::Result<Recording> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    read(&bytes).with_context(|| format!("{}", path.display()))
}

/// A readable description, like `ros2 bag info`.
pub fn info(path: &Path) -> anyhow::Result<String> {
    let r = load(path)?;
    let mut out = format!("file        {}\n", path.display());
    let (t0, t1) = r.log_range_ns.unwrap_or((0, 0));
    let dur = (t1.saturating_sub(t0)) as f64 * 1e-9;
    out += &format!(
        "state       {}\n",
        match (&r.damage, r.complete) {
            (None, true) => "complete".to_owned(),
            (Some(d), _) => format!("damaged, readable prefix only: {d}"),
            (None, false) => "truncated (no footer): readable prefix only".to_owned(),
        }
    );
    out += &format!("duration    {dur:.3} s (log time)\n");
    let gaps = |cycles: &mut dyn Iterator<Item = u64>| {
        let mut n = 0;
        let mut next: Option<u64> = None;
        for k in cycles {
            if let Some(e) = next {
                n += k.saturating_sub(e);
            }
            next = Some(k + 1);
        }
        n
    };
    let rate = |n: usize| if dur > 0.0 { n as f64 / dur } else { 0.0 };
    let sensor_gaps = gaps(
        &mut r
            .sensors
            .iter()
            .filter(|s| s.flags & 1 == 0)
            .map(|s| s.cycle),
    );
    let drive_gaps = gaps(
        &mut r
            .drives
            .iter()
            .filter(|d| d.flags & 1 == 0)
            .map(|d| d.cycle),
    );
    // Cycles missing from the stream: for /drive these include the loop's misses (no drive
    // reached the plant), which are not recording losses (the recorder's line below).
    out += "channels    topic          messages      rate/s   cycles missing\n";
    for (name, n, g) in [
        ("/sensor", r.sensors.len(), Some(sensor_gaps)),
        ("/drive", r.drives.len(), Some(drive_gaps)),
        ("/notch", r.notches.len(), None),
        ("/excitation", r.excitations.len(), None),
        ("/status", r.statuses.len(), None),
        ("/truth", r.truth.len(), None),
    ] {
        let g = g.map_or("-".to_owned(), |g| g.to_string());
        out += &format!("            {name:<12} {n:>10} {:>11.1} {g:>6}\n", rate(n));
    }
    if let (Some(a), Some(b)) = (r.truth.first(), r.truth.last()) {
        let hz = |t: &protocol::PlantTruth| {
            t.natural_hz[..t.count as usize]
                .iter()
                .map(|f| format!("{f:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        out += &format!(
            "truth       natural [{}] Hz at the start, [{}] Hz at the end\n",
            hz(a),
            hz(b)
        );
    }
    out += &whole_run(&r);
    let link: Vec<String> = r
        .events
        .iter()
        .filter(|e| e.kind == protocol::event::LINK)
        .map(|e| format!("{} {}", e.signal().trim_start_matches("link."), e.value))
        .collect();
    if !link.is_empty() {
        out += &format!(
            "link        {} (the bridge's, at the end)\n",
            link.join(", ")
        );
    }
    if r.undecodable + r.foreign > 0 {
        out += &format!(
            "other       {} undecodable (wrong schema), {} on unknown channels\n",
            r.undecodable, r.foreign
        );
    }
    for key in [
        "mode",
        "run_id",
        "protocol_version",
        "shaketable_version",
        "crates",
    ] {
        if let Some(v) = r.meta(key) {
            out += &format!("{key:<11} {v}\n");
        }
    }
    if let Some(cfg) = r.meta("config").and_then(|t| RunConfig::parse(t).ok()) {
        out += &format!(
            "config      {:?} plant at {} Hz, {} s, notches {}\n",
            cfg.plant.model,
            cfg.rate_hz,
            cfg.duration_s,
            if cfg.controller.notches_enabled {
                "on"
            } else {
                "off"
            }
        );
    }
    if let Some(rec) = r.metadata.get("recorder") {
        let g: u64 = rec
            .iter()
            .filter(|(k, _)| k.ends_with(".gaps") || *k == "dropped_full_queue")
            .filter_map(|(_, v)| v.parse::<u64>().ok())
            .sum();
        out += &format!(
            "recorder    {g} messages lost (gaps + full queue), as the recorder counted\n"
        );
        if let Some(absent) = rec.get("drive.absent_cycles") {
            out += &format!(
                "loop        {absent} cycles without a drive at the plant (misses, not losses)\n"
            );
        }
    }
    Ok(out)
}

//! Recordings: `shaketable info` (what a file holds, truncated or not) and
//! `shaketable replay --verify` (re-simulate the recorded config in one thread and compare
//! every drive and notch set bit for bit).

use std::path::Path;

use anyhow::Context;
use recorder::reader::{Recording, read};

use crate::config::RunConfig;
use crate::sim::Simulation;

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

/// Re-simulates the recorded config and compares every drive and notch set bit for bit.
/// Returns the number of cycles compared; errors name the first differing cycle.
pub fn verify(path: &Path, mut progress: impl FnMut(u64, u64)) -> anyhow::Result<u64> {
    let r = load(path)?;
    let text = r
        .meta("config")
        .context("the recording has no config metadata")?;
    let cfg = RunConfig::parse(text).context("the recorded config")?;
    if r.meta("mode") != Some("lockstep") {
        tracing::warn!(
            "not a lockstep recording: a real-time run differs wherever a deadline was missed"
        );
    }
    let drives: Vec<_> = r.drives.iter().filter(|d| d.flags & 1 == 0).collect();
    let mut sim = Simulation::new(&cfg)?;
    let mut sets = Vec::new();
    let n = drives.len() as u64;
    for (i, d) in drives.iter().enumerate() {
        anyhow::ensure!(
            d.cycle == i as u64,
            "the recording misses cycle {i} (next drive is for cycle {}): cannot verify past it",
            d.cycle
        );
        let before = sim.controller().notches().applied();
        let rec = sim.step();
        if rec.output.drive.to_bits() != d.drive.to_bits() {
            anyhow::bail!(
                "first difference at cycle {}: recorded drive {:e}, re-simulated {:e}",
                d.cycle,
                d.drive,
                rec.output.drive
            );
        }
        if sim.controller().notches().applied() != before {
            sets.push(*sim.controller().notches().active());
        }
        if i % 4096 == 0 {
            progress(i as u64, n);
        }
    }
    progress(n, n);
    let recorded: Vec<_> = r
        .notches
        .iter()
        .map(|c| c.set)
        .filter(|s| s.effective_cycle < n)
        .collect();
    for (i, (a, b)) in recorded.iter().zip(&sets).enumerate() {
        anyhow::ensure!(
            a == b,
            "notch set {} differs (effective at cycle {} recorded, {} re-simulated)",
            i + 1,
            a.effective_cycle,
            b.effective_cycle
        );
    }
    anyhow::ensure!(
        recorded.len() == sets.len(),
        "{} notch sets recorded, {} re-simulated",
        recorded.len(),
        sets.len()
    );
    Ok(n)
}

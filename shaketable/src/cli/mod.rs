//! The command layer: one module per `shaketable` command, each with its `Args` and its
//! body; `main.rs` only dispatches. Every flag a command accepts is one it uses, and every
//! input is checked before work starts (a named flag, exit 1).

pub mod config;
pub mod graph;
pub mod info;
pub mod iterate;
pub mod latency;
pub mod margins;
pub mod plant;
pub mod psd;
pub mod remote;
pub mod replay;
pub mod report;
pub mod reproduce;
pub mod run;
pub mod sim;
pub mod spectrum;
pub mod throughput;
pub mod wake_jitter;

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::config::{Preset, RunConfig};

/// `shaketable`'s exit codes.
pub mod exit {
    /// The command completed (a run: no trip, misses within `--max-miss-ratio`).
    pub const CLEAN: u8 = 0;
    /// A configuration, a file or the setup was wrong (nothing ran, or it could not start).
    pub const ERROR: u8 = 1;
    /// An interlock tripped (the summary's `trip` names it).
    pub const TRIP: u8 = 2;
    /// A process died; the run was stopped.
    pub const DIED: u8 = 3;
    /// More deadline misses than `--max-miss-ratio`.
    pub const MISSES: u8 = 4;
}

/// Where a configuration comes from: a file merged onto a preset (or the default bench).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConfigArgs {
    /// Run configuration (TOML), merged onto the preset it names, or onto --preset, or onto
    /// the default bench.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The preset to start from (with --config: the file is merged onto it).
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Loop rate, Hz (overrides the config).
    #[arg(long)]
    pub rate: Option<f64>,
}

impl ConfigArgs {
    /// The effective configuration.
    pub fn load(&self) -> anyhow::Result<RunConfig> {
        let mut cfg = match &self.config {
            Some(p) => RunConfig::load_onto(self.preset, p)?,
            None => RunConfig::from_preset(self.preset.unwrap_or_default()),
        };
        if let Some(r) = self.rate {
            finite_in("--rate", r, 1.0, 1e6)?;
            cfg.rate_hz = r;
        }
        Ok(cfg)
    }
}

/// A configuration and how long to run it.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Run length, s (overrides the config).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run length in cycles (overrides --duration).
    #[arg(long, conflicts_with = "duration")]
    pub cycles: Option<u64>,
    /// Run without the adaptive notches (the comparison case).
    #[arg(long)]
    pub no_notches: bool,
}

impl RunArgs {
    /// The effective configuration, the flags applied and checked.
    pub fn load(&self) -> anyhow::Result<RunConfig> {
        let mut cfg = self.config.load()?;
        if let Some(d) = self.duration {
            anyhow::ensure!(
                d.is_finite() && d > 0.0,
                "--duration {d}: must be a number of seconds > 0"
            );
            cfg.duration_s = d;
        }
        if let Some(c) = self.cycles {
            anyhow::ensure!(c > 0, "--cycles 0: a run needs at least one cycle");
            cfg.duration_s = c as f64 / cfg.rate_hz;
        }
        if self.no_notches {
            cfg.controller.notches_enabled = false;
        }
        anyhow::ensure!(
            cfg.cycles() > 0,
            "duration_s = {}: at {} Hz the run has no cycle",
            cfg.duration_s,
            cfg.rate_hz
        );
        Ok(cfg)
    }
}

/// `value` is finite and in `[lo, hi]`, else an error naming `flag`.
pub fn finite_in(flag: &str, value: f64, lo: f64, hi: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        value.is_finite() && (lo..=hi).contains(&value),
        "{flag} {value}: must be a number in [{lo}, {hi}]"
    );
    Ok(())
}

/// A file can be written at `path` (its directory exists and takes a new file); checked
/// before any work starts, so a run never ends on an unwritable output. Leaves no file.
pub fn writable_file(flag: &str, path: &Path) -> anyhow::Result<()> {
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .with_context(|| format!("{flag} {}: cannot write there", path.display()))?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// `dir` exists as a directory (created if need be) that takes a new file.
pub fn writable_dir(flag: &str, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{flag} {}: cannot create the directory", dir.display()))?;
    let probe = dir.join(format!(".shaketable-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("{flag} {}: cannot write there", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes `value` as pretty JSON to `path`, when given.
pub fn write_json<T: serde::Serialize>(value: &T, path: Option<&Path>) -> anyhow::Result<()> {
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(value)?;
        std::fs::write(path, json).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Checks an optional JSON output path before work starts.
pub fn check_json_out(flag: &str, path: Option<&Path>) -> anyhow::Result<()> {
    path.map_or(Ok(()), |p| writable_file(flag, p))
}

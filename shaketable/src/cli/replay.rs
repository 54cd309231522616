//! `shaketable replay`: verify a recording bit for bit, or republish its sensors to a live
//! controller and detector. Both forms work: `replay verify FILE` and `replay FILE --verify`.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{check_json_out, finite_in, write_json};
use crate::config::RunConfig;
use crate::launcher::{self, Launch};

/// `shaketable replay`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    /// The MCAP file.
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// Re-run the recorded config and compare every drive and notch set bit for bit; exit
    /// non-zero at the first difference (`replay verify FILE`).
    #[arg(
        long,
        required_unless_present = "republish",
        conflicts_with = "republish"
    )]
    pub verify: bool,
    /// Publish the recorded sensor stream onto the services with its original timing, to a
    /// live controller + detector (`replay republish FILE`).
    #[arg(long)]
    pub republish: bool,
    #[command(flatten)]
    pub playback: Playback,
}

/// The subcommand forms.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Re-run the recorded config; compare every drive and notch set bit for bit.
    Verify {
        /// The MCAP file.
        file: PathBuf,
    },
    /// Publish the recorded sensors to a live controller + detector.
    Republish {
        /// The MCAP file.
        file: PathBuf,
        #[command(flatten)]
        playback: Playback,
    },
}

/// How `republish` plays.
#[derive(Debug, Clone, clap::Args)]
pub struct Playback {
    /// Playback speed.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The run's summary as JSON.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Verifies or republishes.
pub fn main(args: &Args) -> anyhow::Result<()> {
    match (&args.action, &args.file) {
        (Some(Action::Verify { file }), _) => verify(file),
        (Some(Action::Republish { file, playback }), _) => republish(file, playback),
        (None, Some(file)) if args.republish => republish(file, &args.playback),
        (None, Some(file)) => verify(file),
        (None, None) => anyhow::bail!("replay: give a recording"),
    }
}

fn verify(file: &Path) -> anyhow::Result<()> {
    let bar = indicatif::ProgressBar::new(0);
    let n = crate::replay::verify(file, |i, n| {
        bar.set_length(n);
        bar.set_position(i);
    })?;
    bar.finish_and_clear();
    println!(
        "{}: {n} cycles, every drive and notch set equal bit for bit",
        file.display()
    );
    Ok(())
}

fn republish(file: &Path, playback: &Playback) -> anyhow::Result<()> {
    finite_in("--speed", playback.speed, 1e-3, 1e3)?;
    check_json_out("--summary-json", playback.summary_json.as_deref())?;
    let r = crate::replay::load(file)?;
    let text = r
        .meta("config")
        .context("the recording has no config metadata")?;
    let mut cfg = RunConfig::parse(text).context("the recorded config")?;
    cfg.pipeline.mode = runtime::Mode::Realtime;
    cfg.pipeline.record = false;
    let mut launch = Launch::new(None)?;
    launch.plant_args = vec![
        "--replay".into(),
        file.display().to_string(),
        "--speed".into(),
        playback.speed.to_string(),
    ];
    let summary = launcher::run(&cfg, &launch)?;
    println!("{}", summary.render());
    write_json(&summary, playback.summary_json.as_deref())
}

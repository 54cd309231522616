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
    /// Verify every drive and notch set bit for bit: a lockstep recording re-simulated
    /// whole, a real-time one by re-running its controller and detector on what they
    /// received; exit non-zero at the first difference (`replay verify FILE`).
    #[arg(
        long,
        required_unless_present = "republish",
        conflicts_with = "republish"
    )]
    pub verify: bool,
    /// With --verify: re-run the controller and detector on the recorded inputs also for a
    /// lockstep recording (a real-time one always is).
    #[arg(long, requires = "verify")]
    pub recorded_inputs: bool,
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
    /// Verify every drive and notch set bit for bit (lockstep: re-simulated whole; real
    /// time: the controller and detector re-run on their recorded inputs).
    Verify {
        /// The MCAP file.
        file: PathBuf,
        /// Re-run the controller and detector on the recorded inputs also for a lockstep
        /// recording.
        #[arg(long)]
        recorded_inputs: bool,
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
        (
            Some(Action::Verify {
                file,
                recorded_inputs,
            }),
            _,
        ) => verify(file, *recorded_inputs),
        (Some(Action::Republish { file, playback }), _) => republish(file, playback),
        (None, Some(file)) if args.republish => republish(file, &args.playback),
        (None, Some(file)) => verify(file, args.recorded_inputs),
        (None, None) => anyhow::bail!("replay: give a recording"),
    }
}

fn verify(file: &Path, recorded_inputs: bool) -> anyhow::Result<()> {
    let bar = indicatif::ProgressBar::new(0);
    let v = crate::replay::verify(file, recorded_inputs, |i, n| {
        bar.set_length(n);
        bar.set_position(i);
    })?;
    bar.finish_and_clear();
    println!("{}: {}", file.display(), v.render());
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

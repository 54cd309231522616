//! `shaketable config`: the default or a preset with every key, a file's effective
//! configuration (merged onto its base), and checking a file. Flag forms
//! (`--print-default`, `--print-effective FILE`, `--check FILE`) and subcommand forms
//! (`print-default`, `print-effective FILE`, `check FILE`) do the same.

use std::path::{Path, PathBuf};

use crate::config::{Preset, RunConfig};
use crate::sim::Simulation;

/// `shaketable config`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub action: Option<Action>,
    /// Print the default configuration (or --preset's), every key with its value.
    #[arg(long, conflicts_with_all = ["check", "print_effective"])]
    pub print_default: bool,
    /// Print the configuration FILE makes, merged onto its base.
    #[arg(long, value_name = "FILE", conflicts_with = "check")]
    pub print_effective: Option<PathBuf>,
    /// Check a configuration file and report the first bad key.
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
    /// The preset to start from.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
}

/// The subcommand forms.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Every key with its default value (or --preset's).
    PrintDefault {
        #[arg(long, value_enum)]
        preset: Option<Preset>,
    },
    /// The configuration FILE makes, merged onto its base.
    PrintEffective {
        file: PathBuf,
        #[arg(long, value_enum)]
        preset: Option<Preset>,
    },
    /// Parse and validate FILE; name the first bad key.
    Check {
        file: PathBuf,
        #[arg(long, value_enum)]
        preset: Option<Preset>,
    },
}

/// Prints or checks.
pub fn main(args: &Args) -> anyhow::Result<()> {
    match (&args.action, args) {
        (Some(Action::PrintDefault { preset }), _) => print_default(*preset),
        (Some(Action::PrintEffective { file, preset }), _) => print_effective(file, *preset),
        (Some(Action::Check { file, preset }), _) => check(file, *preset),
        (None, a) if a.print_default => print_default(a.preset),
        (None, a) => match (&a.print_effective, &a.check) {
            (Some(f), _) => print_effective(f, a.preset),
            (None, Some(f)) => check(f, a.preset),
            (None, None) => anyhow::bail!(
                "config: say what to do: print-default, print-effective FILE or check FILE \
                 (or --print-default, --print-effective FILE, --check FILE)"
            ),
        },
    }
}

fn print_default(preset: Option<Preset>) -> anyhow::Result<()> {
    print!(
        "{}",
        RunConfig::from_preset(preset.unwrap_or_default()).to_toml()
    );
    Ok(())
}

fn print_effective(file: &Path, preset: Option<Preset>) -> anyhow::Result<()> {
    let cfg = RunConfig::load_onto(preset, file)?;
    Simulation::new(&cfg)?;
    print!("{}", cfg.to_toml());
    Ok(())
}

fn check(file: &Path, preset: Option<Preset>) -> anyhow::Result<()> {
    let cfg = RunConfig::load_onto(preset, file)?;
    Simulation::new(&cfg)?;
    println!("{}: ok", file.display());
    Ok(())
}

//! `shaketable`: the one command a lab engineer types.

mod config;

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};
use config::RunConfig;
use plant_sim::Plant;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Resonance suppression for hydraulic servo shaking tables"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the default bench (or the given config).
    Run {
        /// Run configuration (TOML); the embedded default when absent.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Describe the plant of a config: model, rate, true resonances.
    Plant {
        /// Run configuration (TOML); the embedded default when absent.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Configuration helpers.
    Config {
        /// Print the default configuration, every key with its default value.
        #[arg(long)]
        print_default: bool,
        /// Check a configuration file and report the first bad key.
        #[arg(long)]
        check: Option<PathBuf>,
    },
}

fn load(path: Option<&PathBuf>) -> anyhow::Result<RunConfig> {
    match path {
        Some(p) => RunConfig::load(p),
        None => Ok(RunConfig::default()),
    }
}

fn describe_plant(cfg: &RunConfig) -> anyhow::Result<()> {
    let plant = Plant::new(&cfg.plant, cfg.rate_hz).context("invalid plant configuration")?;
    println!("plant model   : {:?}", cfg.plant.model);
    println!(
        "loop rate     : {} Hz (period {:.1} us)",
        cfg.rate_hz,
        plant.period_s() * 1e6
    );
    println!("resonances    :");
    for r in plant.resonances().as_slice() {
        println!("  {:8.3} Hz   zeta {:.4}", r.f_hz, r.zeta);
    }
    println!("drift events  : {}", cfg.plant.schedule.len());
    Ok(())
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Run { config } => {
            let cfg = load(config.as_ref())?;
            describe_plant(&cfg)?;
            println!();
            println!("Only the plant emulator exists so far: the controller, detector and the");
            println!("multi-process bench are not built yet, so nothing was run.");
            Ok(())
        }
        Command::Plant { config } => describe_plant(&load(config.as_ref())?),
        Command::Config {
            print_default,
            check,
        } => {
            if print_default {
                print!("{}", RunConfig::default_toml());
            }
            if let Some(path) = check {
                let cfg = RunConfig::load(&path)?;
                Plant::new(&cfg.plant, cfg.rate_hz).context("invalid plant configuration")?;
                println!("{}: ok", path.display());
            }
            Ok(())
        }
    }
}

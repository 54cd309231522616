//! `shaketable-contract write|check [DIR]`: regenerate the wire contract, or list what is stale.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(about = "The hardware-in-the-loop wire contract, generated from the protocol's tables")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Rewrite every generated file.
    Write {
        /// The contract's directory.
        #[arg(default_value = concat!(env!("CARGO_MANIFEST_DIR")))]
        dir: PathBuf,
    },
    /// Exit 1 if any generated file differs from what the tables make.
    Check {
        /// The contract's directory.
        #[arg(default_value = concat!(env!("CARGO_MANIFEST_DIR")))]
        dir: PathBuf,
    },
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Write { dir } => {
            for path in shaketable_contract::write(&dir)? {
                println!("written: {}", dir.join(path).display());
            }
        }
        Command::Check { dir } => {
            let stale = shaketable_contract::stale(&dir);
            for path in &stale {
                println!("stale: {}", dir.join(path).display());
            }
            anyhow::ensure!(
                stale.is_empty(),
                "{} stale file(s): run `cargo run -p shaketable-contract -- write`",
                stale.len()
            );
            println!("the contract in {} is current", dir.display());
        }
    }
    Ok(())
}

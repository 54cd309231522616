//! The command line every process binary takes, and its start-up.

use std::path::PathBuf;

/// Arguments of `plant-sim`, `controller`, `detector`, `recorder`.
#[derive(Debug, Clone, clap::Parser)]
pub struct ChildArgs {
    /// The run id (part of every service name).
    #[arg(long)]
    pub run_id: String,
    /// The run configuration (TOML) the launcher wrote.
    #[arg(long)]
    pub config: PathBuf,
    /// Write the process report (JSON) here at exit.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Logging to stderr; `RUST_LOG` overrides `info`.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
}

/// Logging, stop handlers, and the config text.
pub fn start(args: &ChildArgs) -> anyhow::Result<String> {
    init_logging();
    crate::stop::install();
    std::fs::read_to_string(&args.config)
        .map_err(|e| anyhow::anyhow!("cannot read config {}: {e}", args.config.display()))
}

/// Runs `main` and maps its result to an exit code, printing the error chain.
pub fn exit(name: &str, r: anyhow::Result<()>) -> std::process::ExitCode {
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

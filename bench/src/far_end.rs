//! `plant-sim --link udp:ADDR --config FILE`: the far end of a hardware-in-the-loop link
//! (`plant_sim_process::link::far_end`), its configuration read as `shaketable run` reads
//! it (the file merged onto its preset), again at each run's start.

/// `plant-sim --link udp:ADDR --config FILE`.
#[derive(Debug, clap::Parser)]
#[command(
    version,
    about = "shaketable far end: the plant emulator behind the wire contract (contract/CONTRACT.md), \
             serving one run after another to a host whose [pipeline.plant] program is \"bridge\""
)]
pub struct Args {
    /// Where to listen, udp:IP:PORT (port 0: any free one; the first line printed says
    /// which).
    #[arg(long, value_name = "udp:ADDR")]
    pub link: String,
    /// The run's configuration (the host's file: its plant, safety, rate, mode and
    /// [pipeline.plant.link] watchdog), read again at each run's start.
    #[arg(long)]
    pub config: std::path::PathBuf,
    /// The preset the file is merged onto (as `shaketable run --preset`).
    #[arg(long, value_enum)]
    pub preset: Option<crate::config::Preset>,
    /// realtime (this end's own clock) or lockstep (it steps when the drive arrives);
    /// default: the file's [pipeline] mode.
    #[arg(long, value_enum)]
    pub mode: Option<runtime::Mode>,
}

/// Serves runs until SIGINT or SIGTERM.
pub fn main(args: &Args) -> anyhow::Result<()> {
    runtime::child::init_logging();
    runtime::stop::install();
    let addr = args
        .link
        .strip_prefix("udp:")
        .ok_or_else(|| anyhow::anyhow!("--link {}: use udp:IP:PORT", args.link))?;
    let listen: std::net::SocketAddr = addr
        .parse()
        .map_err(|e| anyhow::anyhow!("--link {}: {e} (use udp:IP:PORT)", args.link))?;
    let load = || {
        let cfg = crate::config::RunConfig::load_onto(args.preset, &args.config)?;
        Ok(cfg.to_toml())
    };
    // A file that does not load is refused now, not at the first run.
    let text = load()?;
    let pl: runtime::PipelineConfig = runtime::config::section(&text, "pipeline")?;
    let rt = runtime::rt::apply("plant-sim", &pl.plant, args.mode.unwrap_or(pl.mode));
    tracing::debug!(?rt, "far end: real-time setup");
    plant_sim_process::link::far_end::serve(listen, args.mode, load)
}

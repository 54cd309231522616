//! `shaketable iterate`: iterative replication of a time-history reference (the method is
//! `shaketable_analysis::iterate`); its arguments and wiring (progress bar, output).

use std::path::{Path, PathBuf};

use controller::reference::ReferenceKind;
use shaketable_analysis::iterate::twr::UpdateSettings;
use shaketable_analysis::iterate::{IterateReport, Request, RunMode, iterate};
use shaketable_bench::config::RunConfig;

use super::{RunArgs, check_json_out, exit};

/// `shaketable iterate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub iterate: IterateArgs,
    /// Also write iterate.json's report to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Iterates; a run that tripped ends the iteration and exits as `run` does on a trip.
pub fn main(args: &Args) -> anyhow::Result<u8> {
    let cfg = args.run.load()?;
    check_json_out("--summary-json", args.summary_json.as_deref())?;
    super::writable_dir("--out", &args.iterate.out)?;
    let r = run(cfg, &args.iterate, args.summary_json.as_deref())?;
    Ok(if r.tripped() { exit::TRIP } else { exit::CLEAN })
}

/// `shaketable iterate`'s own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct IterateArgs {
    /// Corrections after the first run (runs: one more).
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// Where each run happens.
    #[arg(long, value_enum, default_value = "sim")]
    pub mode: RunMode,
    /// Directory for the command files (iteration-N.txt), their configurations
    /// (iteration-N.toml) and iterate.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the configured reference by the built-in El Centro 1940 N–S record scaled to
    /// this peak, g (it starts after the detector's identification).
    #[arg(long)]
    pub elcentro: Option<f64>,
    /// Iteration gain: the share of the error corrected per iteration, (0, 1].
    #[arg(long, default_value_t = UpdateSettings::default().gain)]
    pub gain: f64,
    /// No correction above this frequency, Hz.
    #[arg(long, default_value_t = UpdateSettings::default().max_hz)]
    pub max_hz: f64,
}

/// Runs `shaketable iterate` on `cfg`: a progress bar per run, the table on stdout, the
/// report also to `summary_json`.
pub fn run(
    mut cfg: RunConfig,
    args: &IterateArgs,
    summary_json: Option<&Path>,
) -> anyhow::Result<IterateReport> {
    if let Some(pga_g) = args.elcentro {
        anyhow::ensure!(
            pga_g.is_finite() && pga_g > 0.0,
            "--elcentro {pga_g}: the peak must be > 0 g"
        );
        cfg.controller.reference = ReferenceKind::Elcentro { pga_g };
        let identified = if cfg.detector.excite_until_s > 0.0 {
            cfg.detector.excite_until_s
        } else {
            shaketable_bench::config::DEFAULT_IDENTIFY_S
        };
        cfg.controller.reference_start_s = cfg.controller.reference_start_s.max(identified + 0.5);
    }
    let req = Request {
        cfg,
        iterations: args.iterations,
        mode: args.mode,
        out: args.out.clone(),
        settings: UpdateSettings {
            gain: args.gain,
            max_hz: args.max_hz,
            ..UpdateSettings::default()
        },
    };
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {pos}/{len} runs {elapsed}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let report = iterate(&req, |i, runs| {
        bar.set_length(runs as u64);
        bar.set_position(i as u64);
        bar.set_message(if i == 0 {
            "run 0 (the record as it is)".to_owned()
        } else {
            format!("run {i} (after {i} corrections)")
        });
    });
    bar.finish_and_clear();
    let report = report?;
    print!("{}", report.render());
    println!("written     {}", req.out.join("iterate.json").display());
    if let Some(path) = summary_json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    Ok(report)
}

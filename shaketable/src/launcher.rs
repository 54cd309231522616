//! The launcher: starts the process set of one run, supervises it, and merges the
//! processes' reports into the run's summary.
//!
//! - Every process gets the run id (in every service name) and the run's whole
//!   configuration, written once to the run's directory.
//! - The plant starts cycle 0 only once every process is connected.
//! - SIGINT/SIGTERM: forwarded to every child; each stops cleanly and writes its report;
//!   the summary is still printed.
//! - A child that dies: the others get SIGTERM, then SIGKILL after 100 ms; the launcher
//!   returns an error naming the child.
//! - Resources that a SIGKILLed earlier run left behind are removed first (iceoryx2 dead-node
//!   cleanup), and a new run id never meets them anyway.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use protocol::services::Role;
use runtime::report::{ControllerReport, DetectorReport, PlantReport, RecorderReport};

use crate::config::RunConfig;
use crate::summary::{PipelineSummary, Summary};

/// Where the binaries are and where the run keeps its files.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The run id.
    pub run_id: String,
    /// Directory holding `plant-sim`, `controller`, `detector`, `recorder`.
    pub bin_dir: PathBuf,
    /// The run's directory (config and reports).
    pub run_dir: PathBuf,
    /// The recording (when the recorder runs).
    pub out: Option<PathBuf>,
    /// Arguments for the plant process (`--replay FILE --speed X`).
    pub plant_args: Vec<String>,
}

impl Launch {
    /// A fresh run id, binaries next to the running executable (or `SHAKETABLE_BIN_DIR`).
    pub fn new(run_id: Option<String>) -> anyhow::Result<Self> {
        let run_id = run_id.unwrap_or_else(fresh_run_id);
        anyhow::ensure!(
            protocol::services::valid_run_id(&run_id),
            "--run-id {run_id:?}: use 1 to 64 characters of [A-Za-z0-9_-]"
        );
        let bin_dir = match std::env::var_os("SHAKETABLE_BIN_DIR") {
            Some(d) => PathBuf::from(d),
            None => std::env::current_exe()?
                .parent()
                .context("the executable has no directory")?
                .to_path_buf(),
        };
        let run_dir = std::env::temp_dir().join(format!("shaketable-{run_id}"));
        Ok(Self {
            run_id,
            bin_dir,
            run_dir,
            out: None,
            plant_args: Vec::new(),
        })
    }
}

/// `r<pid>-<ns>`: unique on the machine.
fn fresh_run_id() -> String {
    format!(
        "r{}-{}",
        std::process::id(),
        runtime::clock::monotonic_ns() % 1_000_000_000
    )
}

/// One started process.
struct Proc {
    role: Role,
    child: Child,
    report: PathBuf,
    status: Option<ExitStatus>,
}

/// Runs `cfg` on the process set and returns the summary.
pub fn run(cfg: &RunConfig, launch: &Launch) -> anyhow::Result<Summary> {
    runtime::stop::install();
    clean_stale_resources();
    std::fs::create_dir_all(&launch.run_dir)
        .with_context(|| format!("cannot create {}", launch.run_dir.display()))?;
    let config_path = launch.run_dir.join("config.toml");
    std::fs::write(&config_path, cfg.to_toml())
        .with_context(|| format!("cannot write {}", config_path.display()))?;

    let mut procs = Vec::new();
    for role in runtime::topology::Graph::of(&cfg.pipeline).roles() {
        match spawn(role, cfg, launch, &config_path) {
            Ok(p) => procs.push(p),
            Err(e) => {
                terminate(&mut procs);
                return Err(e);
            }
        }
    }
    tracing::info!(run_id = %launch.run_id, mode = ?cfg.pipeline.mode, "process set started");
    supervise(&mut procs)?;
    let summary = merge(cfg, launch, &procs)?;
    let _ = std::fs::remove_dir_all(&launch.run_dir);
    Ok(summary)
}

fn spawn(role: Role, cfg: &RunConfig, launch: &Launch, config: &Path) -> anyhow::Result<Proc> {
    let exe = launch.bin_dir.join(role.as_str());
    anyhow::ensure!(
        exe.exists(),
        "{} not found in {} (build the workspace: cargo build --release --workspace)",
        role.as_str(),
        launch.bin_dir.display()
    );
    let report = launch.run_dir.join(format!("{}.json", role.as_str()));
    let _ = std::fs::remove_file(&report);
    let mut cmd = Command::new(&exe);
    cmd.arg("--run-id")
        .arg(&launch.run_id)
        .arg("--config")
        .arg(config)
        .arg("--report")
        .arg(&report)
        .stdin(Stdio::null());
    if let (Role::Recorder, Some(out)) = (role, &launch.out) {
        cmd.arg("--out").arg(out);
    }
    if role == Role::Plant {
        cmd.args(&launch.plant_args);
        cmd.arg("--truth-derivative")
            .arg(cfg.truth_derivative().to_string());
    }
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "warn");
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    Ok(Proc {
        role,
        child,
        report,
        status: None,
    })
}

/// Waits for every child; on a stop request forwards SIGTERM; on a child's death stops the
/// rest and names it.
fn supervise(procs: &mut [Proc]) -> anyhow::Result<()> {
    let mut forwarded = false;
    loop {
        if runtime::stop::requested() && !forwarded {
            forwarded = true;
            for p in procs.iter().filter(|p| p.status.is_none()) {
                signal(&p.child, libc::SIGTERM);
            }
        }
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            if let Some(st) = p.child.try_wait()? {
                p.status = Some(st);
                if !st.success() {
                    let role = p.role.as_str();
                    terminate(procs);
                    anyhow::bail!("{role} died ({}); the run was stopped", describe(st));
                }
            }
        }
        if procs.iter().all(|p| p.status.is_some()) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// SIGTERM to every live child, SIGKILL after 100 ms to what is left.
fn terminate(procs: &mut [Proc]) {
    for p in procs.iter().filter(|p| p.status.is_none()) {
        signal(&p.child, libc::SIGTERM);
    }
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(100) {
        let mut live = false;
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            match p.child.try_wait() {
                Ok(Some(st)) => p.status = Some(st),
                _ => live = true,
            }
        }
        if !live {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        let _ = p.child.kill();
        p.status = p.child.wait().ok();
    }
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: plain syscall on a child we started and have not reaped.
    unsafe { libc::kill(child.id() as i32, sig) };
}

fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

/// Removes what dead iceoryx2 nodes (of earlier, killed runs) left behind.
fn clean_stale_resources() {
    use iceoryx2::prelude::*;
    set_log_level_from_env_or(LogLevel::Error);
    if let Ok(node) = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
    {
        let _ = node.try_cleanup_dead_nodes();
    }
}

fn merge(cfg: &RunConfig, launch: &Launch, procs: &[Proc]) -> anyhow::Result<Summary> {
    let path = |role: Role| {
        procs
            .iter()
            .find(|p| p.role == role)
            .map(|p| p.report.clone())
    };
    let read = |role: Role| path(role).context("not started");
    let plant: PlantReport = runtime::report::read(&read(Role::Plant)?)?;
    let ctl: ControllerReport = runtime::report::read(&read(Role::Controller)?)?;
    let det: DetectorReport = runtime::report::read(&read(Role::Detector)?)?;
    let rec: Option<RecorderReport> = match path(Role::Recorder) {
        Some(p) => Some(runtime::report::read(&p)?),
        None => None,
    };
    let mut rt = vec![
        ("plant-sim".to_owned(), plant.rt.clone()),
        ("controller".to_owned(), ctl.rt.clone()),
        ("detector".to_owned(), det.rt.clone()),
    ];
    if let Some(r) = &rec {
        rt.push(("recorder".to_owned(), r.rt.clone()));
    }
    let mode = match cfg.pipeline.mode {
        runtime::Mode::Realtime => "realtime",
        runtime::Mode::Lockstep => "lockstep",
    };
    Ok(Summary {
        mode: mode.into(),
        rate_hz: cfg.rate_hz,
        cycles: plant.cycles,
        plant_model: format!("{:?}", cfg.plant.model),
        resonances_true_hz: plant.resonances_true_hz,
        resonances_natural_hz: plant.resonances_natural_hz,
        resonances_estimated_hz: det.resonances_estimated_hz,
        notches_enabled: cfg.controller.notches_enabled,
        notch_sets_applied: ctl.notch_sets_applied,
        notch_sets_rejected: ctl.notch_sets_rejected,
        tracking_error_max_m_s2: ctl.tracking_error_max_m_s2,
        tracking_error_rms_m_s2: ctl.tracking_error_rms_m_s2,
        deadline_misses: plant.deadline_misses,
        safe_stop: ctl.safe_stop,
        plant_fault: plant.plant_fault,
        drive_digest: ctl.drive_digest,
        loop_s: plant.loop_ns as f64 * 1e-9,
        pipeline: Some(PipelineSummary {
            run_id: launch.run_id.clone(),
            interrupted: plant.interrupted,
            longest_miss_run: plant.longest_miss_run,
            loop_latency_ns: [
                plant.loop_latency_p50_ns,
                plant.loop_latency_p99_ns,
                plant.loop_latency_max_ns,
            ],
            wake_jitter_p99_ns: plant.wake_jitter_p99_ns,
            ramp_down_cycles: plant.ramp_down_cycles,
            notch_sets_late: ctl.notch_sets_late,
            notch_sets_published: det.notch_sets_published,
            sensors_skipped: ctl.sensors_skipped,
            detector_gaps: det.gaps,
            applied_drive_digest: plant.applied_drive_digest,
            recorded: rec.as_ref().map(|r| r.messages.clone()).unwrap_or_default(),
            recorder_gaps: rec.map(|r| r.gaps).unwrap_or_default(),
            rt,
        }),
    })
}

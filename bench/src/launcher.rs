//! The launcher: starts the process set of one run, supervises it, and merges the
//! processes' reports into the run's summary.
//!
//! - Every process gets the run id (in every service name) and the run's whole
//!   configuration, written once to the run's directory.
//! - The plant starts cycle 0 only once every process is connected.
//! - SIGINT/SIGTERM, or a child that dies: the orderly stop of [`crate::supervise`] (the
//!   plant ramps the valve to zero first, the recorder finishes its file last); on a death
//!   the launcher returns [`crate::supervise::Died`] naming the child. Children die with the
//!   launcher (`PR_SET_PDEATHSIG`, one process group).
//! - Resources that a SIGKILLed earlier run left behind are removed first (iceoryx2 dead-node
//!   cleanup), and a new run id never meets them anyway.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::Context;
use plant_sim_process::PlantReport;
use protocol::services::Role;
use shaketable_controller_process::ControllerReport;
use shaketable_detector_process::DetectorReport;
use shaketable_recorder_process::RecorderReport;

use crate::config::RunConfig;
use crate::summary::{PipelineSummary, Summary};
use crate::supervise::{self, Proc};

/// Where the binaries are and where the run keeps its files.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The run id.
    pub run_id: String,
    /// Directory holding `plant-sim`, `controller`, `detector`, `recorder`, `monitor`.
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

/// Runs `cfg` on the process set and returns the summary.
pub fn run(cfg: &RunConfig, launch: &Launch) -> anyhow::Result<Summary> {
    // Every part is built once here, so that a field any process would refuse is named
    // before a process starts or a byte of shared memory exists.
    crate::sim::Simulation::new(cfg)?;
    if cfg.pipeline.monitored {
        cfg.monitor.preflight().map_err(anyhow::Error::msg)?;
    }
    runtime::stop::install();
    clean_stale_resources();
    std::fs::create_dir_all(&launch.run_dir)
        .with_context(|| format!("cannot create {}", launch.run_dir.display()))?;
    let config_path = launch.run_dir.join("config.toml");
    std::fs::write(&config_path, cfg.to_toml())
        .with_context(|| format!("cannot write {}", config_path.display()))?;

    // The processes unlink their doorbells once all have them; if one died before, this does.
    let _doorbells = RemoveOnDrop(runtime::doorbell::path(&launch.run_id));
    let mut procs: Vec<Proc> = Vec::new();
    for role in runtime::topology::Graph::of(&cfg.pipeline).roles() {
        // One process group for the run, led by the first child.
        let pgid = procs.first().map_or(0, |p| p.child.id() as i32);
        match spawn(role, cfg, launch, &config_path, pgid) {
            Ok(p) => procs.push(p),
            Err(e) => {
                supervise::shut_down(&mut procs);
                return Err(e);
            }
        }
    }
    tracing::info!(run_id = %launch.run_id, mode = ?cfg.pipeline.mode, "process set started");
    let continues = cfg.safety.on_detector_loss == plant_sim::DetectorLoss::Continue
        && cfg.pipeline.mode == runtime::Mode::Realtime;
    let outcome = supervise::supervise(&mut procs, continues);
    let summary_path = launch.run_dir.join("summary.json");
    let linger = std::time::Duration::from_secs_f64(cfg.monitor.linger_s);
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            supervise::finish_monitor(&mut procs, None, &summary_path, linger);
            return Err(e.into());
        }
    };
    if let Some(died) = outcome.died {
        supervise::finish_monitor(&mut procs, None, &summary_path, linger);
        return Err(died.into());
    }
    let merged = merge(cfg, launch, &procs);
    let mut summary = match merged {
        Ok(s) => s,
        Err(e) => {
            supervise::finish_monitor(&mut procs, None, &summary_path, linger);
            return Err(e);
        }
    };
    if let Some(p) = summary.pipeline.as_mut() {
        p.degraded = outcome.degraded;
    }
    let json = serde_json::to_string_pretty(&summary).ok();
    supervise::finish_monitor(&mut procs, json.as_deref(), &summary_path, linger);
    if let (Some(p), Some(m)) = (
        summary.pipeline.as_mut(),
        procs.iter().find(|p| p.role == Role::Monitor),
    ) {
        p.monitor = std::fs::read_to_string(&m.report)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        if let Some(st) = m.status.filter(|st| !st.success()) {
            p.degraded.push(format!("monitor exited: {st}"));
        }
    }
    let _ = std::fs::remove_dir_all(&launch.run_dir);
    Ok(summary)
}

fn spawn(
    role: Role,
    cfg: &RunConfig,
    launch: &Launch,
    config: &Path,
    pgid: i32,
) -> anyhow::Result<Proc> {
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
    if role == Role::Monitor {
        cmd.arg("--summary")
            .arg(launch.run_dir.join("summary.json"));
    }
    if role == Role::Plant {
        if cfg.pipeline.plant_program() == runtime::config::PlantProgram::Bridge {
            // The bridge is the plant-sim binary with the link as its I/O.
            anyhow::ensure!(
                launch.plant_args.is_empty(),
                "a replay runs the built-in plant: [pipeline.plant] program = \"bridge\" takes none"
            );
            cmd.arg("--bridge");
        }
        cmd.args(&launch.plant_args);
        cmd.arg("--truth-derivative")
            .arg(cfg.truth_derivative().to_string());
    }
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "warn");
    }
    supervise::tie_to_launcher(&mut cmd, pgid);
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

/// A file removed when the run ends, however it ends.
struct RemoveOnDrop(std::path::PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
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
    // A lost detector (degraded mode) left no report.
    let det: DetectorReport = runtime::report::read(&read(Role::Detector)?).unwrap_or_default();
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
        resonances_found: det.resonances_found,
        resonances_searched_hz: det.resonances_searched_hz,
        notches_enabled: cfg.controller.notches_enabled,
        notch_sets_applied: ctl.notch_sets_applied,
        notch_sets_rejected: ctl.notch_sets_rejected,
        notch_rejections: ctl.notch_rejections.clone(),
        tracking_error_max_m_s2: ctl.tracking_error_max_m_s2,
        tracking_error_rms_m_s2: ctl.tracking_error_rms_m_s2,
        deadline_misses: plant.deadline_misses,
        safe_stop: ctl.safe_stop,
        plant_fault: plant.plant_fault,
        drive_digest: ctl.drive_digest,
        loop_s: plant.loop_ns as f64 * 1e-9,
        trip: plant.trip.clone(),
        report_after_s: cfg.report_after_s,
        whole_run: plant.whole_run,
        sine_control: ctl.sine_control,
        level_ladder: ctl.level_ladder,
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
            sensors_lost: ctl.sensors_lost,
            apc: ctl.apc,
            detector_gaps: det.gaps,
            applied_drive_digest: plant.applied_drive_digest,
            recorded: rec.as_ref().map(|r| r.messages.clone()).unwrap_or_default(),
            absent_drive_cycles: rec.as_ref().map_or(0, |r| r.absent_drive_cycles),
            recorder_gaps: rec.map(|r| r.gaps).unwrap_or_default(),
            rt,
            degraded: Vec::new(),
            monitor: None,
            link: plant.link,
        }),
    })
}

/// Runs `cfg` on the process set with the recorder into a scratch file, and returns the
/// summary and the recording read back (the file is removed).
pub fn run_recorded(cfg: &RunConfig) -> anyhow::Result<(Summary, recorder::reader::Recording)> {
    let mut launch = Launch::new(None)?;
    let file = std::env::temp_dir().join(format!("shaketable-{}.mcap", launch.run_id));
    launch.out = Some(file.clone());
    let mut cfg = cfg.clone();
    cfg.pipeline.record = true;
    let summary = run(&cfg, &launch);
    let bytes = std::fs::read(&file);
    let _ = std::fs::remove_file(&file);
    let summary = summary?;
    let bytes = bytes.with_context(|| format!("the run's recording {}", file.display()))?;
    Ok((summary, recorder::reader::read(&bytes)?))
}

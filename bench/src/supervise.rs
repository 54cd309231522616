//! Supervision of a run's processes: they die with the launcher, and any failure ends in an
//! orderly stop.
//!
//! - Every child gets `PR_SET_PDEATHSIG` = SIGTERM before it runs (and exits at once if the
//!   launcher is already gone), and all of them share one process group: `kill -9` of the
//!   launcher stops the set (the plant ramps the valve to zero on SIGTERM).
//! - Stop order, on a stop request or a dead process: the loop to safe first (the plant:
//!   SIGTERM, it ramps the valve to zero within `ramp_down_s` and tells everyone the run is
//!   over), then the controller and the detector, the recorder last with a bounded time to
//!   finish its file ([`RECORDER_FINISH`]); whatever is still alive after its bound gets
//!   SIGKILL.
//! - The detector's death is a degraded mode when the configuration says so (real time,
//!   `safety.on_detector_loss = "continue"`): the loop goes on with the last good notch set.

use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use protocol::services::Role;

/// How long the recorder may take to finish its file after the loop stopped.
pub const RECORDER_FINISH: Duration = Duration::from_secs(10);

/// One started process.
#[derive(Debug)]
pub struct Proc {
    /// Its role.
    pub role: Role,
    /// The child.
    pub child: Child,
    /// Where it writes its report.
    pub report: std::path::PathBuf,
    /// Its exit status, once reaped.
    pub status: Option<ExitStatus>,
}

/// A process that died during the run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{role} died ({status}); the run was stopped")]
pub struct Died {
    /// The role.
    pub role: &'static str,
    /// How it ended.
    pub status: String,
}

/// How the run ended, as supervision saw it.
#[derive(Debug, Default)]
pub struct Outcome {
    /// The first process that died, if one did (the run was stopped).
    pub died: Option<Died>,
    /// Degraded modes entered (the detector lost, the loop went on).
    pub degraded: Vec<String>,
}

/// Prepares `cmd` so that the child dies with the launcher and joins the run's process
/// group `pgid` (0: the child leads a new group).
pub fn tie_to_launcher(cmd: &mut Command, pgid: i32) {
    // SAFETY: getpid is async-signal-safe and read here, in the parent.
    let parent = unsafe { libc::getpid() };
    cmd.process_group(pgid);
    // SAFETY: only async-signal-safe calls (prctl, getppid, _exit) between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
}

/// Waits for every child. A stop request or a death starts the orderly stop; the detector's
/// death is degraded, not fatal, when `detector_loss_continues`.
pub fn supervise(procs: &mut [Proc], detector_loss_continues: bool) -> std::io::Result<Outcome> {
    let mut out = Outcome::default();
    loop {
        if runtime::stop::requested() {
            shut_down(procs);
            return Ok(out);
        }
        for i in 0..procs.len() {
            let p = &mut procs[i];
            if p.status.is_some() {
                continue;
            }
            let Some(st) = p.child.try_wait()? else {
                continue;
            };
            p.status = Some(st);
            if st.success() {
                continue;
            }
            let died = Died {
                role: p.role.as_str(),
                status: describe(st),
            };
            if p.role == Role::Monitor {
                // Off the loop: the run goes on without its live view.
                tracing::error!("{died}: the run goes on without the live view and the gateway");
                out.degraded.push(format!("monitor lost ({})", died.status));
                continue;
            }
            if p.role == Role::Detector && detector_loss_continues {
                tracing::error!("{died}: degraded, the loop goes on with the last good notch set");
                out.degraded
                    .push(format!("detector lost ({})", died.status));
                continue;
            }
            tracing::error!("{died}");
            out.died = Some(died);
            shut_down(procs);
            return Ok(out);
        }
        // The monitor is not waited for: it serves the summary the launcher writes after.
        if procs
            .iter()
            .all(|p| p.status.is_some() || p.role == Role::Monitor)
        {
            return Ok(out);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The orderly stop: plant, then controller and detector, recorder last; each bounded.
pub fn shut_down(procs: &mut [Proc]) {
    let order: [(&[Role], Duration, Duration); 3] = [
        (&[Role::Plant], Duration::ZERO, Duration::from_secs(2)),
        // They end by themselves on the plant's stop message; SIGTERM if they do not.
        (
            &[Role::Controller, Role::Detector],
            Duration::from_millis(500),
            Duration::from_secs(1),
        ),
        // The recorder ends by itself once the plant's stop and the detector's last status
        // are in (at most 1 s after the plant); then SIGTERM, and time to finish its file.
        (
            &[Role::Recorder],
            Duration::from_millis(1500),
            RECORDER_FINISH,
        ),
    ];
    for (roles, grace, bound) in order {
        let of = |p: &Proc| roles.contains(&p.role);
        wait_for(procs, of, grace);
        for p in procs.iter().filter(|p| p.status.is_none() && of(p)) {
            signal(&p.child, libc::SIGTERM);
        }
        wait_for(procs, of, bound);
        for p in procs.iter_mut().filter(|p| p.status.is_none() && of(p)) {
            tracing::error!("{} did not stop within {bound:?}: SIGKILL", p.role.as_str());
            let _ = p.child.kill();
            p.status = p.child.wait().ok();
        }
    }
}

/// The monitor, once the run is over: it gets the summary (`summary` is written to
/// `summary_path`, renamed into place whole), serves it for `linger`, and exits by itself;
/// else SIGTERM, then SIGKILL.
pub fn finish_monitor(
    procs: &mut [Proc],
    summary: Option<&str>,
    summary_path: &std::path::Path,
    linger: Duration,
) {
    let of = |p: &Proc| p.role == Role::Monitor;
    if !procs.iter().any(|p| of(p) && p.status.is_none()) {
        return;
    }
    let grace = match summary {
        Some(json) => {
            let tmp = summary_path.with_extension("tmp");
            let written =
                std::fs::write(&tmp, json).and_then(|_| std::fs::rename(&tmp, summary_path));
            if let Err(e) = written {
                tracing::error!("cannot hand the summary to the monitor: {e}");
            }
            linger + Duration::from_secs(2)
        }
        None => Duration::ZERO,
    };
    wait_for(procs, of, grace);
    for p in procs.iter().filter(|p| p.status.is_none() && of(p)) {
        signal(&p.child, libc::SIGTERM);
    }
    wait_for(procs, of, Duration::from_secs(3));
    for p in procs.iter_mut().filter(|p| p.status.is_none() && of(p)) {
        tracing::error!("monitor did not stop: SIGKILL");
        let _ = p.child.kill();
        p.status = p.child.wait().ok();
    }
}

/// Reaps the processes `of` selects until all are gone or `bound` passed.
fn wait_for(procs: &mut [Proc], of: impl Fn(&Proc) -> bool, bound: Duration) {
    let t0 = Instant::now();
    loop {
        let mut live = false;
        for p in procs.iter_mut().filter(|p| p.status.is_none() && of(p)) {
            match p.child.try_wait() {
                Ok(Some(st)) => p.status = Some(st),
                _ => live = true,
            }
        }
        if !live || t0.elapsed() >= bound {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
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

//! Real-time setup of one process: CPU affinity, SCHED_FIFO priority, `mlockall`. What the
//! OS refuses is reported once (a warning and the report) and the run goes on.

use serde::{Deserialize, Serialize};

use crate::{Mode, ProcessConfig};

/// What the process got.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RtReport {
    /// The CPU it is pinned to, if pinning worked.
    pub cpu: Option<usize>,
    /// The SCHED_FIFO priority it runs at, if that worked.
    pub fifo_priority: Option<u8>,
    /// `mlockall` succeeded.
    pub mlockall: bool,
    /// What was refused, one line each.
    pub refused: Vec<String>,
}

/// Applies `cfg`: the CPU, the SCHED_FIFO priority of `mode`, and `mlockall` in real time.
pub fn apply(role: &str, cfg: &ProcessConfig, mode: Mode) -> RtReport {
    let mut r = RtReport::default();
    if let Some(cpu) = cfg.cpu {
        let cores = core_affinity::get_core_ids().unwrap_or_default();
        match cores.iter().find(|c| c.id == cpu) {
            Some(&c) if core_affinity::set_for_current(c) => r.cpu = Some(cpu),
            Some(_) => r.refused.push(format!("pinning to CPU {cpu} refused")),
            None => r.refused.push(format!(
                "CPU {cpu} does not exist (this machine has {})",
                cores.len()
            )),
        }
    }
    let fifo = cfg.fifo_for(mode);
    if fifo > 0 {
        let p = libc::sched_param {
            sched_priority: fifo as i32,
        };
        // SAFETY: plain syscall on the calling thread with a valid sched_param.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) };
        if rc == 0 {
            r.fifo_priority = Some(fifo);
        } else {
            r.refused.push(format!(
                "SCHED_FIFO priority {fifo} refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    if mode == Mode::Realtime && cfg.mlockall {
        // SAFETY: plain syscall.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            r.mlockall = true;
        } else {
            r.refused.push(format!(
                "mlockall refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    for line in &r.refused {
        tracing::warn!(process = role, "{line}; going on without it");
    }
    r
}

/// A CPU (re-exported for the baselines).
pub type CoreId = core_affinity::CoreId;

/// The CPUs of this machine.
pub fn core_ids() -> Vec<CoreId> {
    core_affinity::get_core_ids().unwrap_or_default()
}

/// Pins the calling thread to `c`.
pub fn pin_to(c: CoreId) -> bool {
    core_affinity::set_for_current(c)
}

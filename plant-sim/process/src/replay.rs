//! `--replay`: a recording's sensor stream published at its recorded times (scaled by
//! `--speed`) to a live controller and detector; the drives that answer are counted, not
//! applied.

use std::path::Path;

use protocol::{Sensor, flags};
use runtime::clock::{monotonic_ns, sleep_until_ns};
use runtime::process::Flow;
use runtime::wait::{Waited, Waiter};

use crate::PlantProcess;

/// The recorded sensors and the playback clock.
#[derive(Debug)]
pub(crate) struct Replay {
    sensors: Vec<Sensor>,
    speed: f64,
    start_ns: u64,
}

impl Replay {
    /// The sensor stream of a recording (stop messages left out; a damaged file gives its
    /// readable prefix).
    pub(crate) fn load(path: &Path, speed: f64) -> anyhow::Result<Self> {
        anyhow::ensure!(
            speed.is_finite() && speed > 0.0,
            "--speed {speed}: must be a positive number"
        );
        let bytes = std::fs::read(path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let r = recorder::reader::read(&bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if let Some(d) = &r.damage {
            tracing::warn!("{}: replaying the readable prefix ({d})", path.display());
        }
        let sensors: Vec<Sensor> = r
            .sensors
            .into_iter()
            .filter(|s| s.flags & flags::STOP == 0)
            .collect();
        anyhow::ensure!(!sensors.is_empty(), "{}: no sensor samples", path.display());
        Ok(Self {
            sensors,
            speed,
            start_ns: 0,
        })
    }

    /// Samples to publish.
    pub(crate) fn len(&self) -> u64 {
        self.sensors.len() as u64
    }
}

impl PlantProcess {
    pub(crate) fn replay_cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        if runtime::stop::requested() {
            return Ok(Flow::Done);
        }
        let i = self.k as usize;
        let Some(r) = self.replay.as_mut() else {
            return Ok(Flow::Done);
        };
        if i == 0 {
            r.start_ns = monotonic_ns() + 1_000_000;
        }
        let first = r.sensors[0].publish_ns;
        let rec = r.sensors[i];
        let due = r.start_ns + (rec.publish_ns.saturating_sub(first) as f64 / r.speed) as u64;
        // The drive the recorded plant applied over cycle i comes with sample i + 1.
        let applied = r.sensors.get(i + 1).map(|n| n.applied_drive);
        sleep_until_ns(due);
        let mut s = rec;
        s.cycle = i as u64;
        s.scheduled_ns = due;
        s.wake_ns = monotonic_ns();
        s.publish_ns = monotonic_ns();
        self.p.sensor.send(s)?;
        let deadline = due + 50_000_000;
        let got = waiter.until(Some(deadline), || self.drive_for(i as u64))?;
        let d = match got {
            Waited::Got(d) => Some(d),
            Waited::Timeout => {
                self.report.deadline_misses += 1;
                None
            }
            Waited::Stop => return Ok(Flow::Done),
        };
        let answered = d.map_or(self.report.last_applied_drive, |d| d.drive);
        self.report.last_applied_drive = answered;
        let r = self.record(&s, d.as_ref(), applied.unwrap_or(answered));
        self.p.tap.send(r)?;
        self.report.cycles = i as u64 + 1;
        self.k += 1;
        Ok(Flow::Continue)
    }
}

//! The real-time cycle: absolute wake-ups at kT on CLOCK_MONOTONIC, a deadline for the
//! drive, the hold-then-ramp policy on a miss.

use crate::report::PlantReport;
use runtime::PipelineConfig;
use runtime::clock::{monotonic_ns, sleep_until_ns};
use runtime::process::Flow;
use runtime::stats::LatencyHistogram;
use runtime::wait::{Waited, Waiter};

use crate::{PlantProcess, sensor};

/// The real-time schedule and what it measures.
#[derive(Debug)]
pub(crate) struct Clock {
    start_ns: u64,
    rate_hz: f64,
    deadline_ns: u64,
    spin_ns: u64,
    /// When the plant had the last drive in hand, ns (0: it did not come in time).
    drive_receive_ns: u64,
    /// Sensor(k) published → Drive(k) here, ns.
    latency: LatencyHistogram,
    /// Actual − scheduled wake-up, ns.
    jitter: LatencyHistogram,
}

impl Clock {
    pub(crate) fn new(p: &PipelineConfig, rate_hz: f64) -> Self {
        let period_ns = (1e9 / rate_hz).round() as u64;
        Self {
            start_ns: 0,
            rate_hz,
            deadline_ns: (p.deadline_fraction * period_ns as f64) as u64,
            spin_ns: (p.wake_spin_us * 1e3) as u64,
            drive_receive_ns: 0,
            latency: LatencyHistogram::default(),
            jitter: LatencyHistogram::default(),
        }
    }

    /// Cycle 0 is 1 ms after `now_ns`.
    pub(crate) fn start(&mut self, now_ns: u64) {
        self.start_ns = now_ns + 1_000_000;
    }

    /// kT, ns on CLOCK_MONOTONIC (computed from k, so no drift accumulates).
    fn scheduled(&self, k: u64) -> u64 {
        self.start_ns + (k as f64 * 1e9 / self.rate_hz).round() as u64
    }

    /// When the plant had the last drive in hand, ns (0: the last drive was missed).
    pub(crate) fn last_receive_ns(&self) -> u64 {
        self.drive_receive_ns
    }

    /// The latency figures into the report.
    pub(crate) fn fill(&self, r: &mut PlantReport) {
        r.loop_latency_p50_ns = self.latency.quantile_ns(0.5);
        r.loop_latency_p99_ns = self.latency.quantile_ns(0.99);
        r.loop_latency_max_ns = self.latency.max_ns();
        r.wake_jitter_p99_ns = self.jitter.quantile_ns(0.99);
    }
}

impl PlantProcess {
    pub(crate) fn realtime_cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        let k = self.k;
        if runtime::stop::requested() && !self.guard.ramping_to_stop() {
            // A stop from outside: the valve ramps to zero before the run ends.
            self.report.interrupted = true;
            self.guard.stop();
        }
        let Some(clock) = self.clock.as_mut() else {
            return Ok(Flow::Done);
        };
        let scheduled = clock.scheduled(k);
        // The shared-memory samples are taken before the wake-up, not in the loop.
        let slot = self.p.sensor.loan()?;
        let tap_slot = self.p.tap.loan()?;
        sleep_until_ns(scheduled.saturating_sub(clock.spin_ns));
        while monotonic_ns() < scheduled {
            core::hint::spin_loop();
        }
        let wake_ns = monotonic_ns();
        clock.jitter.push(wake_ns - scheduled);
        let drive_receive_ns = std::mem::take(&mut clock.drive_receive_ns);
        let m = self.plant.sample();
        self.guard.measured(k, &m);
        let p = self.guard.policy();
        let mut s = sensor(k, &m, p.applied(), p.misses());
        s.scheduled_ns = scheduled;
        s.wake_ns = wake_ns;
        s.drive_receive_ns = drive_receive_ns;
        s.flags |= self.guard_flags();
        s.publish_ns = monotonic_ns();
        self.p.sensor.send_loaned(slot, s)?;
        let deadline = scheduled + self.clock.as_ref().map_or(0, |c| c.deadline_ns);
        let got = waiter.until(Some(deadline), || self.drive_for(k))?;
        let (applied, drive) = match got {
            Waited::Got(d) => {
                let got_ns = monotonic_ns();
                let clock = self.clock.as_mut().expect("real time has a clock");
                clock.latency.push(got_ns.saturating_sub(s.publish_ns));
                clock.drive_receive_ns = got_ns;
                (self.apply(k, &d, &s), Some(d))
            }
            Waited::Timeout => (self.guard.on_miss(k, self.max_misses), None),
            // The stop request: no waiting for drives while the valve ramps.
            Waited::Stop => {
                // The stop came while waiting for the drive (the check at the top of the
                // cycle sees the guard already ramping from here on).
                self.report.interrupted = true;
                self.guard.stop();
                (self.guard.ramp(), None)
            }
        };
        // Off the loop from here: the drive is in.
        let r = self.record(&s, drive.as_ref(), applied);
        self.p.tap.send_loaned(tap_slot, r)?;
        self.finish_cycle(applied)
    }
}

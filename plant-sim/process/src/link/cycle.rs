//! The bridge's cycle: the far end is the clock. Read Sensor(k) from the link (within the
//! watchdog) → the guard → publish it → wait for Drive(k) (real time: until the deadline)
//! → the guard → write Drive(k) to the link → the tap.

use protocol::flags;
use runtime::Mode;
use runtime::clock::monotonic_ns;
use runtime::process::Flow;
use runtime::wait::{Waited, Waiter};

use super::LinkRead;
use super::bridge::measurements;
use crate::PlantProcess;

impl PlantProcess {
    pub(crate) fn link_cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        if runtime::stop::requested() && !self.guard.ramping_to_stop() {
            self.report.interrupted = true;
            self.guard.stop();
        }
        if self.mode == Mode::Lockstep && !self.wait_for_readers(waiter, self.k)? {
            self.report.interrupted = true;
            return Ok(Flow::Done);
        }
        let Some(link) = self.link.as_mut() else {
            return Ok(Flow::Done);
        };
        let mut s = match link.read(self.k) {
            LinkRead::Sensor(s) => s,
            LinkRead::Trip(t) => {
                // The link is gone or unreliable: the far end owns the valve and ramps it;
                // nothing more can be read here.
                self.guard.operator_trip(t);
                return Ok(Flow::Done);
            }
            LinkRead::Stop => {
                self.report.interrupted = true;
                return Ok(Flow::Done);
            }
        };
        // The far end's cycle is the loop's (a lost Sensor is a cycle this host skips).
        let k = s.cycle;
        self.k = k;
        self.guard.measured(k, &measurements(&s));
        if s.flags & flags::FAULT != 0 && self.guard.tripped().is_none() {
            let t = link.far_end_fault(k);
            self.guard.operator_trip(t);
        }
        let deadline_ns = link.deadline_ns(self.deadline_fraction);
        s.flags |= self.guard_flags();
        s.publish_ns = monotonic_ns();
        self.p.sensor.send(s)?;
        let deadline = match self.mode {
            Mode::Realtime => Some(s.publish_ns + deadline_ns),
            Mode::Lockstep => None,
        };
        let (applied, drive) = match waiter.until(deadline, || self.drive_for(k))? {
            Waited::Got(d) => (self.apply(k, &d, &s), Some(d)),
            Waited::Timeout => (self.guard.on_miss(k, self.max_misses), None),
            Waited::Stop if self.mode == Mode::Lockstep => {
                self.report.interrupted = true;
                return Ok(Flow::Done);
            }
            Waited::Stop => {
                self.report.interrupted = true;
                self.guard.stop();
                (self.guard.ramp(), None)
            }
        };
        if let Some(link) = self.link.as_mut() {
            link.write(drive.as_ref(), k, applied)?;
        }
        // The drive is out: a far end on this core (a bench on one machine, at the same
        // SCHED_FIFO priority) takes it now, not after this host's bookkeeping below, as
        // a far end on a machine of its own would. Nothing else of that priority: no cost.
        if self.mode == Mode::Realtime {
            std::thread::yield_now();
        }
        let r = self.record(&s, drive.as_ref(), applied);
        self.p.tap.send(r)?;
        self.finish_cycle(applied)
    }
}

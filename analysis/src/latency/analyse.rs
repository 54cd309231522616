//! Per-cycle figures from a recording's timestamps, into HDR histograms (ns).

use hdrhistogram::Histogram;
use recorder::reader::Recording;

/// One measured quantity.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Key (file name of its `.hgrm`).
    pub key: &'static str,
    /// What it measures.
    pub what: &'static str,
    /// The values, ns.
    pub hist: Histogram<u64>,
}

fn hist() -> Histogram<u64> {
    // 1 ns .. 100 s at 3 significant digits.
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds")
}

fn record(h: &mut Histogram<u64>, v: u64) {
    let _ = h.record(v.max(1));
}

/// The figures the issue names: wake-up jitter, sensor → controller, controller compute,
/// drive → plant, the whole loop, detector set computed → applied.
pub fn figures(r: &Recording) -> Vec<Figure> {
    let sensors: Vec<_> = r
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
        .collect();
    let drives: Vec<_> = r
        .drives
        .iter()
        .filter(|d| d.flags & protocol::flags::STOP == 0)
        .collect();
    let mut jitter = hist();
    let mut to_ctl = hist();
    let mut compute = hist();
    let mut to_plant = hist();
    let mut whole = hist();
    let mut notch = hist();
    for s in &sensors {
        if s.scheduled_ns > 0 {
            record(&mut jitter, s.wake_ns.saturating_sub(s.scheduled_ns));
        }
    }
    let mut drive_at = std::collections::HashMap::with_capacity(drives.len());
    for d in &drives {
        record(
            &mut to_ctl,
            d.receive_ns.saturating_sub(d.sensor_publish_ns),
        );
        record(&mut compute, d.publish_ns.saturating_sub(d.receive_ns));
        drive_at.insert(d.cycle, d.publish_ns);
    }
    for w in sensors.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.cycle == a.cycle + 1 && b.drive_receive_ns > 0 {
            record(&mut whole, b.drive_receive_ns.saturating_sub(a.publish_ns));
            if let Some(&p) = drive_at.get(&a.cycle) {
                record(&mut to_plant, b.drive_receive_ns.saturating_sub(p));
            }
        }
    }
    for c in &r.notches {
        let q = c.set.sequence as u32;
        if let Some(d) = drives
            .iter()
            .find(|d| d.notch_sequence >= q && d.publish_ns >= c.publish_ns)
        {
            record(&mut notch, d.publish_ns - c.publish_ns);
        }
    }
    vec![
        Figure {
            key: "wake_jitter",
            what: "plant wake-up: actual - scheduled",
            hist: jitter,
        },
        Figure {
            key: "sensor_to_controller",
            what: "Sensor(k) published -> controller has it",
            hist: to_ctl,
        },
        Figure {
            key: "controller_compute",
            what: "controller: sensor in hand -> Drive(k) published",
            hist: compute,
        },
        Figure {
            key: "drive_to_plant",
            what: "Drive(k) published -> plant has it",
            hist: to_plant,
        },
        Figure {
            key: "loop",
            what: "whole loop: Sensor(k) published -> Drive(k) at the plant",
            hist: whole,
        },
        Figure {
            key: "notch_set_to_applied",
            what: "notch set published -> first drive with it",
            hist: notch,
        },
    ]
}

/// (cycle, loop latency ns) for the plot, at most 4 000 points (the worst of each bucket).
pub fn loop_series(r: &Recording) -> Vec<(u64, u64)> {
    let sensors: Vec<_> = r
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
        .collect();
    let all: Vec<(u64, u64)> = sensors
        .windows(2)
        .filter(|w| w[1].cycle == w[0].cycle + 1 && w[1].drive_receive_ns > 0)
        .map(|w| {
            (
                w[0].cycle,
                w[1].drive_receive_ns.saturating_sub(w[0].publish_ns),
            )
        })
        .collect();
    let bucket = all.len().div_ceil(4_000).max(1);
    all.chunks(bucket)
        .filter_map(|c| c.iter().max_by_key(|p| p.1).copied())
        .collect()
}

/// Why each deadline miss happened, from the timestamps of the missed cycle k (a miss is a
/// cycle after which the plant went on without Drive(k)).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct MissCauses {
    /// The plant itself woke after the deadline (the machine's wake-up latency).
    pub plant_woke_late: u64,
    /// Drive(k) is not in the recording: the controller skipped cycle k (it saw a newer
    /// sensor first) or the recorder lost it.
    pub no_drive: u64,
    /// The controller published Drive(k) after the deadline.
    pub controller_late: u64,
    /// Drive(k) went out before the deadline but the plant did not see it in time (the
    /// plant was preempted while it waited).
    pub delivery_late: u64,
}

impl MissCauses {
    /// All misses classified.
    pub fn total(&self) -> u64 {
        self.plant_woke_late + self.no_drive + self.controller_late + self.delivery_late
    }
}

/// Classifies every miss; `deadline_ns` is the deadline after the scheduled wake-up. A miss
/// in cycle k shows in the next sensor message (no drive receive time), the plant's stop
/// message for the last cycle.
pub fn miss_causes(r: &Recording, deadline_ns: u64) -> MissCauses {
    let sensors: Vec<_> = r.sensors.iter().collect();
    let drive_at: std::collections::HashMap<u64, u64> = r
        .drives
        .iter()
        .filter(|d| d.flags & protocol::flags::STOP == 0)
        .map(|d| (d.cycle, d.publish_ns))
        .collect();
    let mut c = MissCauses::default();
    for w in sensors.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.cycle != a.cycle + 1 || b.drive_receive_ns > 0 || a.scheduled_ns == 0 {
            continue;
        }
        let deadline = a.scheduled_ns + deadline_ns;
        match drive_at.get(&a.cycle) {
            _ if a.publish_ns >= deadline => c.plant_woke_late += 1,
            None => c.no_drive += 1,
            Some(&p) if p >= deadline => c.controller_late += 1,
            Some(_) => c.delivery_late += 1,
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{Drive, Sensor};

    #[test]
    fn each_kind_of_miss_is_named() {
        let sensor = |cycle: u64, publish_ns: u64, drive_receive_ns: u64| Sensor {
            cycle,
            scheduled_ns: cycle * 100,
            wake_ns: publish_ns,
            publish_ns,
            drive_receive_ns,
            ..Sensor::default()
        };
        let drive = |cycle: u64, publish_ns: u64| Drive {
            cycle,
            publish_ns,
            ..Drive::default()
        };
        // Deadline 80 ns after each scheduled wake-up (cycle k at 100 k).
        let r = Recording {
            // A miss in cycle k shows as Sensor(k + 1) without a drive receive time.
            sensors: vec![
                sensor(1, 101, 0), // k 1: Drive(1) published at 190 (late)
                sensor(2, 285, 0), // k 2: the plant published at 285 (woke late)
                sensor(3, 305, 0), // k 3: no Drive(3)
                sensor(4, 405, 0), // k 4: Drive(4) at 410, not seen
                sensor(5, 505, 0), // k 5: received (Sensor(6) has it)
                sensor(6, 605, 560),
                sensor(7, 705, 0), // k 6: Drive(6) not in the recording
                // The plant's stop message: the last cycle (7) missed, Drive(7) late.
                Sensor {
                    flags: protocol::flags::STOP,
                    ..sensor(8, 800, 0)
                },
            ],
            drives: vec![
                drive(1, 190),
                drive(2, 290),
                drive(4, 410),
                drive(5, 510),
                drive(7, 790),
            ],
            ..Recording::default()
        };
        let c = miss_causes(&r, 80);
        assert_eq!(
            c,
            MissCauses {
                plant_woke_late: 1,
                no_drive: 2,
                controller_late: 2,
                delivery_late: 1,
            }
        );
        assert_eq!(c.total(), 6);
    }
}

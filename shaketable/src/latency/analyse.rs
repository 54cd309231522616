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

/// Deadline misses and the longest run of consecutive misses (HELD flags).
pub fn misses(r: &Recording) -> (u64, u64) {
    let mut total = 0;
    let (mut run, mut longest) = (0u64, 0u64);
    for s in r
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
    {
        total = total.max(s.deadline_misses);
        if s.flags & protocol::flags::HELD != 0 {
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    (total, longest)
}

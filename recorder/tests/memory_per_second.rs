//! What the writer keeps in memory as a recording grows: live heap bytes, counted by this
//! test binary's allocator, after each second of a 10 kHz run (10 000 /sensor and /drive
//! messages, then the once-a-second flush). The only growth allowed is MCAP's chunk index,
//! one entry per chunk (written into the summary by `finish`): a bound per second that keeps
//! a 30-minute run under 1 MiB.

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicI64, Ordering};

use protocol::{Drive, Sensor};
use shaketable_recorder::writer::{FLUSH_NS, RecordingWriter};

struct Counting;

static LIVE: AtomicI64 = AtomicI64::new(0);

// SAFETY: forwards to the system allocator and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same layout, same contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        // SAFETY: as for `realloc` itself.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

const RATE_HZ: u64 = 10_000;

#[test]
fn the_writer_keeps_one_small_index_entry_per_second_and_nothing_else() {
    let dir = std::env::temp_dir().join(format!("shaketable-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut w = RecordingWriter::create(&path, &BTreeMap::new()).unwrap();
    let period_ns = 1_000_000_000 / RATE_HZ;
    let mut live_after = Vec::new();
    let seconds = 40;
    for second in 0..seconds {
        for i in 0..RATE_HZ {
            let k = second * RATE_HZ + i;
            let t = k * period_ns;
            let x = k as f64 * 0.013;
            let s = Sensor {
                cycle: k,
                publish_ns: t,
                acceleration_m_s2: x.sin(),
                displacement_m: 1e-3 * x.cos(),
                velocity_m_s: 1e-2 * (0.7 * x).sin(),
                ..Sensor::default()
            };
            let d = Drive {
                cycle: k,
                publish_ns: t + 20_000,
                drive: 0.1 * x.sin(),
                reference_m_s2: x.cos(),
                ..Drive::default()
            };
            w.write(t, &s).unwrap();
            w.write(t + 20_000, &d).unwrap();
        }
        w.flush_if_due((second + 1) * FLUSH_NS).unwrap();
        live_after.push(LIVE.load(Ordering::Relaxed));
    }
    // After the first chunks (the encoder's buffers, the message index's peak), per second:
    let warm = 10;
    let growth = live_after[seconds as usize - 1] - live_after[warm - 1];
    let per_second = growth as f64 / (seconds as f64 - warm as f64);
    eprintln!(
        "RESULT recorder writer: live heap {} KiB after {warm} s, {} KiB after {seconds} s: {per_second:.0} B per second of recording ({:.2} MiB per 30 min)",
        live_after[warm - 1] / 1024,
        live_after[seconds as usize - 1] / 1024,
        per_second * 1800.0 / (1 << 20) as f64
    );
    assert!(
        per_second * 1800.0 < (1 << 20) as f64,
        "{per_second:.0} B per second: a 30-minute run would grow past 1 MiB"
    );
    assert!(
        per_second > 0.0,
        "the chunk index is the growth this measures"
    );
    w.finish("recorder", &BTreeMap::new()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let r = shaketable_recorder::reader::read(&bytes).unwrap();
    assert!(r.complete);
    assert_eq!(r.sensors.len() as u64, seconds * RATE_HZ);
    // One chunk per second (the flush ends each, never the size), after the first one that
    // holds the schemas and channels (the metadata record after them ends it).
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.chunk_indexes.len() as u64, seconds + 1);
    let _ = std::fs::remove_dir_all(&dir);
}

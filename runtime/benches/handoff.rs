//! One lockstep cycle's two hand-offs — Sensor(k) plant → controller, Drive(k) controller →
//! plant — as a ping-pong of two threads through shared atomics, with each wait strategy a
//! lockstep process can use. The baseline, measured in the same run, is the same ping-pong
//! spinning (the floor of a hand-off between two cores). A round trip is one cycle.
//! `park_fifo1` is lockstep's default (SCHED_FIFO 1, 50 µs of yields before the sleep); it
//! is skipped where the OS refuses the priority.
//!
//! `cargo bench -p shaketable-runtime --bench handoff`

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use protocol::services::Role;
use shaketable_runtime::doorbell::{Bell, Doorbells};
use shaketable_runtime::wait::Park;

#[derive(Clone, Copy)]
enum How {
    Spin,
    Yield,
    Park,
    /// `park` as lockstep runs it by default: SCHED_FIFO 1, a 50 µs yield bound.
    ParkFifo,
}

impl How {
    fn yield_ns(self) -> u64 {
        match self {
            How::ParkFifo => 50_000,
            _ => 500_000,
        }
    }

    /// Sets the calling thread's scheduling for this variant; false if the OS refused.
    fn setup(self) -> bool {
        if !matches!(self, How::ParkFifo) {
            return true;
        }
        let p = libc::sched_param { sched_priority: 1 };
        // SAFETY: plain syscall on the calling thread with a valid sched_param.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 }
    }

    fn reset(self) {
        let p = libc::sched_param { sched_priority: 0 };
        // SAFETY: as above.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
    }
}

/// One side: the mailbox it waits on (the last cycle posted to it).
struct Side {
    mailbox: AtomicU64,
}

fn wait_for(side: &Side, k: u64, how: How, park: &Park) {
    let ready = || side.mailbox.load(Ordering::Acquire) >= k;
    let mut since = 0;
    while !ready() {
        match how {
            How::Spin => core::hint::spin_loop(),
            How::Yield => std::thread::yield_now(),
            How::Park | How::ParkFifo => {
                let _ = park.pause(&mut since, None, || Ok::<_, ()>(ready().then_some(())));
            }
        }
    }
}

fn post(side: &Side, k: u64, bell: &Bell) {
    side.mailbox.store(k, Ordering::Release);
    bell.ring();
}

/// `iters` round trips, timed on the plant's side.
fn round_trips(iters: u64, how: How) -> Duration {
    let bells = Doorbells::open(&format!("bench-handoff-{}", std::process::id())).unwrap();
    bells.unlink();
    let plant = Arc::new(Side {
        mailbox: AtomicU64::new(0),
    });
    let controller = Arc::new(Side {
        mailbox: AtomicU64::new(0),
    });
    let (p, c, b) = (
        Arc::clone(&plant),
        Arc::clone(&controller),
        Arc::clone(&bells),
    );
    let pong = std::thread::spawn(move || {
        how.setup();
        let me = Park::new(b.bell(Role::Controller), 1, 0, how.yield_ns());
        let peer = b.bell(Role::Plant);
        for k in 1..=iters {
            wait_for(&c, k, how, &me);
            post(&p, k, &peer);
        }
    });
    how.setup();
    let me = Park::new(bells.bell(Role::Plant), 1, 0, how.yield_ns());
    let peer = bells.bell(Role::Controller);
    let t0 = Instant::now();
    for k in 1..=iters {
        post(&controller, k, &peer);
        wait_for(&plant, k, how, &me);
    }
    let dt = t0.elapsed();
    how.reset();
    pong.join().unwrap();
    dt
}

fn handoff(c: &mut Criterion) {
    for (name, how) in [
        ("baseline/spin_round_trip", How::Spin),
        ("lockstep/yield_round_trip", How::Yield),
        ("lockstep/park_round_trip", How::Park),
        ("lockstep/park_fifo1_round_trip", How::ParkFifo),
    ] {
        if !how.setup() {
            eprintln!("{name}: SCHED_FIFO refused here; skipped");
            continue;
        }
        how.reset();
        c.bench_function(name, |b| b.iter_custom(|iters| round_trips(iters, how)));
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3));
    targets = handoff
}
criterion_main!(benches);

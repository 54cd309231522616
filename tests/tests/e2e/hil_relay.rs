//! Loss, duplication and reordering on the link (#30), made by a relay the test puts between
//! the bridge and the far end (this kernel has no `netem`: `tc qdisc … netem` says
//! "Specified qdisc kind is unknown"). The relay forwards each datagram, or drops it, or
//! sends it twice, or holds it until the next one in its direction has gone (a reorder),
//! with the probabilities given, from a fixed seed. The default bucket and the default
//! real-time setup: 1 % loss and duplication are counted without a trip, 20 % loss trips
//! `io_link`, and a reordered Sensor is dropped and counted.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use runtime::Mode;
use runtime::config::LinkConfig;
use shaketable::config::RunConfig;
use shaketable_tests::link::{FarEnd, bridged, link_of, write};
use shaketable_tests::procs::*;

/// What the relay does to each datagram, per direction, as probabilities.
#[derive(Debug, Clone, Copy, Default)]
struct Impair {
    loss: f64,
    duplicate: f64,
    reorder: f64,
}

/// A relay on 127.0.0.1: the host sends to `addr`, the relay forwards to `far` and back.
struct Relay {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
}

impl Relay {
    fn start(far: SocketAddr, impair: Impair) -> Self {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let addr = s.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let halt = stop.clone();
        std::thread::spawn(move || {
            // Beside the far end and the bridge, at their priority: a relay at the normal
            // priority waits milliseconds for a core the loop's spinners hold, and the
            // far end then holds drives the link never lost; at theirs, the far end's
            // yields while it polls for a drive give the relay the core.
            let rt = runtime::ProcessConfig {
                cpu: Some(0),
                fifo_priority: runtime::PipelineConfig::default().plant.fifo_priority,
                mlockall: false,
                ..runtime::ProcessConfig::default()
            };
            let _ = runtime::rt::apply("relay", &rt, Mode::Realtime);
            let mut rng = 0x9E37_79B9_7F4A_7C15u64;
            let mut uniform = move || {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut host: Option<SocketAddr> = None;
            // A held datagram per direction (to the far end, to the host).
            let mut held: [Option<Vec<u8>>; 2] = [None, None];
            let mut buf = [0u8; 2048];
            while !halt.load(Ordering::Relaxed) {
                let Ok((n, from)) = s.recv_from(&mut buf) else {
                    continue;
                };
                let (dir, to) = if from == far {
                    match host {
                        Some(h) => (1, h),
                        None => continue,
                    }
                } else {
                    host = Some(from);
                    (0, far)
                };
                let d = &buf[..n];
                if uniform() < impair.loss {
                    continue;
                }
                if uniform() < impair.reorder && held[dir].is_none() {
                    held[dir] = Some(d.to_vec());
                    continue;
                }
                let _ = s.send_to(d, to);
                if let Some(h) = held[dir].take() {
                    let _ = s.send_to(&h, to);
                }
                if uniform() < impair.duplicate {
                    let _ = s.send_to(d, to);
                }
            }
        });
        Self { addr, stop }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// A 2 kHz real-time run of `duration_s` through a relay doing `impair`: exit code,
/// summary, the link's report.
fn through(
    name: &str,
    duration_s: f64,
    impair: Impair,
) -> (
    Option<i32>,
    shaketable::summary::Summary,
    plant_sim_process::link::LinkReport,
) {
    let dir = scratch(&format!("hil-relay-{name}"));
    let mut cfg = RunConfig {
        rate_hz: 2_000.0,
        duration_s,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Realtime;
    cfg.pipeline.record = false;
    let far = FarEnd::local(&write(&dir, "far", &cfg), None);
    let relay = Relay::start(far.addr, impair);
    let cfg = bridged(&cfg, relay.addr, LinkConfig::default());
    let (out, json) = run_to_end(&dir, name, &write(&dir, "run", &cfg), &[]);
    let s = summary(&json);
    let l = link_of(&s);
    eprintln!(
        "RESULT relay {impair:?}, 2 kHz {duration_s} s: exit {:?}, trip {:?}, {} cycles; {}",
        out.status.code(),
        s.trip,
        s.cycles,
        shaketable::summary::render_link(&l)
    );
    (out.status.code(), s, l)
}

#[test]
fn one_percent_loss_and_duplication_each_way_are_counted_without_a_trip() {
    let _machine = exclusive();
    let (code, s, l) = through(
        "loss1",
        5.0,
        Impair {
            loss: 0.01,
            duplicate: 0.01,
            ..Impair::default()
        },
    );
    assert_eq!(code, Some(0), "{s:?}");
    assert!(l.sensor.lost > 20 && l.sensor.duplicated > 20, "{l:?}");
    // A lost drive is a held one at the far end, which its next Sensor says.
    assert!(l.far_end_misses > 20, "{l:?}");
    assert!(l.bucket_peak < l.bucket_limit, "{l:?}");
}

#[test]
fn twenty_percent_loss_trips_io_link_on_the_bucket() {
    let _machine = exclusive();
    let (code, s, l) = through(
        "loss20",
        5.0,
        Impair {
            loss: 0.2,
            ..Impair::default()
        },
    );
    assert_eq!(code, Some(2));
    let t = s.trip.expect("a trip");
    assert_eq!(t.signal, "io_link");
    assert_eq!(l.trip_cause.as_deref(), Some("bucket"));
    assert!(t.value >= t.limit, "{t:?}");
    // Within the first tenth of the run: five bad cycles close together fill it.
    assert!(s.cycles < 1_000, "{} cycles", s.cycles);
}

#[test]
fn a_reordered_sensor_is_dropped_and_counted() {
    let _machine = exclusive();
    let (code, s, l) = through(
        "reorder",
        3.0,
        Impair {
            reorder: 0.002,
            ..Impair::default()
        },
    );
    assert_eq!(code, Some(0), "{s:?}");
    assert!(l.sensor.reordered > 0, "{l:?}");
    // The newer Sensor went first: the older one is seen as a jump (lost 1) and then
    // dropped; every reordered one was first counted as lost.
    assert!(l.sensor.lost >= l.sensor.reordered, "{l:?}");
}

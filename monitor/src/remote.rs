//! The host–target split over Zenoh: the key space, the sessions, and the target's gateway.
//!
//! Keys (run id as in every iceoryx2 service name):
//!
//! | key | what | who |
//! |---|---|---|
//! | `shaketable/<run>/<topic>` | one CDR body per message, the recording's bytes (`sensor`, `drive`, `notch`, `excitation`, `status`, `truth`, `events`) | gateway puts |
//! | `shaketable/<run>/metadata` | the recording's `shaketable` metadata, JSON | gateway answers |
//! | `shaketable/<run>/end` | what the gateway sent and lost, JSON, once the run is over | gateway puts |
//! | `shaketable/<run>/summary` | the run's summary, JSON | gateway puts |
//! | `shaketable/<run>/stop` | trip the run (`remote_stop`); the answer names the trip's cycle | gateway answers |
//! | `shaketable/<run>/heartbeat` | `{"watchdog_ms": W}`: trip (`host_watchdog`) when silent for W | host puts |
//! | `shaketable/<run>/progress` | `{"next_cycle": K}`: the remote recorder has every cycle below K (paces a lockstep run) | host puts |
//! | `shaketable/<run>/gateway` | liveliness: the run is up | gateway token |
//! | `shaketable-host/recorder/<id>` | liveliness: a remote recorder is listening | host token |

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use protocol::services::Topic;
use recorder::writer::topic_index;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;

/// The topics that cross the link (every recorded topic the target publishes).
pub const FORWARDED: [Topic; 7] = [
    Topic::Sensor,
    Topic::Drive,
    Topic::Notch,
    Topic::Excitation,
    Topic::Status,
    Topic::Truth,
    Topic::Events,
];

/// `shaketable/<run>/<leaf>`.
pub fn key(run_id: &str, leaf: &str) -> String {
    format!("shaketable/{run_id}/{leaf}")
}

/// The liveliness key of remote recorders.
pub const RECORDER_TOKENS: &str = "shaketable-host/recorder/*";

/// The run id and the topic of a data key, if it is one.
pub fn parse_key(key: &str) -> Option<(&str, Option<Topic>, &str)> {
    let rest = key.strip_prefix("shaketable/")?;
    let (run, leaf) = rest.split_once('/')?;
    let topic = FORWARDED.into_iter().find(|t| t.as_str() == leaf);
    Some((run, topic, leaf))
}

/// What went wrong on the Zenoh side.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// The endpoint is not a Zenoh locator.
    #[error("{what} {endpoint:?}: {source}")]
    Endpoint {
        /// The flag that gave it.
        what: &'static str,
        /// The endpoint.
        endpoint: String,
        /// Why.
        source: zenoh::Error,
    },
    /// The session could not open (the port is taken, …).
    #[error("Zenoh session on {endpoint}: {source}")]
    Open {
        /// The endpoint.
        endpoint: String,
        /// Why.
        source: zenoh::Error,
    },
    /// A declaration failed.
    #[error("Zenoh {what}: {source}")]
    Declare {
        /// What was declared.
        what: String,
        /// Why.
        source: zenoh::Error,
    },
}

fn declare<T>(what: impl Into<String>, r: zenoh::Result<T>) -> Result<T, RemoteError> {
    r.map_err(|source| RemoteError::Declare {
        what: what.into(),
        source,
    })
}

/// A session that listens on `endpoint` (the target) or connects to it (the host,
/// retrying until the target is there). No multicast scouting: the link is the endpoint.
pub fn open(endpoint: &str, listen: bool) -> Result<zenoh::Session, RemoteError> {
    let what = if listen {
        "--zenoh-listen"
    } else {
        "--connect"
    };
    let bad = |source| RemoteError::Endpoint {
        what,
        endpoint: endpoint.to_owned(),
        source,
    };
    let mut c = zenoh::Config::default();
    let quoted = serde_json::to_string(&[endpoint]).unwrap_or_default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v);
    set(&mut c, "mode", "\"peer\"").map_err(bad)?;
    set(&mut c, "scouting/multicast/enabled", "false").map_err(bad)?;
    if listen {
        set(&mut c, "listen/endpoints", &quoted).map_err(bad)?;
    } else {
        set(&mut c, "listen/endpoints", "[]").map_err(bad)?;
        set(&mut c, "connect/endpoints", &quoted).map_err(bad)?;
        set(&mut c, "connect/exit_on_failure", "false").map_err(bad)?;
        let retry = "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}";
        set(&mut c, "connect/retry", retry).map_err(bad)?;
    }
    zenoh::open(c).wait().map_err(|source| RemoteError::Open {
        endpoint: endpoint.to_owned(),
        source,
    })
}

/// A host session to `endpoint`, once the target is there: at most `timeout` (none: until
/// a stop request). Zenoh's open blocks until the first connection; it runs on a thread of
/// its own so that Ctrl-C still ends the wait.
pub fn connect(endpoint: &str, timeout: Option<Duration>) -> anyhow::Result<zenoh::Session> {
    let (tx, rx) = std::sync::mpsc::channel();
    let e = endpoint.to_owned();
    std::thread::spawn(move || {
        let _ = tx.send(open(&e, false));
    });
    let t0 = Instant::now();
    loop {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(session) => return Ok(session?),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                anyhow::bail!("the Zenoh session to {endpoint} did not open")
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
        }
        anyhow::ensure!(
            !runtime::stop::requested(),
            "stopped while waiting for {endpoint}"
        );
        if let Some(t) = timeout {
            anyhow::ensure!(
                t0.elapsed() < t,
                "no target answered on {endpoint} within {t:?}"
            );
        }
    }
}

/// Waits until the session has a peer (the other side of the link), at most `timeout`.
pub fn wait_for_peer(session: &zenoh::Session, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if session.info().peers_zid().wait().next().is_some() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// The target's gateway: every forwarded topic to Zenoh, the metadata and the stop on
/// request, the host's heartbeat watched.
pub struct Gateway {
    session: zenoh::Session,
    run_id: String,
    publishers: Vec<Publisher<'static>>,
    metadata_json: String,
    metadata: Queryable<FifoChannelHandler<Query>>,
    stop: Queryable<FifoChannelHandler<Query>>,
    heartbeat: Subscriber<FifoChannelHandler<Sample>>,
    progress: Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
    /// The host's heartbeat: last seen (monitor clock) and its watchdog, ms.
    watchdog: Option<(Instant, f64)>,
    /// Messages handed to Zenoh per forwarded topic (in [`Topic::RECORDED`] order).
    pub sent: [u64; Topic::RECORDED.len()],
    /// Puts Zenoh refused.
    pub failed: u64,
}

impl std::fmt::Debug for Gateway {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gateway")
            .field("run_id", &self.run_id)
            .field("sent", &self.sent)
            .finish()
    }
}

impl Gateway {
    /// Listens on `endpoint` for run `run_id` whose recording metadata is `metadata`.
    /// `complete`: every message is delivered, the gateway waits for the link (lockstep, a
    /// run paced by its remote recorder); else a full link drops (the host counts the gap).
    pub fn open(
        endpoint: &str,
        run_id: &str,
        metadata: &BTreeMap<String, String>,
        complete: bool,
    ) -> Result<Self, RemoteError> {
        let session = open(endpoint, true)?;
        let mut publishers = Vec::new();
        for t in Topic::RECORDED {
            let k = key(run_id, t.as_str());
            // In real time streams drop (the host counts the gap) rather than stall the
            // gateway; a full link never reaches the loop anyway (the gateway reads
            // iceoryx2, which drops).
            let cc = if complete {
                CongestionControl::Block
            } else {
                CongestionControl::Drop
            };
            let p = session
                .declare_publisher(k.clone())
                .congestion_control(cc)
                .wait();
            publishers.push(declare(k, p)?);
        }
        let q = |leaf: &str| {
            let k = key(run_id, leaf);
            declare(k.clone(), session.declare_queryable(k).wait())
        };
        let (metadata_q, stop) = (q("metadata")?, q("stop")?);
        let hb = key(run_id, "heartbeat");
        let heartbeat = declare(hb.clone(), session.declare_subscriber(hb).wait())?;
        let pk = key(run_id, "progress");
        let progress = declare(pk.clone(), session.declare_subscriber(pk).wait())?;
        let tk = key(run_id, "gateway");
        let token = declare(tk.clone(), session.liveliness().declare_token(tk).wait())?;
        Ok(Self {
            run_id: run_id.to_owned(),
            publishers,
            metadata_json: serde_json::to_string(metadata).unwrap_or_default(),
            metadata: metadata_q,
            stop,
            heartbeat,
            progress,
            _token: token,
            watchdog: None,
            sent: [0; Topic::RECORDED.len()],
            failed: 0,
            session,
        })
    }

    /// Whether a remote recorder is connected (its liveliness token is seen).
    pub fn recorder_connected(&self) -> bool {
        self.session
            .liveliness()
            .get(RECORDER_TOKENS)
            .timeout(Duration::from_millis(200))
            .wait()
            .is_ok_and(|replies| replies.recv().is_ok())
    }

    /// Forwards one CDR body of `topic`.
    #[inline]
    pub fn put(&mut self, topic: Topic, body: &[u8]) {
        let i = topic_index(topic);
        match self.publishers[i].put(body.to_vec()).wait() {
            Ok(()) => self.sent[i] += 1,
            Err(_) => self.failed += 1,
        }
    }

    /// Answers what was asked (metadata) and returns the stop requests to act on; reads the
    /// host's heartbeats.
    pub fn poll(&mut self) -> Vec<Query> {
        while let Ok(Some(q)) = self.metadata.try_recv() {
            let _ = q
                .reply(q.key_expr().clone(), self.metadata_json.clone())
                .wait();
        }
        while let Ok(Some(s)) = self.heartbeat.try_recv() {
            let ms = s
                .payload()
                .try_to_string()
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .and_then(|v| v.get("watchdog_ms").and_then(|w| w.as_f64()));
            if let Some(ms) = ms.filter(|m| m.is_finite() && *m > 0.0) {
                self.watchdog = Some((Instant::now(), ms));
            }
        }
        let mut stops = Vec::new();
        while let Ok(Some(q)) = self.stop.try_recv() {
            stops.push(q);
        }
        stops
    }

    /// The remote recorder's latest progress (its next cycle), if any came since.
    pub fn progress(&self) -> Option<u64> {
        let mut latest = None;
        while let Ok(Some(s)) = self.progress.try_recv() {
            let next = s
                .payload()
                .try_to_string()
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .and_then(|v| v.get("next_cycle").and_then(|n| n.as_u64()));
            latest = latest.max(next);
        }
        latest
    }

    /// The heartbeat's silence and the watchdog, ms, once the host that asked for a
    /// watchdog has been silent longer than it.
    pub fn watchdog_expired(&self) -> Option<(f64, f64)> {
        let (last, limit_ms) = self.watchdog?;
        let silence_ms = last.elapsed().as_secs_f64() * 1e3;
        (silence_ms > limit_ms).then_some((silence_ms, limit_ms))
    }

    /// Puts `json` under `shaketable/<run>/<leaf>` (reliably: blocks until queued).
    pub fn put_json(&self, leaf: &str, json: &str) {
        let _ = self
            .session
            .put(key(&self.run_id, leaf), json.to_owned())
            .congestion_control(CongestionControl::Block)
            .wait();
    }

    /// Answers a stop request with `json`.
    pub fn answer(q: &Query, json: &str) {
        let _ = q.reply(q.key_expr().clone(), json.to_owned()).wait();
    }

    /// Closes the session (what is queued is sent first).
    pub fn close(self) {
        let _ = self.session.close().wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_host_session_opens_before_its_target_and_finds_it_when_it_comes() {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .unwrap();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let gone = connect(&endpoint, Some(Duration::from_millis(300))).err();
        assert!(gone.is_some_and(|e| e.to_string().contains("within")));
        let e = endpoint.clone();
        let host = std::thread::spawn(move || connect(&e, Some(Duration::from_secs(10))));
        std::thread::sleep(Duration::from_millis(300));
        let target = open(&endpoint, true).unwrap();
        let host = host.join().unwrap().unwrap();
        assert!(wait_for_peer(&host, Duration::from_secs(5)));
        drop(target);
        let bad = open("nonsense", true)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            bad.contains("--zenoh-listen") && bad.contains("nonsense"),
            "{bad}"
        );
    }

    #[test]
    fn keys_name_the_run_and_the_topic() {
        assert_eq!(key("r1", "sensor"), "shaketable/r1/sensor");
        assert_eq!(
            parse_key("shaketable/r1/drive"),
            Some(("r1", Some(Topic::Drive), "drive"))
        );
        assert_eq!(parse_key("shaketable/r1/end"), Some(("r1", None, "end")));
        assert_eq!(parse_key("other/r1/drive"), None);
        for t in FORWARDED {
            assert!(Topic::RECORDED.contains(&t));
        }
    }
}

//! The live view: a Foxglove WebSocket server (the `foxglove` crate's) carrying the
//! recording's channels with the recording's schemas (ros2msg, CDR bodies), so that the
//! Foxglove app decodes a running bench as it decodes its recording, and one layout serves
//! both. Each topic is decimated to its configured rate; a client that is slow loses its
//! oldest messages in the server's backlog (the crate's policy), never the caller's time:
//! [`Live::log`] does not block.

use std::sync::Arc;

use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use protocol::services::Topic;
use recorder::schema::schema;
use recorder::writer::{channel_name, topic_index};

use crate::config::{MonitorConfig, TopicRates};

/// Messages each client may have queued before its oldest are dropped.
const BACKLOG: usize = 8192;

/// Why the live view did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not `HOST:PORT`.
    #[error("{0}")]
    Address(String),
    /// The server could not bind or start.
    #[error("Foxglove WebSocket server on {addr}: {source}")]
    Start {
        /// Where it was to listen.
        addr: String,
        /// Why it did not.
        source: foxglove::FoxgloveError,
    },
    /// A channel could not be made.
    #[error("Foxglove channel {topic}: {source}")]
    Channel {
        /// The channel's topic.
        topic: String,
        /// Why.
        source: foxglove::FoxgloveError,
    },
}

/// Keeps one message per period of a topic's rate (0 Hz: every message).
#[derive(Debug, Clone, Copy)]
pub struct Decimator {
    period_ns: u64,
    next_ns: u64,
}

impl Decimator {
    /// A decimator to `rate_hz` (0: keep every message).
    pub fn new(rate_hz: f64) -> Self {
        let period_ns = if rate_hz > 0.0 {
            (1e9 / rate_hz).round() as u64
        } else {
            0
        };
        Self {
            period_ns,
            next_ns: 0,
        }
    }

    /// Whether the message stamped `t_ns` is kept. Kept messages are one period apart on
    /// average; a late stamp does not make a burst (the next slot starts from it).
    #[inline]
    pub fn keep(&mut self, t_ns: u64) -> bool {
        if self.period_ns == 0 {
            return true;
        }
        if t_ns < self.next_ns {
            return false;
        }
        let next = self.next_ns + self.period_ns;
        self.next_ns = if next > t_ns {
            next
        } else {
            t_ns + self.period_ns
        };
        true
    }
}

/// What the live view sent, per recorded topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LiveCounts {
    /// Messages logged to the server (every client gets them, unless it is slow).
    pub logged: [u64; Topic::RECORDED.len()],
    /// Messages left out by the rate limit.
    pub decimated: [u64; Topic::RECORDED.len()],
}

/// The running live view.
pub struct Live {
    _ctx: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    channels: Vec<Arc<RawChannel>>,
    summary: Arc<RawChannel>,
    decimators: [Decimator; Topic::RECORDED.len()],
    /// What was sent.
    pub counts: LiveCounts,
    port: u16,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("port", &self.port)
            .field("counts", &self.counts)
            .finish()
    }
}

impl Live {
    /// Starts the server on `addr` (`HOST:PORT`, port 0: any free port) named `name`, with a
    /// channel per recorded topic and `/summary` (JSON).
    pub fn start(addr: &str, name: &str, rates: &TopicRates) -> Result<Self, LiveError> {
        let (host, port) = MonitorConfig::foxglove_bind(addr).map_err(LiveError::Address)?;
        let ctx = Context::new();
        let mut channels = Vec::new();
        for t in Topic::RECORDED {
            let (schema_name, text) = schema(t);
            let topic = channel_name(t);
            let ch = ctx
                .channel_builder(topic.clone())
                .message_encoding("cdr")
                .schema(Schema::new(schema_name, "ros2msg", text.into_bytes()))
                .build_raw()
                .map_err(|source| LiveError::Channel { topic, source })?;
            channels.push(ch);
        }
        let summary = ctx
            .channel_builder("/summary")
            .message_encoding("json")
            .schema(Schema::new(
                "shaketable.Summary",
                "jsonschema",
                br#"{"type":"object"}"#.to_vec(),
            ))
            .build_raw()
            .map_err(|source| LiveError::Channel {
                topic: "/summary".into(),
                source,
            })?;
        let server = WebSocketServer::new()
            .name(name)
            .bind(host, port)
            .context(&ctx)
            .message_backlog_size(BACKLOG)
            .start_blocking()
            .map_err(|source| LiveError::Start {
                addr: addr.to_owned(),
                source,
            })?;
        let port = server.port();
        Ok(Self {
            _ctx: ctx,
            server: Some(server),
            channels,
            summary,
            decimators: Topic::RECORDED.map(|t| Decimator::new(rates.of(t))),
            counts: LiveCounts::default(),
            port,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// Logs the CDR `body` of `topic` stamped `t_ns` (the recording's log time), unless the
    /// topic's rate leaves it out. Never blocks.
    pub fn log(&mut self, topic: Topic, t_ns: u64, body: &[u8]) {
        let i = topic_index(topic);
        if !self.decimators[i].keep(t_ns) {
            self.counts.decimated[i] += 1;
            return;
        }
        self.counts.logged[i] += 1;
        self.channels[i].log_with_meta(
            body,
            PartialMetadata {
                log_time: Some(t_ns),
            },
        );
    }

    /// Logs the run's summary (JSON text) on `/summary`.
    pub fn summary(&self, json: &str, t_ns: u64) {
        self.summary.log_with_meta(
            json.as_bytes(),
            PartialMetadata {
                log_time: Some(t_ns),
            },
        );
    }

    /// Stops the server (clients are disconnected).
    pub fn stop(mut self) {
        if let Some(s) = self.server.take() {
            let _ = s.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_10_khz_stream_decimated_to_1_khz_keeps_one_in_ten() {
        let mut d = Decimator::new(1000.0);
        let kept = (0..10_000u64)
            .filter(|k| d.keep(k * 100_000 + (k % 7) * 3_000))
            .count();
        assert_eq!(kept, 1000);
        let mut every = Decimator::new(0.0);
        assert!((0..10).all(|k| every.keep(k)));
        // A stall: the stream resumes at the rate, not with a burst.
        let mut d = Decimator::new(1000.0);
        assert!(d.keep(0));
        assert!(d.keep(50_000_000));
        assert!(!d.keep(50_500_000));
        assert!(d.keep(51_000_000));
    }
}

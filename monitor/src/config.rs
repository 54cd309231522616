//! The `[monitor]` table: what the monitor serves and how often.

use protocol::services::Topic;
use serde::{Deserialize, Serialize};

/// Foxglove's own default port, where the app looks first.
pub const FOXGLOVE_DEFAULT: &str = "127.0.0.1:8765";

/// What the monitor process serves (set by `shaketable run --foxglove` / `--zenoh-listen`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorConfig {
    /// Serve the Foxglove WebSocket protocol here (`HOST:PORT`); none: no live view.
    pub foxglove: Option<String>,
    /// Forward every off-loop topic to Zenoh, listening here (`tcp/0.0.0.0:7447`); none: no
    /// gateway.
    pub zenoh_listen: Option<String>,
    /// Draw the live line on the launcher's terminal (`shaketable run` sets it when its
    /// standard error is a terminal).
    pub console: bool,
    /// Hold cycle 0 until a remote recorder (`shaketable record --connect`) is connected
    /// (it must come within `pipeline.connect_timeout_s`).
    pub wait_remote_recorder: bool,
    /// Messages per second per topic to the Foxglove clients; 0: every message.
    pub foxglove_rate_hz: TopicRates,
    /// After the run, the summary is awaited this long, then served this long, s.
    pub linger_s: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            foxglove: None,
            zenoh_listen: None,
            console: false,
            wait_remote_recorder: false,
            foxglove_rate_hz: TopicRates::default(),
            linger_s: 2.0,
        }
    }
}

/// A rate per recorded topic, Hz (0: every message).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopicRates {
    /// `/sensor` (10 kHz in the default bench).
    pub sensor: f64,
    /// `/drive`.
    pub drive: f64,
    /// `/notch` (a few per second).
    pub notch: f64,
    /// `/excitation`.
    pub excitation: f64,
    /// `/status` (100 Hz).
    pub status: f64,
    /// `/truth` (10 Hz).
    pub truth: f64,
    /// `/events`.
    pub events: f64,
}

impl Default for TopicRates {
    fn default() -> Self {
        Self {
            sensor: 1000.0,
            drive: 1000.0,
            notch: 0.0,
            excitation: 0.0,
            status: 0.0,
            truth: 0.0,
            events: 0.0,
        }
    }
}

impl TopicRates {
    /// The rate of `topic`, Hz (0: every message; a topic not listed: every message).
    pub fn of(&self, topic: Topic) -> f64 {
        match topic {
            Topic::Sensor => self.sensor,
            Topic::Drive => self.drive,
            Topic::Notch => self.notch,
            Topic::Excitation => self.excitation,
            Topic::Status => self.status,
            Topic::Truth => self.truth,
            Topic::Events => self.events,
            Topic::Recorder | Topic::Tap | Topic::Operator => 0.0,
        }
    }
}

impl MonitorConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), protocol::field::OutOfRange> {
        use protocol::field::require;
        for t in Topic::RECORDED {
            let r = self.foxglove_rate_hz.of(t);
            let key = format!("monitor.foxglove_rate_hz.{}", t.as_str());
            require(&key, r, r.is_finite() && r >= 0.0, "finite and >= 0")?;
        }
        let l = self.linger_s;
        require("monitor.linger_s", l, l.is_finite() && l >= 0.0, ">= 0")?;
        Ok(())
    }

    /// Before a run starts: the addresses parse and can be bound now (a port in use is
    /// named here, not as a monitor that dies while the plant waits for it).
    pub fn preflight(&self) -> Result<(), String> {
        let bind = |what: &str, addr: &str| {
            std::net::TcpListener::bind(addr)
                .map(drop)
                .map_err(|e| format!("{what} {addr}: cannot listen there: {e}"))
        };
        if let Some(addr) = &self.foxglove {
            let (host, port) = Self::foxglove_bind(addr)?;
            bind("--foxglove", &format!("{host}:{port}"))?;
        }
        if let Some(e) = &self.zenoh_listen
            && let Some(addr) = e.strip_prefix("tcp/")
        {
            bind("--zenoh-listen", addr.split('#').next().unwrap_or(addr))?;
        }
        Ok(())
    }

    /// `HOST:PORT` of the live view, split (a bare port binds 127.0.0.1).
    pub fn foxglove_bind(addr: &str) -> Result<(String, u16), String> {
        let (host, port) = match addr.rsplit_once(':') {
            Some((h, p)) => (h.trim_matches(['[', ']']).to_owned(), p),
            None => ("127.0.0.1".to_owned(), addr),
        };
        let port = port.parse::<u16>().map_err(|_| {
            format!("--foxglove {addr:?}: expected HOST:PORT (e.g. {FOXGLOVE_DEFAULT})")
        })?;
        Ok((host, port))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_split_and_bad_ones_are_named() {
        assert_eq!(
            MonitorConfig::foxglove_bind("0.0.0.0:9000"),
            Ok(("0.0.0.0".into(), 9000))
        );
        assert_eq!(
            MonitorConfig::foxglove_bind("8766"),
            Ok(("127.0.0.1".into(), 8766))
        );
        let e = MonitorConfig::foxglove_bind("host:port").unwrap_err();
        assert!(e.contains("--foxglove"), "{e}");
    }

    #[test]
    fn a_port_in_use_is_named_before_the_run() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = taken.local_addr().unwrap().port();
        let c = MonitorConfig {
            foxglove: Some(format!("127.0.0.1:{port}")),
            ..MonitorConfig::default()
        };
        let e = c.preflight().unwrap_err();
        assert!(
            e.contains("--foxglove") && e.contains(&port.to_string()),
            "{e}"
        );
        let z = MonitorConfig {
            zenoh_listen: Some(format!("tcp/127.0.0.1:{port}")),
            ..MonitorConfig::default()
        };
        assert!(z.preflight().unwrap_err().contains("--zenoh-listen"));
        drop(taken);
        assert_eq!(c.preflight(), Ok(()));
    }

    #[test]
    fn a_negative_rate_names_its_key() {
        let mut c = MonitorConfig::default();
        c.foxglove_rate_hz.status = -1.0;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "monitor.foxglove_rate_hz.status");
        let parsed: MonitorConfig = toml::from_str("[foxglove_rate_hz]\nsensor = 100.0\n").unwrap();
        assert_eq!(parsed.foxglove_rate_hz.sensor, 100.0);
        assert_eq!(parsed.foxglove_rate_hz.drive, 1000.0);
    }
}

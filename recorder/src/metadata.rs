//! The recording's `shaketable` metadata record: what a reader needs to know what ran.

use std::collections::BTreeMap;

/// What ran: the run's identity and the versions that made it.
#[derive(Debug, Clone, Copy)]
pub struct RunIdentity<'a> {
    /// The run's configuration, as the processes read it (TOML).
    pub config: &'a str,
    /// The run id.
    pub run_id: &'a str,
    /// `realtime` or `lockstep`.
    pub mode: &'a str,
    /// The workspace's crates and their versions (`runtime::CRATES`).
    pub crates: &'a str,
}

/// The metadata record's entries: `config`, `protocol_version`, `shaketable_version`,
/// `crates`, `run_id`, `mode`. The local recorder and the remote one (the monitor's
/// gateway on a host) write the same.
pub fn metadata(run: RunIdentity<'_>) -> BTreeMap<String, String> {
    [
        ("config", run.config.to_owned()),
        ("protocol_version", protocol::PROTOCOL_VERSION.to_string()),
        ("shaketable_version", env!("CARGO_PKG_VERSION").to_owned()),
        ("crates", run.crates.to_owned()),
        ("run_id", run.run_id.to_owned()),
        ("mode", run.mode.to_owned()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_a_reader_expects_is_there() {
        let m = metadata(RunIdentity {
            config: "rate_hz = 1000.0\n",
            run_id: "r1",
            mode: "lockstep",
            crates: "x 0.1",
        });
        let keys: Vec<&str> = m.keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "config",
                "crates",
                "mode",
                "protocol_version",
                "run_id",
                "shaketable_version"
            ]
        );
        assert_eq!(m["config"], "rate_hz = 1000.0\n");
        assert_eq!(
            m["protocol_version"],
            protocol::PROTOCOL_VERSION.to_string()
        );
    }
}

//! A real Foxglove WebSocket client for the tests: `tests/node/foxglove_client.mjs` with
//! the official `@foxglove/ws-protocol` client and ROS 2 CDR reader, pinned by
//! `tests/node/package-lock.json` and installed from npm on first use (`npm ci` into
//! `target/node-client`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::provision::{provisioned, step};

fn source(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("node")
        .join(name)
}

/// The client's directory (its script next to its `node_modules`).
pub fn client_dir() -> PathBuf {
    let files = ["package.json", "package-lock.json", "foxglove_client.mjs"];
    let want: String = files
        .iter()
        .map(|f| std::fs::read_to_string(source(f)).expect("tests/node file"))
        .collect();
    provisioned("node-client", &want, |dir| {
        for f in files {
            std::fs::copy(source(f), dir.join(f)).expect("copy tests/node file");
        }
        step(
            Command::new("npm")
                .args(["ci", "--no-audit", "--no-fund", "--loglevel=error"])
                .current_dir(dir),
        );
    })
}

/// Runs the client against `url` for at most `seconds`, subscribed to `topics`; its JSON.
pub fn foxglove_client(url: &str, seconds: f64, topics: &[&str]) -> (serde_json::Value, Output) {
    let dir = client_dir();
    let out = Command::new("node")
        .arg(dir.join("foxglove_client.mjs"))
        .arg(url)
        .arg(seconds.to_string())
        .args(topics)
        .output()
        .expect("node");
    let text = String::from_utf8_lossy(&out.stdout);
    let json = text
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!(
                "the Foxglove client printed no JSON:\n{text}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    (json, out)
}

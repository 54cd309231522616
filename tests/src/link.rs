//! The hardware-in-the-loop link's test side: a far end started and read, a run's
//! configuration with the bridge in the plant's role, the link's figures from a summary.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

use runtime::Mode;
use runtime::config::{LinkConfig, PlantProgram};
use shaketable::config::RunConfig;

use crate::procs::bin;

/// A far end (`plant-sim --link udp:IP:0 --config FILE`): its address, and each run's JSON
/// line as it prints them. Killed on drop.
#[derive(Debug)]
pub struct FarEnd {
    /// The process.
    pub child: Child,
    /// Where it listens.
    pub addr: SocketAddr,
    runs: Receiver<serde_json::Value>,
}

impl FarEnd {
    /// `cmd` (plant-sim, perhaps inside a namespace) with `--link udp:IP:0 --config …`.
    pub fn start(cmd: Command, ip: &str, config: &Path, mode: Option<Mode>) -> Self {
        let mut cmd = cmd;
        cmd.arg("--link")
            .arg(format!("udp:{ip}:0"))
            .arg("--config")
            .arg(config)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        if let Some(m) = mode {
            cmd.args(["--mode", m.as_str()]);
        }
        let mut child = cmd.spawn().expect("start plant-sim --link");
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let first = lines.next().expect("the far end printed nothing").unwrap();
        let addr = first
            .strip_prefix("listening udp:")
            .unwrap_or_else(|| panic!("first line {first:?}"))
            .parse()
            .unwrap();
        let (tx, runs) = channel();
        std::thread::spawn(move || {
            for l in lines.map_while(Result::ok) {
                if let Ok(v) = serde_json::from_str(&l) {
                    let _ = tx.send(v);
                }
            }
        });
        Self { child, addr, runs }
    }

    /// plant-sim on loopback.
    pub fn local(config: &Path, mode: Option<Mode>) -> Self {
        Self::start(Command::new(bin("plant-sim")), "127.0.0.1", config, mode)
    }

    /// The next run's report (panics after `timeout_s`).
    pub fn next_run(&self, timeout_s: u64) -> serde_json::Value {
        self.runs
            .recv_timeout(Duration::from_secs(timeout_s))
            .expect("the far end reported no run")
    }
}

impl Drop for FarEnd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `cfg` with the bridge in the plant's role, its peer `far`.
pub fn bridged(cfg: &RunConfig, far: SocketAddr, link: LinkConfig) -> RunConfig {
    let mut c = cfg.clone();
    c.pipeline.plant.program = Some(PlantProgram::Bridge);
    c.pipeline.plant.link = Some(LinkConfig {
        peer: Some(far),
        ..link
    });
    c
}

/// `cfg` written to `dir/NAME.toml`.
pub fn write(dir: &Path, name: &str, cfg: &RunConfig) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, cfg.to_toml()).unwrap();
    p
}

/// The link's report in a summary.
pub fn link_of(s: &shaketable::summary::Summary) -> plant_sim_process::link::LinkReport {
    s.pipeline
        .as_ref()
        .and_then(|p| p.link.clone())
        .expect("the summary has the link's counters")
}

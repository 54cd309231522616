//! Starting the real binaries: where they are, run configs in temp files, runs with
//! generous timeouts, and finding a run's children by their command line.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use shaketable::config::RunConfig;
use shaketable::summary::Summary;

/// The directory of the workspace's binaries (`target/release` beside `deps/`). Under
/// cargo, the binaries are brought up to date once per test binary first, with the README's
/// own test command (`cargo test --workspace --release --no-run`: the same feature
/// resolution, so after that command it is a no-op — `cargo build -p shaketable --bins`
/// resolved features differently and rebuilt iceoryx2 and the rest of the stack on every
/// run), so `cargo test -p shaketable-tests` never runs stale ones.
pub fn bin_dir() -> PathBuf {
    static BUILT: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().expect("deps").parent().expect("target dir");
    BUILT.get_or_init(|| {
        if let Ok(cargo) = std::env::var("CARGO") {
            let status = Command::new(cargo)
                .args(["test", "--workspace", "--release", "--no-run"])
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .status()
                .expect("run cargo build");
            assert!(status.success(), "cargo build of the binaries failed");
        }
    });
    for b in [
        "shaketable",
        "plant-sim",
        "controller",
        "detector",
        "recorder",
        "monitor",
    ] {
        assert!(
            dir.join(b).exists(),
            "{b} is not built in {}: run `cargo test --workspace --release`",
            dir.display()
        );
    }
    dir.to_path_buf()
}

/// A binary of the workspace.
pub fn bin(name: &str) -> PathBuf {
    bin_dir().join(name)
}

/// A fresh directory for one test's files.
pub fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shaketable-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A run id unique to this test process and `test`.
pub fn run_id(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// Writes `cfg` to `dir/config.toml`.
pub fn write_config(dir: &Path, cfg: &RunConfig) -> PathBuf {
    let p = dir.join("config.toml");
    std::fs::write(&p, cfg.to_toml()).expect("write config");
    p
}

/// No pinning, no SCHED_FIFO and no busy waits: tests share two cores with each other; and
/// a drive stream may stall for up to 2 000 cycles (1 s at 2 kHz) on a loaded machine before
/// the plant trips `drive_stale`.
pub fn polite(cfg: &mut RunConfig) {
    cfg.pipeline.max_consecutive_misses = cfg.pipeline.max_consecutive_misses.max(2_000);
    // Under the suite's load held drives ring the mode past the overshoot interlock's
    // 1.25 x; the tests that take this are about something else.
    cfg.safety.overshoot_margin = 0.0;
    for p in [
        &mut cfg.pipeline.plant,
        &mut cfg.pipeline.controller,
        &mut cfg.pipeline.detector,
        &mut cfg.pipeline.recorder,
        &mut cfg.pipeline.monitor,
    ] {
        p.cpu = None;
        p.fifo_priority = 0;
        p.lockstep_fifo_priority = 0;
        p.mlockall = false;
        p.wait = runtime::WaitStrategy::Event;
    }
}

/// `shaketable run --config CONFIG --run-id <fresh id for NAME> --summary-json DIR/NAME.json
/// EXTRA…` to its end (timeout 600 s); the summary's path beside the output.
pub fn run_to_end(dir: &Path, name: &str, config: &Path, extra: &[&str]) -> (Output, PathBuf) {
    let json = dir.join(format!("{name}.json"));
    let id = run_id(name);
    let mut args = vec![
        "run",
        "--config",
        config.to_str().unwrap(),
        "--run-id",
        &id,
        "--summary-json",
        json.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    (shaketable(&args, 600), json)
}

/// Starts `shaketable run --config CONFIG --run-id ID EXTRA…` in the background, stdout and
/// stderr piped (collect them with [`wait_output`]).
pub fn spawn_run(config: &Path, id: &str, extra: &[&str]) -> Child {
    Command::new(bin("shaketable"))
        .args(["run", "--config", config.to_str().unwrap(), "--run-id", id])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// `shaketable <args>` with a timeout of `timeout_s`; panics on timeout.
pub fn shaketable(args: &[&str], timeout_s: u64) -> Output {
    let child = Command::new(bin("shaketable"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start shaketable");
    wait_output(child, timeout_s)
}

/// Asserts that a launcher run exited 0, showing its stderr if it did not.
#[track_caller]
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Waits for `child` up to `timeout_s` (then kills it and panics).
pub fn wait_output(mut child: Child, timeout_s: u64) -> Output {
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if t0.elapsed() > Duration::from_secs(timeout_s) {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "timed out after {timeout_s} s; stderr:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Reads a summary JSON file.
pub fn summary(path: &Path) -> Summary {
    let text = std::fs::read_to_string(path).expect("summary file");
    serde_json::from_str(&text).expect("summary JSON")
}

/// Pids of live processes whose command line contains both `binary` (as argv[0]'s file
/// name) and `run_id`.
pub fn pids_of(binary: &str, run_id: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return pids;
    };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let exe_ok = args
            .first()
            .is_some_and(|a| Path::new(a).file_name().is_some_and(|f| f == binary));
        let state = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        let zombie = state.split(") ").nth(1).is_some_and(|s| s.starts_with('Z'));
        if exe_ok && !zombie && args.iter().any(|a| a == run_id) {
            pids.push(pid);
        }
    }
    pids
}

/// Waits up to `timeout_s` until `binary` of `run_id` runs; its pid.
pub fn wait_for_process(binary: &str, run_id: &str, timeout_s: u64) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Some(&p) = pids_of(binary, run_id).first() {
            return p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(timeout_s),
            "{binary} of run {run_id} never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends `sig` to `pid`.
pub fn kill(pid: i32, sig: i32) {
    // SAFETY: plain syscall.
    unsafe { libc::kill(pid, sig) };
}

/// Real-time tests take this exclusively, the other process tests shared: a real-time run
/// then has the machine to itself within one test binary (the deadline misses it counts
/// would otherwise be the other tests' load).
pub static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// Shared use of the machine: every test of the e2e binary that loads the cores takes it
/// (lockstep, supervision, the reference simulations), so that a real-time measurement
/// under [`exclusive`] has the machine to itself.
pub fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(|e| e.into_inner())
}

/// Exclusive use of the machine (real-time measurements).
pub fn exclusive() -> std::sync::RwLockWriteGuard<'static, ()> {
    MACHINE.write().unwrap_or_else(|e| e.into_inner())
}

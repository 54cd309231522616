//! Tools the tests provision on first use under the build's target directory (a Python
//! virtual environment, a Node package set), each built once under a file lock and rebuilt
//! when what it was built from changes: the README's test command needs nothing run before.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `target/` of the running test executable (`target/<profile>/deps/<test>`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.ancestors()
        .nth(3)
        .expect("the test runs from target/<profile>/deps")
        .to_path_buf()
}

/// `target/<name>`, built by `build` unless it was built from `want` already (a marker
/// file holds what it was built from). Concurrent tests wait for one build.
pub fn provisioned(name: &str, want: &str, build: impl FnOnce(&Path)) -> PathBuf {
    let target = target_dir();
    let dir = target.join(name);
    let marker = target.join(format!("{name}.built-from"));
    std::fs::create_dir_all(&target).expect("target dir");
    let lock = std::fs::File::create(target.join(format!("{name}.lock"))).expect("lock file");
    // SAFETY: flock on a file descriptor we own; released when `lock` is dropped.
    unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) };
    if std::fs::read_to_string(&marker).ok().as_deref() == Some(want) && dir.exists() {
        return dir;
    }
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("tool dir");
    build(&dir);
    std::fs::write(&marker, want).expect("marker");
    drop(lock);
    dir
}

/// Runs one provisioning step; panics with its output if it fails.
pub fn step(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

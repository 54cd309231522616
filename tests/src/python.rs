//! The official Python MCAP reader for the tests, provisioned on first use: a virtual
//! environment under the build's target directory with pinned packages from PyPI, so the
//! README's test command needs nothing run before it. `SHAKETABLE_PYTHON` points at another
//! interpreter that has the same packages.

use std::path::PathBuf;
use std::process::Command;

/// The pinned packages: the official `mcap` reader and its ROS 2 (CDR) decoder.
pub const REQUIREMENTS: [&str; 2] = ["mcap==1.6.0", "mcap-ros2-support==0.6.0"];

/// A Python interpreter with [`REQUIREMENTS`] installed (created once, under a file lock, in
/// `target/py-venv`). Panics with the failing step's output if it cannot be provisioned.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SHAKETABLE_PYTHON") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("test executable");
    // target/<profile>/deps/<test> → target/
    let target = exe
        .ancestors()
        .nth(3)
        .expect("the test runs from target/<profile>/deps")
        .to_path_buf();
    let venv = target.join("py-venv");
    let python = venv.join("bin/python");
    let marker = venv.join("shaketable-requirements.txt");
    let want = REQUIREMENTS.join("\n");
    std::fs::create_dir_all(&target).expect("target dir");
    let lock = std::fs::File::create(target.join("py-venv.lock")).expect("lock file");
    // SAFETY: flock on a file descriptor we own; released when `lock` is dropped.
    unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) };
    if std::fs::read_to_string(&marker).ok().as_deref() == Some(want.as_str()) {
        return python;
    }
    let _ = std::fs::remove_dir_all(&venv);
    step(Command::new("python3").args(["-m", "venv"]).arg(&venv));
    step(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(REQUIREMENTS),
    );
    std::fs::write(&marker, &want).expect("marker");
    drop(lock);
    python
}

fn step(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

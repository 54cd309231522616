//! The official Python MCAP reader for the tests, provisioned on first use: a virtual
//! environment under the build's target directory with pinned packages from PyPI, so the
//! README's test command needs nothing run before it. `SHAKETABLE_PYTHON` points at another
//! interpreter that has the same packages.

use std::path::PathBuf;
use std::process::Command;

use crate::provision::{provisioned, step};

/// The pinned packages: the official `mcap` reader and its ROS 2 (CDR) decoder, and
/// `rosbags` (a second, independent CDR decoder that takes `.msg` files: the contract's
/// ROS 2 package is checked with it).
pub const REQUIREMENTS: [&str; 3] = ["mcap==1.6.0", "mcap-ros2-support==0.6.0", "rosbags==0.11.9"];

/// A Python interpreter with [`REQUIREMENTS`] installed (created once, in
/// `target/py-venv`). Panics with the failing step's output if it cannot be provisioned.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SHAKETABLE_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = provisioned("py-venv", &REQUIREMENTS.join("\n"), |venv| {
        step(Command::new("python3").args(["-m", "venv"]).arg(venv));
        step(
            Command::new(venv.join("bin/python"))
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(REQUIREMENTS),
        );
    });
    venv.join("bin/python")
}

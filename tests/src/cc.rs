//! C programs the tests compile: the far ends written against the contract's header
//! (`contract/tests/*.c`) and the ping-pong echo (`tests/c/udp_echo.c`), each with
//! `cc -std=c11 -Wall -Wextra -Werror -pedantic -O2`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's `contract/` directory.
pub fn contract_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../contract")
}

/// Compiles `source` into `out`, with the contract's header on the include path; panics
/// naming the file if `cc` refuses it.
#[track_caller]
pub fn compile(source: &Path, out: &Path) -> PathBuf {
    let status = Command::new("cc")
        .args([
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            "-I",
        ])
        .arg(contract_dir().join("include"))
        .arg(source)
        .arg("-o")
        .arg(out)
        .arg("-lm")
        .status()
        .expect("run cc (the C compiler the contract is checked with)");
    assert!(
        status.success(),
        "cc {} against shaketable_io.h",
        source.display()
    );
    out.to_path_buf()
}

//! The command-line checks every process binary gets (included by each process crate's
//! `tests/cli.rs`, which names its binary): it starts only with a readable, valid config,
//! and says what is wrong.

/// Runs `exe` with `config`; (exit success, stderr).
pub fn run(exe: &str, config: &std::path::Path) -> (bool, String) {
    let out = std::process::Command::new(exe)
        .args(["--run-id", "cli-test", "--config"])
        .arg(config)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A missing config file is named.
pub fn missing_config_is_named(exe: &str) {
    let (ok, err) = run(exe, std::path::Path::new("/nonexistent/config.toml"));
    assert!(!ok);
    assert!(
        err.contains("cannot read config /nonexistent/config.toml"),
        "{err}"
    );
}

/// A config without a required top-level key names it.
pub fn missing_key_is_named(exe: &str) {
    let name = std::path::Path::new(exe)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let dir = std::env::temp_dir().join(format!("shaketable-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("config.toml");
    std::fs::write(&p, "rate_hz = 1000.0\n").unwrap();
    let (ok, err) = run(exe, &p);
    assert!(!ok);
    assert!(err.contains("duration_s"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

//! The recorder binary starts only with a readable config, and says so.

#[test]
fn a_missing_config_is_a_clear_error() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args([
            "--run-id",
            "cli-test",
            "--config",
            "/nonexistent/config.toml",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot read config /nonexistent/config.toml"),
        "{err}"
    );
}

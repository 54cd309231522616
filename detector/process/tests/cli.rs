//! The detector binary starts only with a readable, valid config, and says what is wrong.

use std::process::Command;

fn run(config: &std::path::Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_detector"))
        .args(["--run-id", "cli-test", "--config"])
        .arg(config)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_missing_config_is_a_clear_error() {
    let (ok, err) = run(std::path::Path::new("/nonexistent/config.toml"));
    assert!(!ok);
    assert!(
        err.contains("cannot read config /nonexistent/config.toml"),
        "{err}"
    );
}

#[test]
fn a_config_without_the_top_level_keys_names_one() {
    let dir = std::env::temp_dir().join(format!("shaketable-cli-detector-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("config.toml");
    std::fs::write(&p, "rate_hz = 1000.0\n").unwrap();
    let (ok, err) = run(&p);
    assert!(!ok);
    assert!(err.contains("duration_s"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

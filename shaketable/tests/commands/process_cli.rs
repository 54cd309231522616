//! Every process binary starts only with a readable, valid config, and says what is wrong.

fn run(exe: &str, config: &std::path::Path) -> (bool, String) {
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

const BINARIES: [&str; 5] = [
    env!("CARGO_BIN_EXE_plant-sim"),
    env!("CARGO_BIN_EXE_controller"),
    env!("CARGO_BIN_EXE_detector"),
    env!("CARGO_BIN_EXE_recorder"),
    env!("CARGO_BIN_EXE_monitor"),
];

#[test]
fn a_missing_config_is_a_clear_error() {
    for exe in BINARIES {
        let (ok, err) = run(exe, std::path::Path::new("/nonexistent/config.toml"));
        assert!(!ok, "{exe}");
        assert!(
            err.contains("cannot read config /nonexistent/config.toml"),
            "{exe}: {err}"
        );
    }
}

#[test]
fn a_config_without_the_top_level_keys_names_one() {
    let dir = std::env::temp_dir().join(format!("shaketable-process-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("config.toml");
    std::fs::write(&p, "rate_hz = 1000.0\n").unwrap();
    for exe in BINARIES {
        let (ok, err) = run(exe, &p);
        assert!(!ok, "{exe}");
        assert!(err.contains("duration_s"), "{exe}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

//! The command line: configuration errors name the key; the default config round-trips.

use std::process::Command;

fn shaketable(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shaketable"))
        .args(args)
        .output()
        .expect("run shaketable")
}

fn check(text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("shaketable-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("c{}.toml", text.len()));
    std::fs::write(&p, text).unwrap();
    let out = shaketable(&["config", "--check", p.to_str().unwrap()]);
    assert!(!out.status.success(), "accepted: {text}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn unknown_keys_and_bad_values_are_rejected_by_name() {
    assert!(check("rate_hzz = 1000.0\n").contains("rate_hzz"));
    assert!(check("[pipeline]\nmode = \"fast\"\n").contains("mode"));
    assert!(check("[pipeline]\ndeadline_fraction = 2.0\n").contains("pipeline.deadline_fraction"));
    assert!(check("[pipeline.controller]\nwait = \"sleep\"\n").contains("wait"));
    assert!(check("[pipeline.plant]\ncpuu = 1\n").contains("cpuu"));
}

#[test]
fn the_printed_default_is_a_valid_config() {
    let out = shaketable(&["config", "--print-default"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for key in [
        "[pipeline]",
        "mode = \"realtime\"",
        "[pipeline.controller]",
        "wait = \"spin\"",
    ] {
        assert!(text.contains(key), "missing {key}");
    }
    let cfg = shaketable::config::RunConfig::parse(&text).unwrap();
    assert_eq!(cfg, shaketable::config::RunConfig::default());
}

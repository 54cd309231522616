//! The command line: configuration errors name the key; the default config round-trips.

use std::process::Command;

pub(super) fn shaketable(args: &[&str]) -> std::process::Output {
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
    assert!(check("[detector]\ncold_start = \"fft\"\n").contains("cold_start"));
    let lock_in = shaketable::config::RunConfig::parse("[detector]\ncold_start = \"lock-in\"\n");
    assert_eq!(
        lock_in.unwrap().detector.cold_start,
        detector::tracker::ColdStart::LockIn
    );
    // `[[detector.search]]`: its fields, by index.
    let band = |body: &str| format!("[[detector.search]]\n{body}\n");
    assert!(check(&band("lo_hz = 44.0\nhi_hz = 45.0")).contains("detector.search[0].hi_hz"));
    assert!(check(&band("lo_hz = 44.0\nhi_hz = 58.0\nspacing = 4.0")).contains("spacing"));
    assert!(check(&band("lo_hz = 0.1\nhi_hz = 58.0")).contains("detector.search[0].lo_hz"));
    let wide = band("lo_hz = 20.0\nhi_hz = 200.0");
    assert!(check(&wide).contains("scouts"), "{}", check(&wide));
    let ok = shaketable::config::RunConfig::parse(&band("lo_hz = 44.0\nhi_hz = 58.0")).unwrap();
    assert_eq!(ok.detector.search[0].spacing_hz, 4.0);
    // The schedule's factor parameters.
    let zeta = "[plant]\nmodel = \"paper-eq35\"\n[[plant.schedule]]\nparam = \"zero_zeta\"\nat_s = 1.0\nto = -1.0\n";
    assert!(
        check(zeta).contains("plant.schedule[0].to"),
        "{}",
        check(zeta)
    );
}

#[test]
fn an_rrs_reference_s_errors_name_its_keys() {
    let rrs = |body: &str| {
        format!("[controller.reference]\nkind = \"rrs\"\npoints = [[1.0, 0.3], [8.0, 0.5]]\n{body}")
    };
    let down = "[controller.reference]\nkind = \"rrs\"\npoints = [[2.0, 0.3], [1.0, 0.5]]\n";
    assert!(
        check(down).contains("controller.reference.points"),
        "{}",
        check(down)
    );
    let one = "[controller.reference]\nkind = \"rrs\"\npoints = [[2.0, 0.3]]\n";
    assert!(check(one).contains("controller.reference.points"));
    assert!(check(&rrs("tolerance_low = 1.2")).contains("controller.reference.tolerance_low"));
    assert!(check(&rrs("tolerance_high = 0.8")).contains("controller.reference.tolerance_high"));
    assert!(check(&rrs("damping = 0.0")).contains("controller.reference.damping"));
    assert!(check(&rrs("rise_s = -1.0")).contains("controller.reference.rise_s"));
    assert!(check(&rrs("dampingg = 0.05")).contains("dampingg"));
    let missing = rrs("[controller.reference.command]\npath = \"/nonexistent\"\ndt_s = 0.001");
    assert!(check(&missing).contains("controller.reference.command.path"));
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
        "program = \"plant-sim\"",
        "[pipeline.plant.link]",
        "far_end_spin_us = 100.0",
    ] {
        assert!(text.contains(key), "missing {key}");
    }
    let cfg = shaketable::config::RunConfig::parse(&text).unwrap();
    assert_eq!(cfg, shaketable::config::RunConfig::default());
}

#[test]
fn the_readme_picture_is_the_graph_the_processes_run() {
    let out = shaketable(&["graph", "--format", "mermaid"]);
    assert!(out.status.success());
    let mermaid = String::from_utf8(out.stdout).unwrap();
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md");
    let block = readme
        .split("```mermaid\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("the README has a mermaid block");
    assert_eq!(
        block, mermaid,
        "README's picture is stale: paste `shaketable graph --format mermaid`"
    );
    // The text form names both loop hops and nothing else as LOOP.
    let text = String::from_utf8(shaketable(&["graph"]).stdout).unwrap();
    assert_eq!(text.matches("LOOP").count(), 2, "{text}");
    let dot = String::from_utf8(shaketable(&["graph", "--format", "dot"]).stdout).unwrap();
    assert!(dot.starts_with("digraph shaketable {"), "{dot}");
}

#[test]
fn wake_jitter_writes_cyclictest_shaped_json() {
    let dir = std::env::temp_dir().join(format!("shaketable-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("j.json");
    // Priority 0: no SCHED_FIFO needed, so it runs anywhere.
    let out = shaketable(&[
        "wake-jitter",
        "--cycles",
        "2000",
        "--fifo",
        "0",
        "--json",
        p.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let t = &v["thread"]["0"];
    assert_eq!(t["cycles"], 2000);
    let hist: u64 = t["histogram"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(hist, 2000, "every wake-up is in the histogram");
    let (min, p50, max) = (
        t["min"].as_f64().unwrap(),
        t["p50"].as_f64().unwrap(),
        t["max"].as_f64().unwrap(),
    );
    assert!(min <= p50 && p50 <= max, "{t}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_are_named_before_anything_starts() {
    for (args, flag) in [
        (vec!["run", "--duration", "nan"], "--duration"),
        (vec!["run", "--duration=-1"], "--duration"),
        (vec!["sim", "--duration", "inf"], "--duration"),
        (vec!["run", "--cycles", "0"], "--cycles"),
        (vec!["run", "--rate", "0"], "--rate"),
        (vec!["run", "--max-miss-ratio", "2"], "--max-miss-ratio"),
        (
            vec!["run", "--out", "/proc/x.mcap", "--duration", "1"],
            "--out",
        ),
        (
            vec!["run", "--summary-json", "/proc/x.json"],
            "--summary-json",
        ),
        (vec!["margins", "--png", "/proc/x.png"], "--png"),
        (
            vec!["report", "/nonexistent.mcap", "--out", "/proc/x"],
            "--out",
        ),
        (vec!["wake-jitter", "--cycles", "0"], "--cycles"),
        (
            vec!["replay", "republish", "/nonexistent.mcap", "--speed", "0"],
            "--speed",
        ),
    ] {
        let t0 = std::time::Instant::now();
        let out = shaketable(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?} does not name {flag}: {err}");
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{args:?} worked first");
    }
    // A flag a command would ignore is not accepted.
    for args in [
        vec!["plant", "--summary-json", "x.json"],
        vec!["throughput", "--summary-json", "x.json"],
        vec!["latency", "--summary-json", "x.json"],
        vec!["run", "--preset", "eq35"],
    ] {
        let out = shaketable(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?} accepted");
    }
}

//! The layering the architecture promises, checked on the sources: the algorithm crates
//! build without iceoryx2, mcap or clap, the detector does not depend on the controller, no
//! module imports one that imports it, and every process binary is wiring only.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn cargo_tree(package: &str) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .current_dir(root())
        .args([
            "tree",
            "--offline",
            "-e",
            "normal",
            "--prefix",
            "none",
            "-p",
            package,
        ])
        .output()
        .expect("cargo tree");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn the_algorithm_crates_are_pure() {
    let _machine = shaketable_tests::procs::shared();
    for package in [
        "plant-sim",
        "shaketable-controller",
        "shaketable-detector",
        "shaketable-dsp",
        "shaketable-protocol",
    ] {
        let tree = cargo_tree(package);
        let names: BTreeSet<&str> = tree
            .lines()
            .filter_map(|l| l.split_whitespace().next())
            .collect();
        for banned in ["iceoryx2", "mcap", "clap", "shaketable-runtime"] {
            assert!(
                !names.contains(banned),
                "{package} depends on {banned}:\n{tree}"
            );
        }
        if package == "shaketable-detector" {
            assert!(!names.contains("shaketable-controller"), "{tree}");
        }
    }
}

/// Operating the bench does not need the analysis: `shaketable-bench` links neither
/// `shaketable-analysis` nor plotting, the analysis builds on the bench, and the command's
/// library holds only the command layer.
#[test]
fn the_bench_and_the_analysis_are_two_libraries_under_a_thin_command() {
    let _machine = shaketable_tests::procs::shared();
    let bench = cargo_tree("shaketable-bench");
    for banned in ["shaketable-analysis", "plotters", "shaketable v"] {
        assert!(
            !bench.contains(banned),
            "shaketable-bench uses {banned}: {bench}"
        );
    }
    assert!(cargo_tree("shaketable-analysis").contains("shaketable-bench"));
    let lib = std::fs::read_to_string(root().join("shaketable/src/lib.rs")).unwrap();
    let mods: Vec<_> = lib.lines().filter(|l| l.starts_with("pub mod")).collect();
    assert_eq!(mods, ["pub mod cli;"], "shaketable/src/lib.rs");
}

/// `crate::<module>` references of each top-level module of the crate in `src`.
fn module_refs(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut refs: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "bin") {
                    stack.push(p);
                }
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap();
            let top = rel
                .components()
                .next()
                .unwrap()
                .as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_owned();
            if top == "lib" {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            let set = refs.entry(top.clone()).or_default();
            for part in text.split("crate::").skip(1) {
                let m: String = part
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !m.is_empty() && m != top && m.chars().next().unwrap().is_lowercase() {
                    set.insert(m);
                }
            }
        }
    }
    refs
}

#[test]
fn no_module_imports_one_that_imports_it() {
    let _machine = shaketable_tests::procs::shared();
    let out = std::process::Command::new("git")
        .current_dir(root())
        .args(["ls-files", "*src/lib.rs"])
        .output()
        .expect("git ls-files");
    let libs = String::from_utf8(out.stdout).unwrap();
    assert!(libs.lines().count() >= 10, "{libs}");
    for lib in libs.lines() {
        let src = root().join(lib).parent().unwrap().to_path_buf();
        let refs = module_refs(&src);
        // Depth-first search for a path from each module back to itself.
        for start in refs.keys() {
            let mut todo: Vec<Vec<&String>> = vec![vec![start]];
            let mut seen = BTreeSet::new();
            while let Some(path) = todo.pop() {
                let last = *path.last().unwrap();
                for next in refs.get(last).into_iter().flatten() {
                    assert!(next != start, "{}: cycle {path:?} -> {next}", src.display());
                    if seen.insert(next) {
                        let mut p = path.clone();
                        p.push(next);
                        todo.push(p);
                    }
                }
            }
        }
    }
}

#[test]
fn every_process_binary_is_wiring() {
    let _machine = shaketable_tests::procs::shared();
    for bin in [
        "shaketable/src/bin/plant-sim.rs",
        "shaketable/src/bin/controller.rs",
        "shaketable/src/bin/detector.rs",
        "shaketable/src/bin/recorder.rs",
        "shaketable/src/bin/monitor.rs",
    ] {
        let text = std::fs::read_to_string(root().join(bin)).unwrap();
        assert!(
            text.lines().count() <= 40,
            "{bin}: {} lines",
            text.lines().count()
        );
        assert!(
            text.contains("runtime::process::main::<"),
            "{bin} does not use the runner"
        );
    }
}

#[test]
fn the_command_is_one_dispatcher() {
    let _machine = shaketable_tests::procs::shared();
    let main = std::fs::read_to_string(root().join("shaketable/src/main.rs")).unwrap();
    let lines = main.lines().count();
    assert!(lines <= 150, "shaketable/src/main.rs: {lines} lines");
    // One match over the commands, each arm one call into the command's module.
    assert_eq!(main.matches("match command").count(), 1, "one dispatcher");
    assert!(!main.contains("fn real_main"), "a second dispatcher");
    let cli = root().join("shaketable/src/cli");
    for e in std::fs::read_dir(&cli).unwrap().flatten() {
        let name = e
            .file_name()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_owned();
        if name == "mod" {
            continue;
        }
        assert!(
            main.contains(&format!("cli::{name}::")),
            "cli/{name}.rs is not dispatched from main.rs"
        );
    }
}

/// One test binary runs every module's tests side by side: a real-time measurement holds
/// the machine exclusively only if every other test takes the shared lock.
#[test]
fn every_end_to_end_test_takes_the_machine_lock() {
    let _machine = shaketable_tests::procs::shared();
    let dir = root().join("tests/tests/e2e");
    let mut checked = 0;
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let text = std::fs::read_to_string(e.path()).unwrap();
        for test in text.split("#[test]").skip(1) {
            let body = &test[..test.find("\n}\n").unwrap_or(test.len())];
            let name = body.split("fn ").nth(1).and_then(|s| s.split('(').next());
            assert!(
                body.contains("shared()") || body.contains("exclusive()"),
                "{}: {name:?} takes neither shared() nor exclusive()",
                e.path().display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 60, "{checked} tests");
}

//! A configuration file is merged onto its base: one key changes one key, presets are
//! bases, arrays replace, a reference of another kind replaces, and every printed
//! configuration reads back as itself.

use shaketable::config::{Preset, RunConfig};

use super::cli::shaketable;

fn parse(text: &str) -> RunConfig {
    RunConfig::parse(text).unwrap_or_else(|e| panic!("{text}: {e:#}"))
}

#[test]
fn one_detector_key_changes_that_key_only() {
    let cfg = parse("[detector]\nsettle_s = 0.15\n");
    let mut want = RunConfig::default();
    want.detector.settle_s = 0.15;
    assert_eq!(cfg, want);
    assert_eq!(
        cfg.detector.excite_until_s, 1.5,
        "the bench's identification stays"
    );
}

#[test]
fn an_apc_table_alone_keeps_the_sine_and_the_run() {
    let cfg = parse("[controller.apc]\ngain = 0.8\n");
    let mut want = RunConfig::default();
    want.controller.apc.gain = 0.8;
    assert_eq!(cfg, want);
    assert_eq!(cfg.cycles(), 70_000);
}

#[test]
fn restating_every_default_changes_nothing() {
    for p in Preset::ALL {
        let base = RunConfig::from_preset(p);
        assert_eq!(parse(&base.to_toml()), base, "{p}");
        // Merged onto the same base by --preset too.
        assert_eq!(
            RunConfig::parse_onto(Some(p), &base.to_toml()).unwrap(),
            base
        );
    }
}

#[test]
fn a_printed_config_reads_back_as_itself_unpinned_too() {
    let mut cfg = RunConfig::from_preset(Preset::Hydraulic);
    cfg.pipeline.plant.cpu = None;
    cfg.pipeline.controller.cpu = Some(0);
    cfg.detector.modes.truncate(1);
    cfg.controller.reference = controller::reference::ReferenceKind::Elcentro { pga_g: 0.3 };
    assert_eq!(parse(&cfg.to_toml()), cfg);
    // Onto the default bench (no preset key) it is the same: every key is written.
    let mut text = cfg.to_toml();
    text = text.replacen("preset = \"hydraulic\"\n", "", 1);
    let mut unnamed = cfg.clone();
    unnamed.preset = None;
    assert_eq!(parse(&text), unnamed);
    assert!(
        parse("[pipeline.plant]\ncpu = \"none\"\n")
            .pipeline
            .plant
            .cpu
            .is_none()
    );
}

#[test]
fn the_readme_example_runs_the_hydraulic_preset() {
    let readme = include_str!("../../../README.md");
    let start = readme.find("```toml\n").expect("a TOML example") + 8;
    let end = start + readme[start..].find("```").unwrap();
    let cfg = parse(&readme[start..end]);
    let hydraulic = RunConfig::hydraulic();
    assert_eq!(cfg.plant.model, hydraulic.plant.model);
    assert_eq!(
        cfg.controller.tvc, hydraulic.controller.tvc,
        "the hydraulic TVC tuning"
    );
    assert_eq!(
        cfg.detector.modes, hydraulic.detector.modes,
        "the hydraulic detector"
    );
    assert_eq!(cfg.plant.hydraulic.specimen_mass_kg, 50.0);
    assert_eq!(cfg.plant.schedule.len(), 1);
}

#[test]
fn arrays_replace_and_a_reference_of_another_kind_replaces() {
    let cfg = parse(
        "[[detector.modes]]\nexpected_hz = 50.0\nsearch_hz = 10.0\n\
         [controller.reference]\nkind = \"sweep\"\namplitude_m_s2 = 0.5\nf0_hz = 10.0\n\
         f1_hz = 120.0\nduration_s = 5.0\n",
    );
    assert_eq!(
        cfg.detector.modes.len(),
        1,
        "the two default modes are replaced"
    );
    assert_eq!(cfg.detector.modes[0].expected_hz, 50.0);
    assert!(matches!(
        cfg.controller.reference,
        controller::reference::ReferenceKind::Sweep { .. }
    ));
    // The same kind, or none: merged key by key.
    let cfg = parse("[controller.reference]\namplitude_m_s2 = 1.0\n");
    let controller::reference::ReferenceKind::Sine {
        amplitude_m_s2,
        f_hz,
        ..
    } = cfg.controller.reference
    else {
        panic!("not a sine: {:?}", cfg.controller.reference);
    };
    assert_eq!((amplitude_m_s2, f_hz), (1.0, 40.0));
}

#[test]
fn presets_from_the_file_or_the_flag_and_never_two() {
    let named = parse("preset = \"hydraulic-gentle\"\nduration_s = 2.0\n");
    let mut want = RunConfig::hydraulic_gentle();
    want.duration_s = 2.0;
    assert_eq!(named, want);
    let flagged = RunConfig::parse_onto(Some(Preset::HydraulicGentle), "duration_s = 2.0\n");
    assert_eq!(flagged.unwrap(), want);
    let clash = RunConfig::parse_onto(Some(Preset::Hydraulic), "preset = \"paper-eq35\"\n");
    let e = format!("{:#}", clash.unwrap_err());
    assert!(e.contains("disagree"), "{e}");
    let e = format!("{:#}", RunConfig::parse("preset = \"eq35\"\n").unwrap_err());
    assert!(e.contains("preset") && e.contains("paper-eq35"), "{e}");
}

#[test]
fn config_prints_the_effective_file_and_says_what_it_needs() {
    let dir = std::env::temp_dir().join(format!("shaketable-layers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("one-key.toml");
    std::fs::write(&f, "[detector]\nsettle_s = 0.15\n").unwrap();
    for args in [
        vec!["config", "print-effective", f.to_str().unwrap()],
        vec!["config", "--print-effective", f.to_str().unwrap()],
    ] {
        let out = shaketable(&args);
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8(out.stdout).unwrap();
        let mut want = RunConfig::default();
        want.detector.settle_s = 0.15;
        assert_eq!(RunConfig::parse(&text).unwrap(), want);
    }
    let out = shaketable(&["config", "print-default", "--preset", "hydraulic"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(RunConfig::parse(&text).unwrap(), RunConfig::hydraulic());
    let out = shaketable(&["config"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("print-default"));
    let _ = std::fs::remove_dir_all(&dir);
}

//! The pipeline configuration's round trip, defaults and every refusal by name.
use super::*;

#[test]
fn default_round_trips_and_unknown_keys_are_named() {
    let d = PipelineConfig::default();
    let text = toml::to_string(&d).unwrap();
    let back: PipelineConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, d);
    let e = toml::from_str::<PipelineConfig>("modee = \"lockstep\"").unwrap_err();
    assert!(e.to_string().contains("modee"), "{e}");
    let bad = PipelineConfig {
        deadline_fraction: 1.5,
        ..d
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("deadline_fraction")
    );
}

#[test]
fn a_detector_lead_outside_1_to_1024_is_refused_by_name() {
    let d = PipelineConfig::default();
    assert_eq!(
        d.lockstep_detector_lead_cycles,
        LOCKSTEP_DETECTOR_LEAD_CYCLES
    );
    assert_eq!(d.lockstep_detector_delay_cycles(), 0);
    let fast = PipelineConfig {
        lockstep_detector_lead_cycles: FAST_DETECTOR_LEAD_CYCLES,
        ..d.clone()
    };
    assert_eq!(fast.lockstep_detector_delay_cycles(), 63);
    assert_eq!(fast.detector_delay_cycles(), 0, "real time: no delay");
    let lockstep = PipelineConfig {
        mode: Mode::Lockstep,
        ..fast
    };
    assert_eq!(lockstep.detector_delay_cycles(), 63);
    for bad in [0, MAX_DETECTOR_LEAD_CYCLES + 1] {
        let p = PipelineConfig {
            lockstep_detector_lead_cycles: bad,
            ..d.clone()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("pipeline.lockstep_detector_lead_cycles"), "{e}");
    }
    for good in [1, MAX_DETECTOR_LEAD_CYCLES] {
        let p = PipelineConfig {
            lockstep_detector_lead_cycles: good,
            ..d.clone()
        };
        p.validate().unwrap();
    }
    // The recorder sleeps in lockstep until a batch is in, the detector through its
    // silent horizon.
    for p in [&d.recorder, &d.detector] {
        assert_eq!(p.wait_for(Mode::Lockstep), WaitStrategy::Park);
        assert_eq!(p.park_yield_us, 0.0);
    }
}

#[test]
fn lockstep_at_fifo_1_parks_and_a_fifo_spinner_is_refused_by_name() {
    let mut d = PipelineConfig::default();
    assert_eq!(d.plant.fifo_for(Mode::Lockstep), 0);
    assert_eq!(d.plant.fifo_for(Mode::Realtime), 80);
    d.validate().unwrap();
    for p in [
        &mut d.plant,
        &mut d.controller,
        &mut d.detector,
        &mut d.recorder,
    ] {
        p.lockstep_wait = WaitStrategy::Park;
        p.lockstep_fifo_priority = LOCKSTEP_FIFO_PRIORITY;
    }
    d.validate().unwrap();
    assert_eq!(d.detector.fifo_for(Mode::Lockstep), 1);
    for wait in [WaitStrategy::Spin, WaitStrategy::Yield] {
        let mut bad = d.clone();
        bad.detector.lockstep_wait = wait;
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("detector.lockstep_fifo_priority"), "{e}");
        bad.detector.lockstep_fifo_priority = 0;
        bad.validate().unwrap();
    }
    let mut bad = d.clone();
    bad.recorder.lockstep_fifo_priority = 100;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("recorder.lockstep_fifo_priority"), "{e}");
}

#[test]
fn sections_and_common_keys() {
    let text = "rate_hz = 1000.0\nduration_s = 2.0\nreport_after_s = 1.0\n[pipeline]\nmode = \"lockstep\"\n[other]\nx = 1\n";
    let p: PipelineConfig = section(text, "pipeline").unwrap();
    assert_eq!(p.mode, Mode::Lockstep);
    assert_eq!(common(text).unwrap().cycles(), 2000);
    let e = section::<PipelineConfig>("[pipeline]\nmode = 3\n", "pipeline").unwrap_err();
    assert!(e.to_string().contains("[pipeline]"), "{e}");
}

#[test]
fn the_plants_program_and_link_keys_are_refused_by_name() {
    let d = PipelineConfig::default();
    assert_eq!(d.plant_program(), PlantProgram::PlantSim);
    assert_eq!(d.link(), LinkConfig::default());
    let with_link = |link: LinkConfig| {
        let mut p = d.clone();
        p.plant.program = Some(PlantProgram::Bridge);
        p.plant.link = Some(link);
        p
    };
    let peer = Some("127.0.0.1:47000".parse().unwrap());
    let good = LinkConfig {
        peer,
        ..LinkConfig::default()
    };
    with_link(good.clone()).validate().unwrap();
    let refused = |p: PipelineConfig, key: &str| {
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    };
    refused(with_link(LinkConfig::default()), "pipeline.plant.link.peer");
    for spin in [-1.0, f64::NAN, 20_000.0] {
        let link = LinkConfig {
            far_end_spin_us: spin,
            ..good.clone()
        };
        refused(with_link(link), "pipeline.plant.link.far_end_spin_us");
    }
    let link = LinkConfig {
        watchdog_ms: 0.0,
        ..good.clone()
    };
    refused(with_link(link), "pipeline.plant.link.watchdog_ms");
    let link = LinkConfig {
        bucket_limit: 0,
        ..good.clone()
    };
    refused(with_link(link), "pipeline.plant.link.bucket_limit");
    let mut p = d.clone();
    p.controller.link = Some(good);
    refused(p, "pipeline.controller");
    let text = "[plant.link]\nfar_end_spinus = 5.0\n";
    let e = toml::from_str::<PipelineConfig>(text).unwrap_err();
    assert!(e.to_string().contains("far_end_spinus"), "{e}");
}

//! The run configuration: one TOML file, every table optional, unknown keys rejected, merged
//! onto the default bench or a preset ([`layer`]).

pub mod layer;

use anyhow::Context;
use controller::ControllerConfig;
use controller::tvc::TvcConfig;
use detector::DetectorConfig;
use detector::tracker::ModeConfig;
use plant_sim::{ModelKind, PlantConfig};
use serde::{Deserialize, Serialize};

pub use layer::Preset;

/// The whole run configuration (`shaketable config --print-default` shows every key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The preset this configuration starts from (none: the default bench, `paper-eq35`);
    /// a file's keys are merged onto it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    /// Loop rate, Hz: the plant samples and the controller computes once per period.
    pub rate_hz: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// Tracking-error statistics start here, s (the start-up transient and the first
    /// detector blocks are not a steady state).
    pub report_after_s: f64,
    /// The plant emulator.
    pub plant: PlantConfig,
    /// The TVC controller and notch cascade.
    pub controller: ControllerConfig,
    /// The resonance detector.
    pub detector: DetectorConfig,
    /// The process set: mode, wait strategies, real-time setup.
    pub pipeline: runtime::PipelineConfig,
    /// The interlocks: limits, the error detector, a frozen sensor, detector loss.
    pub safety: plant_sim::SafetyConfig,
    /// The live view and the remote gateway (with `pipeline.monitored`).
    pub monitor: shaketable_monitor::MonitorConfig,
}

/// The default bench identifies the resonances for this long (reference off, detector
/// exciting), then fades the reference in over 0.5 s to its ladder's first level, s.
pub const DEFAULT_IDENTIFY_S: f64 = 1.5;

impl Default for RunConfig {
    fn default() -> Self {
        let controller = ControllerConfig {
            reference_start_s: DEFAULT_IDENTIFY_S,
            reference_fade_s: 0.5,
            ..ControllerConfig::default()
        };
        let detector = DetectorConfig {
            excite_until_s: DEFAULT_IDENTIFY_S,
            ..DetectorConfig::default()
        };
        Self {
            preset: None,
            rate_hz: 10_000.0,
            // The sine reaches its test level at about 4.1 s (the level ladder of
            // `controller.reference`); the figures are taken from 1 s after.
            duration_s: 7.0,
            report_after_s: DEFAULT_IDENTIFY_S + 3.5,
            plant: PlantConfig::default(),
            controller,
            detector,
            pipeline: runtime::PipelineConfig::default(),
            safety: plant_sim::SafetyConfig::default(),
            monitor: shaketable_monitor::MonitorConfig::default(),
        }
    }
}

/// Names of the built-in presets.
pub const PRESETS: [&str; 3] = [
    Preset::PaperEq35.name(),
    Preset::Hydraulic.name(),
    Preset::HydraulicGentle.name(),
];

impl RunConfig {
    /// A built-in preset by name: `paper-eq35` (the default), `hydraulic` or
    /// `hydraulic-gentle`.
    pub fn preset(name: &str) -> anyhow::Result<Self> {
        match Preset::from_name(name) {
            Some(p) => Ok(Self::from_preset(p)),
            None => anyhow::bail!("unknown preset {name:?}; known: {PRESETS:?}"),
        }
    }

    /// A built-in preset.
    pub fn from_preset(preset: Preset) -> Self {
        match preset {
            Preset::PaperEq35 => Self::default(),
            Preset::Hydraulic => Self::hydraulic(),
            Preset::HydraulicGentle => Self::hydraulic_gentle(),
        }
    }

    /// The hydraulic plant of section 2 with a TVC loop tuned for bandwidth
    /// ([`TvcConfig::for_hydraulic`]): unstable without notches, stable with the detector's
    /// notch on its one real resonance (the oil-column mode, true peak 84.1 Hz; expected
    /// given roughly as 80 Hz), which is 0.25 wide (ξ) to keep the gain margin at 10 dB.
    /// The specimen mode (28 Hz, ζ 0.16) is too damped to be a resonance worth a notch.
    pub fn hydraulic() -> Self {
        let mut c = Self::hydraulic_gentle();
        c.preset = Some(Preset::Hydraulic);
        c.controller.tvc = TvcConfig::for_hydraulic();
        c.detector.notch.xi = 0.25;
        // Its first notch at the expected 80 Hz from cycle 0: without it the loop grows for
        // the first block (0.1 s), to 3.32 m/s² before the first estimate's set (1.11x the
        // bench's sine); with it the whole run stays within 1.00x.
        c.detector.initial_notches = true;
        c
    }

    /// The hydraulic plant with the gentle tuning ([`TvcConfig::for_hydraulic_gentle`]):
    /// a displacement loop at about 2 Hz, stable without notches.
    pub fn hydraulic_gentle() -> Self {
        let mut c = Self {
            preset: Some(Preset::HydraulicGentle),
            ..Self::default()
        };
        c.plant.model = ModelKind::Hydraulic;
        c.controller.tvc = TvcConfig::for_hydraulic_gentle();
        c.detector.modes = vec![ModeConfig {
            expected_hz: 80.0,
            search_hz: 12.0,
            // 6 Hz: blocks of 1/6 s; the 84 Hz mode is broad enough (measured: within
            // 0.5 Hz from 0.75 s, against 1.30 s with 4 Hz).
            spacing_hz: Some(6.0),
        }];
        // The tones' first drive, before a block has measured the plant: at 5e-4 the
        // 84 Hz mode took the idle table to 0.94 m/s² at 0.14 s, past a 0.5 m/s² sweep's
        // command; at 1e-4 it peaks at 0.37 m/s² and the estimate is within 0.5 Hz by
        // 0.5 s as before (`shaketable sim --preset hydraulic` with the reference off).
        c.detector.initial_amplitude = 1e-4;
        c.detector.settle_s = 0.15;
        // One broad mode, no close neighbour: the lock-in's fit leads from cold (within
        // 0.5 Hz from 0.60 s, against 0.90 s with eq 30's powers; 0.75 s against 1.05 s in
        // `hydraulic`'s loop).
        c.detector.cold_start = detector::tracker::ColdStart::LockIn;
        c.detector.input_weighting = detector::detector::InputWeighting::Velocity;
        c.safety = plant_sim::SafetyConfig::hydraulic();
        c
    }

    /// Reads `path` and merges it onto its base ([`RunConfig::parse`]); errors name the file
    /// and the key.
    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        Self::load_onto(None, path)
    }

    /// Reads `path` and merges it onto `preset` (`--preset`), or onto the preset the file
    /// names, or onto the default bench ([`RunConfig::parse_onto`]).
    pub fn load_onto(preset: Option<Preset>, path: &std::path::Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        Self::parse_onto(preset, &text).with_context(|| format!("in config {}", path.display()))
    }

    /// Parses TOML text merged onto the preset it names, or onto the default bench.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        Self::parse_onto(None, text)
    }

    /// Parses TOML text merged onto a base ([`layer`]): `preset` when given, else the preset
    /// the text names (`preset = "…"`), else the default bench. The two may not disagree.
    /// Every value is then checked; an error names the key.
    pub fn parse_onto(preset: Option<Preset>, text: &str) -> anyhow::Result<Self> {
        let layer: toml::Table = match text.parse() {
            Ok(t) => t,
            // The parser's error shows the line and the column.
            Err(e) => {
                return Err(toml::from_str::<Self>(text)
                    .err()
                    .map_or(e.into(), Into::into));
            }
        };
        let named = match layer.get("preset") {
            None => None,
            Some(v) => Some(Preset::deserialize(v.clone()).map_err(|_| {
                anyhow::anyhow!("preset = {v}: unknown preset; known: {PRESETS:?}")
            })?),
        };
        let base = match (preset, named) {
            (Some(a), Some(b)) if a != b => anyhow::bail!(
                "--preset {a} and the file's preset = \"{b}\" disagree: give one of them"
            ),
            (a, b) => a.or(b).unwrap_or_default(),
        };
        let mut table = toml::Table::try_from(Self::from_preset(base))
            .context("internal: the base configuration does not serialise")?;
        layer::merge(&mut table, layer);
        let cfg: Self = match table.try_into() {
            Ok(c) => c,
            // The file alone, when it is wrong by itself too, gives the line and the column.
            Err(merged) => {
                return Err(toml::from_str::<Self>(text)
                    .err()
                    .map_or(merged.into(), Into::into));
            }
        };
        cfg.pipeline.validate()?;
        cfg.safety.validate()?;
        cfg.monitor.validate()?;
        Ok(cfg)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// The derivative order of the plant response whose peaks the detector tracks.
    pub fn truth_derivative(&self) -> i32 {
        2 - self.detector.input_weighting.integrations()
    }

    /// Number of loop cycles of the run.
    pub fn cycles(&self) -> u64 {
        (self.duration_s * self.rate_hz).round().max(0.0) as u64
    }
}

//! The run configuration: one TOML file, every table optional, unknown keys rejected.

use anyhow::Context;
use plant_sim::PlantConfig;
use serde::{Deserialize, Serialize};

/// The whole run configuration (`shaketable config --print-default` shows every key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Loop rate, Hz: the plant samples and the controller computes once per period.
    pub rate_hz: f64,
    /// The plant emulator.
    pub plant: PlantConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10_000.0,
            plant: PlantConfig::default(),
        }
    }
}

impl RunConfig {
    /// Reads and parses `path`; errors name the file and the key.
    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("in config {}", path.display()))
    }

    /// Parses TOML text.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        Ok(toml::from_str(text)?)
    }

    /// The default configuration as TOML.
    pub fn default_toml() -> String {
        toml::to_string_pretty(&Self::default()).unwrap_or_default()
    }
}

//! The `rrs` reference's parts: its defaults, its synthesis settings, and the motion it
//! plays (synthesised, or an iterated command in its place).

use serde::{Deserialize, Serialize};

use super::{G_M_S2, ReferenceKind};
use crate::history::History;

/// The command an `rrs` reference plays instead of its synthesis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RrsCommand {
    /// One value per line, m/s².
    pub path: String,
    /// Its sample interval, s.
    pub dt_s: f64,
}

pub(super) fn default_rrs_damping() -> f64 {
    dsp::spectral_matching::MatchSettings::default().zeta
}

pub(super) fn default_strong_motion_s() -> f64 {
    dsp::spectral_matching::MatchSettings::default().strong_motion_s
}

pub(super) fn default_rise_s() -> f64 {
    dsp::spectral_matching::MatchSettings::default().rise_s
}

pub(super) fn default_decay_s() -> f64 {
    dsp::spectral_matching::MatchSettings::default().decay_s
}

pub(super) fn default_seed() -> u64 {
    dsp::spectral_matching::MatchSettings::default().seed
}

pub(super) fn default_target_ratio() -> f64 {
    dsp::spectral_matching::MatchSettings::default().target_ratio
}

pub(super) fn default_tolerance_low() -> f64 {
    0.9
}

pub(super) fn default_tolerance_high() -> f64 {
    1.3
}

impl ReferenceKind {
    /// An `rrs` reference's table, (frequency Hz, g), and its synthesis settings.
    pub fn rrs_settings(&self) -> Option<(Vec<(f64, f64)>, dsp::spectral_matching::MatchSettings)> {
        match self {
            Self::Rrs {
                points,
                damping,
                strong_motion_s,
                rise_s,
                decay_s,
                seed,
                target_ratio,
                ..
            } => Some((
                points.iter().map(|p| (p[0], p[1])).collect(),
                dsp::spectral_matching::MatchSettings {
                    zeta: *damping,
                    rise_s: *rise_s,
                    strong_motion_s: *strong_motion_s,
                    decay_s: *decay_s,
                    seed: *seed,
                    target_ratio: *target_ratio,
                    // Ten samples a period of the highest point at least.
                    dt_s: points.last().map_or(DT_S, |p| (0.1 / p[0]).min(DT_S)),
                    ..Default::default()
                },
            )),
            _ => None,
        }
    }
}

/// The synthesis's sample interval unless the RRS reaches above 50 Hz, s.
const DT_S: f64 = 0.002;

/// The motion an `rrs` reference plays: its `command` file if it has one, else the
/// synthesis; errors name the key.
pub(super) fn load(kind: &ReferenceKind) -> Result<History, String> {
    if let ReferenceKind::Rrs {
        tolerance_low,
        tolerance_high,
        ..
    } = kind
    {
        if !(tolerance_low.is_finite() && *tolerance_low > 0.0 && *tolerance_low <= 1.0) {
            return Err(format!(
                "controller.reference.tolerance_low: {tolerance_low} must be in (0, 1]"
            ));
        }
        if !(tolerance_high.is_finite() && *tolerance_high >= 1.0) {
            return Err(format!(
                "controller.reference.tolerance_high: {tolerance_high} must be at least 1"
            ));
        }
    }
    if let ReferenceKind::Rrs {
        command: Some(c), ..
    } = kind
    {
        let text = std::fs::read_to_string(&c.path).map_err(|e| {
            format!(
                "controller.reference.command.path: cannot read {}: {e}",
                c.path
            )
        })?;
        if !(c.dt_s.is_finite() && c.dt_s > 0.0) {
            return Err(format!(
                "controller.reference.command.dt_s: {} must be > 0",
                c.dt_s
            ));
        }
        let samples = crate::history::parse_column(&text)
            .map_err(|e| format!("controller.reference.command.path: {}: {e}", c.path))?;
        return Ok(History {
            samples,
            dt_s: Some(c.dt_s),
            unit_m_s2: 1.0,
        });
    }
    let (points, settings) = kind.rrs_settings().unwrap_or_default();
    let m = dsp::spectral_matching::synthesize(&points, &settings)
        .map_err(|e| format!("controller.reference.{e}"))?;
    Ok(History {
        samples: m.samples,
        dt_s: Some(m.dt_s),
        unit_m_s2: G_M_S2,
    })
}

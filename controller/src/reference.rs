//! Reference accelerations: sine, linear or logarithmic sweep, multi-sine, and a recorded
//! time history resampled to the loop rate (the El Centro 1940 N–S record ships built in).
//! Every reference is an acceleration in m/s², faded in over `fade_s` from `start_s`.

use serde::{Deserialize, Serialize};

mod rrs;
pub use rrs::RrsCommand;

pub use crate::apc::ladder::{
    DEFAULT_LEVEL_RAMP_S, DEFAULT_LEVEL_TOLERANCE, DEFAULT_LEVELS_DB, LevelLadder,
};

/// Standard gravity, m/s² (the El Centro record is in g).
pub use crate::history::G_M_S2;

/// The El Centro 1940 N–S record (1,559 samples at 0.02 s, in g); see `data/README.md`.
pub const ELCENTRO_G: &str = include_str!("../../data/elcentro_1940_ns_g.txt");
/// Sample interval of [`ELCENTRO_G`], s.
pub const ELCENTRO_DT_S: f64 = 0.02;

/// One sine of a multi-sine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineComponent {
    /// Amplitude, m/s².
    pub amplitude_m_s2: f64,
    /// Frequency, Hz.
    pub f_hz: f64,
    /// Phase, rad.
    #[serde(default)]
    pub phase_rad: f64,
}

/// The signal shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
/// `[controller.reference]`, with `kind = "..."` naming the shape.
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceKind {
    /// No motion asked for (identification, drift tracking with excitation only).
    None,
    /// a sin(2π f t).
    Sine {
        /// Amplitude, m/s².
        amplitude_m_s2: f64,
        /// Frequency, Hz.
        f_hz: f64,
        /// The start's level ladder, dB re the test level, ascending to 0 ([`LevelLadder`]);
        /// `[]`: straight to the test level.
        #[serde(default = "default_levels_db")]
        levels_db: Vec<f64>,
        /// A level is left for the next once APC's measured error at every tone is within
        /// this share of the reference.
        #[serde(default = "default_level_tolerance")]
        level_tolerance: f64,
        /// Each step's raised-cosine ramp, s (and the wait after the first update).
        #[serde(default = "default_level_ramp_s")]
        level_ramp_s: f64,
    },
    /// Constant-amplitude sweep from `f0_hz` to `f1_hz` over `duration_s`, then silence.
    Sweep {
        /// Amplitude, m/s².
        amplitude_m_s2: f64,
        /// Start frequency, Hz.
        f0_hz: f64,
        /// End frequency, Hz.
        f1_hz: f64,
        /// Sweep duration, s.
        duration_s: f64,
        /// Logarithmic (constant time per octave) instead of linear.
        #[serde(default)]
        log: bool,
    },
    /// A sum of sines.
    MultiSine {
        /// The components.
        components: Vec<SineComponent>,
        /// As a sine's.
        #[serde(default = "default_levels_db")]
        levels_db: Vec<f64>,
        /// As a sine's.
        #[serde(default = "default_level_tolerance")]
        level_tolerance: f64,
        /// As a sine's.
        #[serde(default = "default_level_ramp_s")]
        level_ramp_s: f64,
    },
    /// The built-in El Centro 1940 N–S record, scaled: `pga_g` is the peak it is scaled to.
    Elcentro {
        /// Peak ground acceleration to scale to, g (the record's own is 0.319 g).
        pga_g: f64,
    },
    /// A motion synthesised to meet a required response spectrum (RRS): an iterated sum of
    /// sines with a rise, a strong motion and a decay (`shaketable_dsp::spectral_matching`),
    /// made when the run is configured (the same seed gives the same motion in every
    /// process), played as a time history; the report judges the TRS of the measured motion
    /// against the RRS within [`tolerance_low`, `tolerance_high`].
    Rrs {
        /// The RRS: (frequency Hz, pseudo-acceleration g) pairs, ascending in frequency,
        /// interpolated log–log between them.
        points: Vec<[f64; 2]>,
        /// Damping ratio of the RRS.
        #[serde(default = "rrs::default_rrs_damping")]
        damping: f64,
        /// Strong motion (the envelope at 1), s.
        #[serde(default = "rrs::default_strong_motion_s")]
        strong_motion_s: f64,
        /// Rise of the envelope (quadratic), s.
        #[serde(default = "rrs::default_rise_s")]
        rise_s: f64,
        /// Decay of the envelope (half-cosine), s.
        #[serde(default = "rrs::default_decay_s")]
        decay_s: f64,
        /// Seed of the components' phases.
        #[serde(default = "rrs::default_seed")]
        seed: u64,
        /// The spectrum synthesised, as a share of the RRS (room for the table's own error
        /// within the band).
        #[serde(default = "rrs::default_target_ratio")]
        target_ratio: f64,
        /// The TRS passes at a point at or above this share of the RRS.
        #[serde(default = "rrs::default_tolerance_low")]
        tolerance_low: f64,
        /// … and at or below this one.
        #[serde(default = "rrs::default_tolerance_high")]
        tolerance_high: f64,
        /// Play this command instead of the synthesis (an iterated drive `shaketable
        /// iterate` wrote): the RRS still judges the run.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        command: Option<RrsCommand>,
    },
    /// Closed-loop random vibration to a target PSD ([`crate::random`]): the drive is
    /// shaped online, frame by frame, from the measured PSD.
    Random(crate::random::RandomTest),
    /// A recorded time history: a PEER NGA `.AT2` record (its header gives the sample
    /// interval and the unit, g), or one value per line at `dt_s`. The file is read when the
    /// run is configured, never in the loop.
    File {
        /// Path of the file.
        path: String,
        /// Sample interval, s: required for a one-column file; for an `.AT2` record, if
        /// given, it must equal the header's DT.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        dt_s: Option<f64>,
        /// Multiplier to m/s² of a one-column file's values (9.80665 for a record in g);
        /// for an `.AT2` record (already converted from g), a scale factor on the motion.
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

fn default_levels_db() -> Vec<f64> {
    DEFAULT_LEVELS_DB.to_vec()
}

fn default_level_tolerance() -> f64 {
    DEFAULT_LEVEL_TOLERANCE
}

fn default_level_ramp_s() -> f64 {
    DEFAULT_LEVEL_RAMP_S
}

impl Default for ReferenceKind {
    fn default() -> Self {
        Self::sine(3.0, 40.0)
    }
}

impl ReferenceKind {
    /// A sine of `amplitude_m_s2` at `f_hz` on the default level ladder.
    pub fn sine(amplitude_m_s2: f64, f_hz: f64) -> Self {
        Self::Sine {
            amplitude_m_s2,
            f_hz,
            levels_db: default_levels_db(),
            level_tolerance: DEFAULT_LEVEL_TOLERANCE,
            level_ramp_s: DEFAULT_LEVEL_RAMP_S,
        }
    }

    /// A multi-sine of `components` on the default level ladder.
    pub fn multi_sine(components: Vec<SineComponent>) -> Self {
        Self::MultiSine {
            components,
            levels_db: default_levels_db(),
            level_tolerance: DEFAULT_LEVEL_TOLERANCE,
            level_ramp_s: DEFAULT_LEVEL_RAMP_S,
        }
    }

    /// A sine's frequency, Hz (None for the other shapes).
    pub fn sine_hz(&self) -> Option<f64> {
        match self {
            Self::Sine { f_hz, .. } => Some(*f_hz),
            _ => None,
        }
    }

    /// The start's ladder of a periodic reference (None for the others), checked: the
    /// error names `controller.reference.levels_db` or `.level_tolerance`.
    pub fn ladder(&self) -> Result<Option<LevelLadder>, crate::error::ControllerConfigError> {
        match self {
            Self::Sine {
                levels_db,
                level_tolerance,
                level_ramp_s,
                ..
            }
            | Self::MultiSine {
                levels_db,
                level_tolerance,
                level_ramp_s,
                ..
            } => LevelLadder::new(levels_db, *level_tolerance)
                .and_then(|l| l.with_ramp_s(*level_ramp_s))
                .map(Some),
            _ => Ok(None),
        }
    }

    /// The largest |r| the reference asks for, m/s² (a multi-sine: the sum of its
    /// amplitudes; a time history: its largest sample), before the input filter; None for
    /// a `file` reference whose samples are not loaded.
    pub fn peak_m_s2(&self, history: Option<&crate::history::History>) -> Option<f64> {
        Some(match self {
            Self::None => 0.0,
            Self::Sine { amplitude_m_s2, .. } | Self::Sweep { amplitude_m_s2, .. } => {
                amplitude_m_s2.abs()
            }
            Self::MultiSine { components, .. } => {
                components.iter().map(|c| c.amplitude_m_s2.abs()).sum()
            }
            Self::Elcentro { pga_g } => pga_g.abs() * G_M_S2,
            Self::File { scale, .. } => {
                let h = history?;
                let peak = h.samples.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                peak * h.unit_m_s2 * scale.abs()
            }
            Self::Random(test) => test.sigma_clip * test.checked_profile().ok()?.rms_m_s2(),
            Self::Rrs { .. } => {
                let h = history?;
                h.samples.iter().fold(0.0f64, |m, v| m.max(v.abs())) * h.unit_m_s2
            }
        })
    }
}

/// Reads a `file` reference's record, or synthesises an `rrs` reference's motion, if `kind`
/// is one (at start-up, never in the loop); the error names the key (and the file).
pub fn load_history(kind: &ReferenceKind) -> Result<Option<crate::history::History>, String> {
    match kind {
        ReferenceKind::Rrs { .. } => rrs::load(kind).map(Some),
        ReferenceKind::File { path, .. } => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("controller.reference.path: cannot read {path}: {e}"))?;
            crate::history::parse(&text)
                .map(Some)
                .map_err(|e| format!("controller.reference.path: {path}: {e}"))
        }
        _ => Ok(None),
    }
}

/// Parses a time history: one number per line, blank lines ignored; errors name the line.
pub fn parse_time_history(text: &str) -> Result<Vec<f64>, String> {
    crate::history::parse_column(text)
}

/// Where the sweep is at one cycle: its phase, its frequency and its amplitude (through
/// the fade), for the command and the tracking filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// φ(t), rad (r = `amplitude_m_s2` sin φ).
    pub phase_rad: f64,
    /// dφ/dt / 2π, Hz.
    pub f_hz: f64,
    /// A(t), m/s².
    pub amplitude_m_s2: f64,
    /// Time from the sweep's start, s.
    pub elapsed_s: f64,
}

/// A sweep's phase φ(t), rad, and frequency φ'(t) / 2π, Hz, `t_s` from its start: linear,
/// φ = 2π (f0 t + (f1 − f0) t² / 2T); logarithmic, φ = 2π f0 (e^{κt} − 1) / κ with
/// κ = ln(f1 / f0) / T.
#[inline]
fn sweep_phase(f0: f64, f1: f64, dur: f64, log: bool, t_s: f64) -> (f64, f64) {
    use core::f64::consts::TAU;
    if log {
        let k = (f1 / f0).ln() / dur;
        let e = (k * t_s).exp();
        (TAU * f0 * (e - 1.0) / k, f0 * e)
    } else {
        let slope = (f1 - f0) / dur;
        let phase = TAU * (f0 * t_s + 0.5 * (f1 - f0) / dur * t_s * t_s);
        (phase, f0 + slope * t_s)
    }
}

/// A ready-to-run reference (samples already loaded, scaled to m/s²).
#[derive(Debug, Clone)]
pub struct Reference {
    shape: Shape,
    start_s: f64,
    fade_s: f64,
}

#[derive(Debug, Clone)]
enum Shape {
    None,
    Sine {
        a: f64,
        w: f64,
    },
    Sweep {
        a: f64,
        f0: f64,
        f1: f64,
        dur: f64,
        log: bool,
    },
    Multi(Vec<SineComponent>),
    History {
        samples: Vec<f64>,
        dt: f64,
    },
}

impl Reference {
    /// Builds the reference starting at `start_s`, faded in over `fade_s`; `history` holds
    /// the samples of a `file` reference (in file units).
    pub fn new(
        kind: &ReferenceKind,
        start_s: f64,
        fade_s: f64,
        history: Option<crate::history::History>,
    ) -> Result<Self, String> {
        let shape = match kind {
            // The random test's drive is made by the controller's `RandomControl`.
            ReferenceKind::None | ReferenceKind::Random(_) => Shape::None,
            ReferenceKind::Sine {
                amplitude_m_s2,
                f_hz,
                ..
            } => Shape::Sine {
                a: *amplitude_m_s2,
                w: core::f64::consts::TAU * f_hz,
            },
            ReferenceKind::Sweep {
                amplitude_m_s2,
                f0_hz,
                f1_hz,
                duration_s,
                log,
            } => {
                if *log && (*f0_hz <= 0.0 || *f1_hz <= 0.0) {
                    return Err("controller.reference: log sweep needs f0_hz, f1_hz > 0".into());
                }
                Shape::Sweep {
                    a: *amplitude_m_s2,
                    f0: *f0_hz,
                    f1: *f1_hz,
                    dur: *duration_s,
                    log: *log,
                }
            }
            ReferenceKind::MultiSine { components, .. } => Shape::Multi(components.clone()),
            ReferenceKind::Elcentro { pga_g } => {
                let raw = parse_time_history(ELCENTRO_G)?;
                let peak = raw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let k = pga_g / peak * G_M_S2;
                Shape::History {
                    samples: raw.iter().map(|v| v * k).collect(),
                    dt: ELCENTRO_DT_S,
                }
            }
            ReferenceKind::Rrs { .. } => {
                let h = history.ok_or("controller.reference: the RRS motion was not made")?;
                Shape::History {
                    samples: h.samples.iter().map(|v| v * h.unit_m_s2).collect(),
                    dt: h
                        .dt_s
                        .unwrap_or(dsp::spectral_matching::MatchSettings::default().dt_s),
                }
            }
            ReferenceKind::File { dt_s, scale, .. } => {
                let h = history.ok_or("controller.reference.path: samples were not loaded")?;
                let dt = match (h.dt_s, *dt_s) {
                    (Some(file), Some(cfg)) if (file - cfg).abs() > 1e-9 * file => {
                        return Err(format!(
                            "controller.reference.dt_s: {cfg} differs from the record's DT {file}"
                        ));
                    }
                    (Some(file), _) => file,
                    (None, Some(cfg)) if cfg.is_finite() && cfg > 0.0 => cfg,
                    (None, Some(cfg)) => {
                        return Err(format!("controller.reference.dt_s: {cfg} must be > 0"));
                    }
                    (None, None) => {
                        return Err("controller.reference.dt_s: required for a one-column file \
                                    (an .AT2 record gives its own)"
                            .into());
                    }
                };
                let k = h.unit_m_s2 * scale;
                Shape::History {
                    samples: h.samples.iter().map(|v| v * k).collect(),
                    dt,
                }
            }
        };
        Ok(Self {
            shape,
            start_s,
            fade_s,
        })
    }

    /// The tones of a periodic reference (a sine, a multi-sine); None for the others.
    pub fn tones(&self) -> Option<Vec<crate::apc::Tone>> {
        match &self.shape {
            Shape::Sine { a, w } => Some(vec![crate::apc::Tone {
                f_hz: w / core::f64::consts::TAU,
                amplitude_m_s2: *a,
                phase_rad: 0.0,
            }]),
            Shape::Multi(c) => Some(
                c.iter()
                    .map(|s| crate::apc::Tone {
                        f_hz: s.f_hz,
                        amplitude_m_s2: s.amplitude_m_s2,
                        phase_rad: s.phase_rad,
                    })
                    .collect(),
            ),
            _ => None,
        }
    }

    /// Start, s.
    pub fn start_s(&self) -> f64 {
        self.start_s
    }

    /// Fade-in length, s.
    pub fn fade_s(&self) -> f64 {
        self.fade_s
    }

    /// The fade-in factor at `t_s` (0 before the start, 1 once faded in).
    #[inline]
    pub fn fade(&self, t_s: f64) -> f64 {
        let t = t_s - self.start_s;
        if t < 0.0 {
            0.0
        } else if t < self.fade_s {
            0.5 * (1.0 - (core::f64::consts::PI * t / self.fade_s).cos())
        } else {
            1.0
        }
    }

    /// Duration of a finite reference (sweep, time history) from its start, s.
    pub fn duration_s(&self) -> Option<f64> {
        match &self.shape {
            Shape::Sweep { dur, .. } => Some(*dur),
            Shape::History { samples, dt } => Some(samples.len() as f64 * dt),
            _ => None,
        }
    }

    /// The sample interval of a time history (its record's own), s; None for the others.
    pub fn sample_interval_s(&self) -> Option<f64> {
        match &self.shape {
            Shape::History { dt, .. } => Some(*dt),
            _ => None,
        }
    }

    /// Instantaneous frequency of a sweep at `t_s` (for frequency-response estimates).
    pub fn sweep_frequency_hz(&self, t_s: f64) -> Option<f64> {
        let Shape::Sweep {
            f0, f1, dur, log, ..
        } = self.shape
        else {
            return None;
        };
        let t = (t_s - self.start_s).clamp(0.0, dur);
        Some(sweep_phase(f0, f1, dur, log, t).1)
    }

    /// A sweep's phase, frequency and faded amplitude at `t_s` (r = A sin φ, equal to
    /// [`Self::value`]); None before its start, after its end and for the other shapes.
    #[inline]
    pub fn sweep_point(&self, t_s: f64) -> Option<SweepPoint> {
        let Shape::Sweep {
            a,
            f0,
            f1,
            dur,
            log,
        } = self.shape
        else {
            return None;
        };
        let t = t_s - self.start_s;
        if !(0.0..=dur).contains(&t) {
            return None;
        }
        let (phase_rad, f_hz) = sweep_phase(f0, f1, dur, log, t);
        Some(SweepPoint {
            phase_rad,
            f_hz,
            amplitude_m_s2: a * self.fade(t_s),
            elapsed_s: t,
        })
    }

    /// The lowest frequency of a sweep, Hz (None for the other shapes).
    pub fn sweep_lowest_hz(&self) -> Option<f64> {
        match self.shape {
            Shape::Sweep { f0, f1, .. } => Some(f0.min(f1)),
            _ => None,
        }
    }

    /// r(t), m/s².
    #[inline]
    pub fn value(&self, t_s: f64) -> f64 {
        let t = t_s - self.start_s;
        if t < 0.0 {
            return 0.0;
        }
        let raw = match &self.shape {
            Shape::None => 0.0,
            Shape::Sine { a, w } => a * (w * t).sin(),
            Shape::Sweep {
                a,
                f0,
                f1,
                dur,
                log,
            } => {
                if t > *dur {
                    0.0
                } else {
                    a * sweep_phase(*f0, *f1, *dur, *log, t).0.sin()
                }
            }
            Shape::Multi(c) => c
                .iter()
                .map(|s| {
                    s.amplitude_m_s2 * (core::f64::consts::TAU * s.f_hz * t + s.phase_rad).sin()
                })
                .sum(),
            Shape::History { samples, dt } => {
                let x = t / dt;
                let i = x.floor() as usize;
                match (samples.get(i), samples.get(i + 1)) {
                    (Some(a), Some(b)) => a + (b - a) * (x - i as f64),
                    (Some(a), None) => *a * (1.0 - (x - i as f64)).max(0.0),
                    _ => 0.0,
                }
            }
        };
        if t < self.fade_s {
            raw * 0.5 * (1.0 - (core::f64::consts::PI * t / self.fade_s).cos())
        } else {
            raw
        }
    }
}

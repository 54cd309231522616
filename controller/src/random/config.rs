//! `[controller.reference] kind = "random"`: the settings of a closed-loop random test.

use serde::{Deserialize, Serialize};

use super::profile::{Profile, PsdBreakpoint};
use crate::error::ControllerConfigError;
use protocol::field::in_range;

/// A closed-loop random test: the target PSD, its tolerance and abort bands, the analysis
/// lines and the control estimate's statistical degrees of freedom
/// ([`super::RandomControl`] says how each is used).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomTest {
    /// The target PSD's breakpoints, ascending in frequency ([`PsdBreakpoint`]).
    pub profile: Vec<PsdBreakpoint>,
    /// The control PSD passes at a line within ± this of the target, dB.
    #[serde(default = "d::tolerance_db")]
    pub tolerance_db: f64,
    /// A line of the control estimate outside ± this of the target stops the test
    /// (`random_abort`), dB.
    #[serde(default = "d::abort_db")]
    pub abort_db: f64,
    /// The control rms is equalised within ± this share of the target rms.
    #[serde(default = "d::rms_tolerance")]
    pub rms_tolerance: f64,
    /// The control rms outside ± this of the target's stops the test, dB.
    #[serde(default = "d::rms_abort_db")]
    pub rms_abort_db: f64,
    /// Analysis lines from 0 Hz to the profile's highest frequency (the resolution is that
    /// frequency over `lines`).
    #[serde(default = "d::lines")]
    pub lines: u32,
    /// Statistical degrees of freedom of the control PSD: the test holds its level once
    /// equalised until its average has this many, and the abort estimate has as many.
    #[serde(default = "d::dof")]
    pub dof: f64,
    /// Least time at the test level once equalised, s (the test may be longer: until the
    /// control PSD has `dof`).
    #[serde(default)]
    pub test_s: f64,
    /// The pre-test identification's level re the test, dB: the loop's response is
    /// measured there before the first drive at the test level is shaped by it.
    #[serde(default = "d::identify_db")]
    pub identify_db: f64,
    /// Frames averaged by the identification.
    #[serde(default = "d::identify_frames")]
    pub identify_frames: u32,
    /// Frames averaged per update of the drive (after two frames of the drive before it).
    #[serde(default = "d::loop_frames")]
    pub loop_frames: u32,
    /// γ: the share of each line's log error corrected per update (0 < γ ≤ 1).
    #[serde(default = "d::gain")]
    pub gain: f64,
    /// A line's drive stays within ± this of its target (the loop's gain there between
    /// −this and +this), dB.
    #[serde(default = "d::max_boost_db")]
    pub max_boost_db: f64,
    /// Not equalised after this many updates at the test level: the test stops
    /// (`random_abort`).
    #[serde(default = "d::max_equalise_updates")]
    pub max_equalise_updates: u32,
    /// The drive is clipped at this many of its standard deviations; the test's commanded
    /// peak is this many of the target's rms.
    #[serde(default = "d::sigma_clip")]
    pub sigma_clip: f64,
    /// Seed of the frames' random phases (the same seed, the same drive).
    #[serde(default = "d::seed")]
    pub seed: u64,
    /// The test passes with at least this share of its lines within ± `tolerance_db`
    /// (and its rms within ± `rms_tolerance`, its dof reached, no trip).
    #[serde(default = "d::pass_share")]
    pub pass_share: f64,
}

mod d {
    pub fn tolerance_db() -> f64 {
        3.0
    }
    pub fn abort_db() -> f64 {
        6.0
    }
    pub fn rms_tolerance() -> f64 {
        0.1
    }
    pub fn rms_abort_db() -> f64 {
        3.0
    }
    pub fn lines() -> u32 {
        400
    }
    pub fn dof() -> f64 {
        120.0
    }
    pub fn identify_db() -> f64 {
        -12.0
    }
    pub fn identify_frames() -> u32 {
        8
    }
    pub fn loop_frames() -> u32 {
        4
    }
    pub fn gain() -> f64 {
        0.5
    }
    pub fn max_boost_db() -> f64 {
        20.0
    }
    pub fn max_equalise_updates() -> u32 {
        12
    }
    pub fn sigma_clip() -> f64 {
        5.0
    }
    pub fn seed() -> u64 {
        1
    }
    pub fn pass_share() -> f64 {
        0.95
    }
}

impl RandomTest {
    /// A test of `profile` with every other setting at its default.
    pub fn new(profile: Vec<PsdBreakpoint>) -> Self {
        Self {
            profile,
            tolerance_db: d::tolerance_db(),
            abort_db: d::abort_db(),
            rms_tolerance: d::rms_tolerance(),
            rms_abort_db: d::rms_abort_db(),
            lines: d::lines(),
            dof: d::dof(),
            test_s: 0.0,
            identify_db: d::identify_db(),
            identify_frames: d::identify_frames(),
            loop_frames: d::loop_frames(),
            gain: d::gain(),
            max_boost_db: d::max_boost_db(),
            max_equalise_updates: d::max_equalise_updates(),
            sigma_clip: d::sigma_clip(),
            seed: d::seed(),
            pass_share: d::pass_share(),
        }
    }

    /// The resolved target PSD, every setting checked (the error names the key).
    pub fn checked_profile(&self) -> Result<Profile, ControllerConfigError> {
        let k = |name: &str| format!("controller.reference.{name}");
        in_range(&k("tolerance_db"), self.tolerance_db, 0.1, 20.0)?;
        in_range(&k("abort_db"), self.abort_db, self.tolerance_db, 40.0)?;
        in_range(&k("rms_tolerance"), self.rms_tolerance, 0.001, 0.5)?;
        in_range(&k("rms_abort_db"), self.rms_abort_db, 0.1, 40.0)?;
        in_range(&k("lines"), f64::from(self.lines), 25.0, 6400.0)?;
        in_range(&k("dof"), self.dof, 2.0, 10_000.0)?;
        in_range(&k("test_s"), self.test_s, 0.0, 1e6)?;
        in_range(&k("identify_db"), self.identify_db, -40.0, 0.0)?;
        in_range(
            &k("identify_frames"),
            f64::from(self.identify_frames),
            1.0,
            1000.0,
        )?;
        in_range(&k("loop_frames"), f64::from(self.loop_frames), 1.0, 1000.0)?;
        in_range(&k("gain"), self.gain, 0.01, 1.0)?;
        in_range(&k("max_boost_db"), self.max_boost_db, 0.0, 40.0)?;
        in_range(
            &k("max_equalise_updates"),
            f64::from(self.max_equalise_updates),
            1.0,
            1e4,
        )?;
        in_range(&k("sigma_clip"), self.sigma_clip, 2.0, 10.0)?;
        in_range(&k("pass_share"), self.pass_share, 0.0, 1.0)?;
        Profile::new(&self.profile)
    }
}

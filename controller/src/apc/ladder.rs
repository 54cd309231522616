//! The start's level ladder of a periodic reference: its configuration
//! ([`LevelLadder`], from `[controller.reference]`) and where a running APC is on it.

/// The ladder a periodic reference starts on, dB re the test level: a pre-test level low
/// enough that a loop amplifying the tone tenfold stays below the test level (−24 dB is
/// 0.063), then 6 dB steps, as seismic and vibration controllers step a test up.
pub const DEFAULT_LEVELS_DB: [f64; 4] = [-24.0, -12.0, -6.0, 0.0];

/// The share of the reference APC's error must be within before the next level.
pub const DEFAULT_LEVEL_TOLERANCE: f64 = 0.05;

/// A step's ramp, s: 2.5 of eq 35's 39 Hz ring times (1/(ζω) = 0.12 s), so that the step
/// rings the mode little and the ring of the first update has mostly decayed (the fit of
/// the blocks after it takes the rest).
pub const DEFAULT_LEVEL_RAMP_S: f64 = 0.3;

/// How a periodic reference starts (with APC on): at the ladder's first level, where APC
/// measures the loop's response at each tone and its first update takes the command through
/// the inverse of that response; each level is left for the next once APC's error is within
/// `tolerance`, and each step is a raised-cosine ramp of `ramp_s`. The table never sees the
/// test level through an uncorrected loop: a loop that amplifies a tone by 3 (eq 35 at
/// 40 Hz) shows it at −24 dB, 0.19 of the test level.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelLadder {
    /// The levels, linear re the test level, ascending, the last 1.
    pub levels: Vec<f64>,
    /// See [`DEFAULT_LEVEL_TOLERANCE`].
    pub tolerance: f64,
    /// See [`DEFAULT_LEVEL_RAMP_S`].
    pub ramp_s: f64,
}

impl LevelLadder {
    /// From dB re the test level: strictly ascending, each ≤ 0 and ≥ −60, the last 0 (or
    /// none: no ladder, `[1.0]`).
    pub fn new(
        levels_db: &[f64],
        tolerance: f64,
    ) -> Result<Self, crate::error::ControllerConfigError> {
        let err =
            |field: String, reason: String| crate::error::ControllerConfigError { field, reason };
        let key = "controller.reference.levels_db";
        if !(tolerance.is_finite() && tolerance > 0.0 && tolerance <= 1.0) {
            return Err(err(
                "controller.reference.level_tolerance".into(),
                format!("{tolerance} must be within (0, 1]"),
            ));
        }
        for (i, db) in levels_db.iter().enumerate() {
            if !(db.is_finite() && (-60.0..=0.0).contains(db)) {
                return Err(err(
                    format!("{key}[{i}]"),
                    format!("{db} must be within [-60, 0] dB"),
                ));
            }
            if i > 0 && *db <= levels_db[i - 1] {
                return Err(err(
                    format!("{key}[{i}]"),
                    format!("{db} must be above the level before it"),
                ));
            }
        }
        if let Some(last) = levels_db.last()
            && *last != 0.0
        {
            return Err(err(
                key.into(),
                format!("the last level is the test's, 0 dB (it is {last})"),
            ));
        }
        let levels = match levels_db {
            [] => vec![1.0],
            l => l.iter().map(|db| 10f64.powf(db / 20.0)).collect(),
        };
        Ok(Self {
            levels,
            tolerance,
            ramp_s: DEFAULT_LEVEL_RAMP_S,
        })
    }

    /// With each step's ramp `ramp_s` long (within [0, 60] s).
    pub fn with_ramp_s(self, ramp_s: f64) -> Result<Self, crate::error::ControllerConfigError> {
        protocol::field::in_range("controller.reference.level_ramp_s", ramp_s, 0.0, 60.0)?;
        Ok(Self { ramp_s, ..self })
    }

    /// The test level at once (no ladder).
    pub fn none() -> Self {
        Self {
            levels: vec![1.0],
            tolerance: 1.0,
            ramp_s: 0.0,
        }
    }
}

/// Where the start's level ladder is: the level (linear re the test level) ramps from
/// `from` to `to` over `ramp_len` cycles from `ramp_start` (a raised cosine).
#[derive(Debug, Clone)]
pub(super) struct Ladder {
    pub(super) levels: Vec<f64>,
    pub(super) tolerance: f64,
    /// A step's ramp, and the wait after the first (γ = 1) update, cycles.
    pub(super) ramp_cycles: u64,
    pub(super) index: usize,
    pub(super) from: f64,
    pub(super) to: f64,
    pub(super) ramp_start: u64,
    pub(super) ramp_len: u64,
    /// The cycle the test level was reached (its ramp's end).
    pub(super) full_cycle: Option<u64>,
}

impl Ladder {
    pub(super) fn new(l: &LevelLadder, period_s: f64) -> Self {
        let first = l.levels.first().copied().unwrap_or(1.0);
        Self {
            levels: l.levels.clone(),
            tolerance: l.tolerance,
            ramp_cycles: (l.ramp_s / period_s).round() as u64,
            index: 0,
            from: first,
            to: first,
            ramp_start: 0,
            ramp_len: 0,
            full_cycle: (l.levels.len() <= 1).then_some(0),
        }
    }

    #[inline]
    pub(super) fn level(&self, k: u64) -> f64 {
        if k >= self.ramp_start + self.ramp_len {
            self.to
        } else if k < self.ramp_start {
            self.from
        } else {
            let u = (k - self.ramp_start) as f64 / self.ramp_len as f64;
            let u = 0.5 * (1.0 - (core::f64::consts::PI * u).cos());
            self.from + (self.to - self.from) * u
        }
    }

    /// Whether cycle `k` is inside a ramp (or the wait after the first update).
    #[inline]
    pub(super) fn ramping(&self, k: u64) -> bool {
        k >= self.ramp_start && k < self.ramp_start + self.ramp_len
    }

    /// Steps up from cycle `k`, if there is a level above.
    pub(super) fn step(&mut self, k: u64) -> bool {
        let Some(&next) = self.levels.get(self.index + 1) else {
            return false;
        };
        self.index += 1;
        self.from = self.to;
        self.to = next;
        self.ramp_start = k;
        self.ramp_len = self.ramp_cycles;
        if self.index + 1 == self.levels.len() {
            self.full_cycle = Some(k + self.ramp_len);
        }
        true
    }

    /// Holds the level from cycle `k` as long as a ramp lasts: the ring a large change of
    /// the command starts decays before anything is measured again.
    pub(super) fn wait(&mut self, k: u64) {
        self.from = self.to;
        self.ramp_start = k;
        self.ramp_len = self.ramp_cycles;
    }
}

/// Where a run's level ladder got to: for the summary (a ladder held below the test level
/// is a test not run at its level, and says so).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LadderReport {
    /// The level at the end, dB re the test level (0: the test level).
    pub final_level_db: f64,
    /// When the test level was reached, s (None: never).
    pub test_level_at_s: Option<f64>,
}

impl LadderReport {
    /// One line for the summary.
    pub fn render(&self) -> String {
        match self.test_level_at_s {
            Some(t) => format!("test level reached at {t:.2} s"),
            None => format!(
                "HELD at {:.1} dB: the test level was never reached (APC's error stayed above \
                 controller.reference.level_tolerance)",
                self.final_level_db
            ),
        }
    }
}

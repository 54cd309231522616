//! The drift of a resonance that ramps: a least-squares line through the tracker's accepted
//! window estimates of the last second, used only when they lie on it.
//!
//! A window estimate lags the peak by the window's half length and the checks that accept
//! it, and after every move of the tones the estimate holds until the new windows agree
//! (0.3–0.5 s). Through a ramp of 1 Hz/s the published estimate so fell 0.45 Hz behind, and
//! up to 0.95 Hz at the end of a hold. With a line the estimate is extrapolated through the
//! hold and advanced by the lag. A step fits no line (its residuals exceed the tolerance),
//! so it is left to the tracker's own re-tracking.
//!
//! A line stands while the estimates cannot say otherwise: through a hold (no estimates),
//! and past one estimate off it (a window still in the transient of a move); newer
//! estimates on it confirm it, and it is read at most [`TREND_MAX_AHEAD_S`] past the last
//! confirmation. It falls when the newest [`TREND_BREAK_POINTS`] estimates are all off it
//! (a step) or when a fit over the span finds the resonance still.

/// Accepted estimates kept (one per hop: 31 ms at a 4 Hz spacing, so 1 s needs 32).
const TREND_LEN: usize = 32;
/// The line is fitted over the accepted estimates of the last this long, s.
pub const TREND_SPAN_S: f64 = 1.0;
/// At least this many points, spanning at least [`TREND_MIN_SPAN_S`].
const TREND_MIN_POINTS: usize = 8;
/// A line breaks when this many newest points are off it.
const TREND_BREAK_POINTS: usize = 2;
/// Shortest span of the points, s.
const TREND_MIN_SPAN_S: f64 = 0.5;
/// Slower drifts are left alone (the window follows them), Hz/s.
const TREND_MIN_SLOPE_HZ_S: f64 = 0.2;
/// How far ahead of the newest point the line is read: the estimates' lag, s. Measured on
/// the 1 Hz/s ramp of eq 35 and the stiffness steps (`--test e2e retracking::`): 0.1 s → 0.59 Hz
/// worst ramp error, 0.15 s → 0.55 Hz, 0.2 and 0.3 s → 0.54 Hz (the ramp's onset, before
/// any line); at 0.3 s the `hydraulic-gentle` stiffness step's settling, which fits a line
/// within the tolerance, overshoots (0.53 s to settle against 0.00 at 0.2 s).
pub const TREND_LAG_S: f64 = 0.2;
/// The line is not read more than this beyond its newest point (plus the lag), s: a hold
/// lasts 0.3–0.5 s; a ramp that stops is not extrapolated far.
pub const TREND_MAX_AHEAD_S: f64 = 0.75;

/// A line through the newest estimates: `hz` at `t_s`, drifting at `slope_hz_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Drift rate, Hz/s.
    pub slope_hz_s: f64,
    /// Time of the newest point, s.
    pub t_s: f64,
    /// The newest point, Hz.
    pub hz: f64,
    /// The newest point that was on the line, s (later ones may confirm it without refitting).
    pub confirmed_s: f64,
}

impl Line {
    /// How far the estimate `(t_s, hz)` lies off the line, Hz.
    fn off(&self, (t_s, hz): (f64, f64)) -> f64 {
        (hz - self.hz - self.slope_hz_s * (t_s - self.t_s)).abs()
    }
}

/// The accepted estimates and the line through them, if they lie on one.
#[derive(Debug, Clone, Copy)]
pub struct Trend {
    points: [(f64, f64); TREND_LEN],
    count: usize,
    line: Option<Line>,
}

impl Default for Trend {
    fn default() -> Self {
        Self {
            points: [(0.0, 0.0); TREND_LEN],
            count: 0,
            line: None,
        }
    }
}

impl Trend {
    /// Adds an accepted estimate `hz` at `t_s`.
    pub fn push(&mut self, t_s: f64, hz: f64) {
        self.points.rotate_left(1);
        self.points[TREND_LEN - 1] = (t_s, hz);
        self.count = (self.count + 1).min(TREND_LEN);
    }

    /// Fits the line through the points of the last [`TREND_SPAN_S`] before `now_s`; keeps it
    /// if every residual is within `tolerance_hz` and it drifts at least
    /// [`TREND_MIN_SLOPE_HZ_S`], else drops it. With too few points to say (a hold after a
    /// move of the tones leaves a gap) the line stands as it was.
    ///
    /// A line that no longer fits stands too unless its newest [`TREND_BREAK_POINTS`] points
    /// are all off it by more than `tolerance_hz`: one outlier (a window still in the
    /// transient of a move) does not break it, a step does.
    pub fn refit(&mut self, now_s: f64, tolerance_hz: f64) {
        match self.fit(now_s, tolerance_hz) {
            Some(Fit::Line(line)) => self.line = Some(line),
            Some(Fit::Still) => self.line = None,
            Some(Fit::Scattered) if self.broken(tolerance_hz) => self.line = None,
            _ => self.confirm(tolerance_hz),
        }
    }

    /// A newest point on the standing line confirms it: it is read on from there.
    fn confirm(&mut self, tolerance_hz: f64) {
        if let (Some(l), Some(p)) = (&mut self.line, self.points.last())
            && self.count > 0
            && p.0 > l.confirmed_s
            && l.off(*p) <= tolerance_hz
        {
            l.confirmed_s = p.0;
        }
    }

    /// The newest points all off the current line.
    fn broken(&self, tolerance_hz: f64) -> bool {
        let Some(l) = self.line else {
            return true;
        };
        self.count >= TREND_BREAK_POINTS
            && self.points[TREND_LEN - TREND_BREAK_POINTS..]
                .iter()
                .all(|p| l.off(*p) > tolerance_hz)
    }

    /// Drops the line (the estimates are not yet trusted).
    pub fn forget(&mut self) {
        self.line = None;
    }

    /// Drops the line and its points (they measured a transient, not the resonance).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// The line, if the estimates lie on one.
    pub fn line(&self) -> Option<Line> {
        self.line
    }

    /// The line read at `now_s` plus the lag, at most [`TREND_MAX_AHEAD_S`] past the newest
    /// point that confirmed it; None without a line.
    pub fn at(&self, now_s: f64) -> Option<f64> {
        self.line.map(|l| {
            let limit = l.confirmed_s - l.t_s + TREND_MAX_AHEAD_S;
            let ahead = (now_s - l.t_s).clamp(0.0, limit) + TREND_LAG_S;
            l.hz + l.slope_hz_s * ahead
        })
    }

    /// None: too few points to say.
    fn fit(&self, now_s: f64, tolerance_hz: f64) -> Option<Fit> {
        let all = &self.points[TREND_LEN - self.count..];
        let pts = &all[all.iter().position(|p| now_s - p.0 <= TREND_SPAN_S)?..];
        let (first, last) = (pts.first()?, *pts.last()?);
        if pts.len() < TREND_MIN_POINTS || last.0 - first.0 < TREND_MIN_SPAN_S {
            return None;
        }
        let (slope, mt, mf) = least_squares(pts);
        let on_line = pts
            .iter()
            .all(|p| (p.1 - mf - slope * (p.0 - mt)).abs() <= tolerance_hz);
        Some(if !on_line {
            Fit::Scattered
        } else if slope.abs() < TREND_MIN_SLOPE_HZ_S {
            Fit::Still
        } else {
            Fit::Line(Line {
                slope_hz_s: slope,
                t_s: last.0,
                hz: last.1,
                confirmed_s: last.0,
            })
        })
    }
}

/// The least-squares line through `pts`: (slope, mean time, mean value).
fn least_squares(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = pts.len() as f64;
    let (mt, mf) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (stt, stf) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt).powi(2), a.1 + (p.0 - mt) * (p.1 - mf))
    });
    (stf / stt, mt, mf)
}

/// What the points of the span say.
enum Fit {
    /// They lie on a line that drifts.
    Line(Line),
    /// They lie on a line too flat to extrapolate: the resonance is still.
    Still,
    /// Some are off any line (a step, an outlier).
    Scattered,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_gives_its_slope_and_a_step_or_a_still_mode_none() {
        let hop = 1.0 / 32.0;
        let mut ramp = Trend::default();
        for k in 0..40 {
            let t = k as f64 * hop;
            ramp.push(t, 39.0 + 1.0 * t + if k % 2 == 0 { 0.05 } else { -0.05 });
        }
        let now = 39.0 * hop;
        ramp.refit(now, 0.4);
        let l = ramp.line().unwrap();
        assert!((l.slope_hz_s - 1.0).abs() < 0.02, "{l:?}");
        // Read through a hold: 0.5 s on, plus the lag.
        let f = ramp.at(now + 0.5).unwrap();
        assert!(
            (f - (39.0 + now + 0.5 + TREND_LAG_S - 0.05)).abs() < 0.05,
            "{f}"
        );
        // Not read beyond TREND_MAX_AHEAD_S.
        assert_eq!(ramp.at(now + 5.0), ramp.at(now + TREND_MAX_AHEAD_S));
        // A 3 Hz step fits no line.
        let mut step = Trend::default();
        for k in 0..40 {
            step.push(k as f64 * hop, if k < 25 { 39.0 } else { 36.0 });
        }
        step.refit(now, 0.4);
        assert!(step.line().is_none());
        // A still mode (noise only) drifts less than the minimum slope.
        let mut still = Trend::default();
        for k in 0..40 {
            still.push(k as f64 * hop, 39.0 + 0.05 * ((k * 7 % 5) as f64 - 2.0));
        }
        still.refit(now, 0.4);
        assert!(still.line().is_none());
        // One outlier does not break the line; two estimates off it (a step) do.
        let mut broken = ramp;
        broken.push(now + hop, 39.0 + now + hop + 0.6);
        broken.refit(now + hop, 0.4);
        assert_eq!(broken.line().map(|l| l.t_s), Some(now));
        broken.push(now + 2.0 * hop, 39.0 + now + 2.0 * hop - 0.05);
        broken.refit(now + 2.0 * hop, 0.4);
        assert!(broken.line().is_some());
        for k in 3..5 {
            broken.push(now + k as f64 * hop, 36.0);
            broken.refit(now + k as f64 * hop, 0.4);
        }
        assert!(broken.line().is_none());
        // Too few points in the span (a hold with no accepted estimate): the line stands.
        ramp.refit(now + 0.6, 0.4);
        assert_eq!(ramp.line(), Some(l));
    }
}

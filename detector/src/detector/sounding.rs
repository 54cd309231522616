//! The other modes during a sine: their trackers sound their tones, quietly, under it.
//!
//! The reference probe follows the mode nearest a steady sine through the response at the
//! sine ([`super::follow`]); a mode elsewhere sees only the sine's leak, a steady tone with
//! nothing to fit. So while the probe follows, every other tracker that found its mode
//! (and whose band does not hold the sine) plays its two tones again, at
//! `sine_tones_rms_m_s2` of band-passed response instead of `target_rms_m_s2`, with the
//! reference guard off (the sine is not in its band) and a narrow notch at the sine in its
//! cascade (the drive's sine, hundreds of times the tones, would leak into the lock-in).
//! Its windows start afresh, its estimate holds until they agree, and its notch follows as
//! during the identification. The controller takes the tones out of the error its
//! amplitude-phase control measures (`shaketable_controller::tone_canceller`).

use protocol::ExcitationPlan;

use super::{Detector, DetectorOutput};
use crate::reference_probe::FREQ_TOL_HZ;
use crate::tracker::{Finding, TrackerSettings};

/// The notch at the sine in a sounding tracker's cascade (ξ of eq 34; as narrow as a
/// scout's tones': the tracker's own tones pass).
pub const SINE_NOTCH_XI: f64 = 0.02;

/// Which trackers sound under which sine.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sounding {
    /// Bit i: tracker i sounds.
    pub(super) mask: u32,
    /// The sine, Hz (NaN: none).
    pub(super) sine_hz: f64,
    /// Bit i: tracker i's amplitude was scaled to the sounding's target.
    pub(super) scaled: u32,
    /// The cycle the probe began following (None: it does not).
    pub(super) following_since: Option<u64>,
}

impl Default for Sounding {
    fn default() -> Self {
        Self {
            mask: 0,
            sine_hz: f64::NAN,
            scaled: 0,
            following_since: None,
        }
    }
}

/// The sounding starts once the probe has followed the sine this long, s, and the
/// reference is on its way to its test level (the drive's `TEST_LEVEL`: a level ladder's
/// last step taken). A sine test's level ladder holds each level for about 0.4 s, and the
/// probe's lock stays through the ladder's last steps (the default bench: from 3.2 s, the
/// last step at 3.95 s); tones started during the ladder slowed APC's convergence on its
/// last levels (eq 35 in `closed_loop`: its test level at 5.375 s against 4.85). 0.8 s
/// starts them at 4.0 s on the default bench, with APC's blocks of a tone's first 0.1 s
/// left out of its fits (`shaketable_controller::tone_canceller::SETTLE_S`); 0.3 s, with
/// the last step: error max from 4.5 s 2.3× the silent run's.
pub const SOUND_AFTER_S: f64 = 0.8;

impl Detector {
    /// The trackers that should sound at `cycle`, and the sine: with the reference on its
    /// way to its test level or at it (`test_level`: a level ladder's last step taken, or
    /// no ladder) and the probe following one mode at a steady sine for [`SOUND_AFTER_S`],
    /// every other that found its mode and whose band does not hold the sine.
    fn wanted_sounding(&self, cycle: u64, test_level: bool) -> Sounding {
        let quiet = Sounding {
            scaled: self.sounding.scaled,
            following_since: self.sounding.following_since,
            ..Sounding::default()
        };
        if self.cfg.sine_tones_rms_m_s2 <= 0.0 || !test_level {
            return quiet;
        }
        let Some((followed, f_hz)) = self.following() else {
            return quiet;
        };
        let long_enough = self.sounding.following_since.is_some_and(|c| {
            cycle.saturating_sub(c) as f64 * self.settings.period_s >= SOUND_AFTER_S
        });
        if !long_enough {
            return quiet;
        }
        let mask = self
            .trackers
            .iter()
            .enumerate()
            .filter(|(i, t)| *i != followed && t.finding() == Finding::Found && !t.in_band(f_hz))
            .fold(0u32, |m, (i, _)| m | (1 << i));
        Sounding {
            mask,
            sine_hz: f_hz,
            ..quiet
        }
    }

    /// After a probe hop: starts or stops the sounding; the plan if it changed.
    #[cold]
    #[inline(never)]
    pub(super) fn update_sounding(
        &mut self,
        cycle: u64,
        test_level: bool,
    ) -> Option<ExcitationPlan> {
        // How long the probe has followed this sine.
        let since = self.sounding.following_since;
        self.sounding.following_since = self.following().map(|_| since.unwrap_or(cycle));
        let want = self.wanted_sounding(cycle, test_level);
        let now = self.sounding;
        let same_sine = (want.sine_hz - now.sine_hz).abs() <= FREQ_TOL_HZ;
        if want.mask == now.mask && (want.mask == 0 || same_sine) {
            return None;
        }
        // A tracker that starts (or whose sine changed) measures afresh.
        let restart = if same_sine {
            want.mask & !now.mask
        } else {
            want.mask
        };
        // The first time a tracker sounds, its amplitude goes from the identification's
        // target to the sounding's; afterwards its amplitude control keeps it.
        let scale = self.cfg.sine_tones_rms_m_s2 / self.cfg.target_rms_m_s2.max(1e-12);
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if restart & (1 << i) != 0 {
                let first = now.scaled & (1 << i) == 0;
                t.resume(cycle + 1, if first { scale } else { 1.0 });
            }
        }
        self.sounding = Sounding {
            scaled: now.scaled | restart,
            ..want
        };
        self.update_cascade();
        Some(self.plan(cycle + 1))
    }

    /// The settings a sounding tracker measures with.
    fn sounding_settings(&self) -> TrackerSettings {
        TrackerSettings {
            target_rms_m_s2: self.cfg.sine_tones_rms_m_s2,
            reference_guard_m_s2: f64::INFINITY,
            ..self.settings
        }
    }

    /// The steps until a sounding tracker may end a block (None: none sounds), for the
    /// silent horizon.
    pub(super) fn sounding_steps_to_block_end(&self) -> Option<u64> {
        let mask = self.sounding.mask;
        self.trackers
            .iter()
            .enumerate()
            .filter(|(i, _)| mask & (1 << i) != 0)
            .map(|(_, t)| t.steps_to_block_end())
            .min()
    }

    /// One cycle of the sounding trackers: as during the identification, among themselves.
    #[inline]
    pub(super) fn step_sounding(
        &mut self,
        cycle: u64,
        signal: f64,
        reference: f64,
        drive: f64,
    ) -> DetectorOutput {
        let mask = self.sounding.mask;
        if mask == 0 {
            return DetectorOutput::default();
        }
        let mut ended = 0u32;
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if mask & (1 << i) != 0 && t.step(signal, reference, drive) {
                ended |= 1 << i;
            }
        }
        if ended == 0 {
            return DetectorOutput::default();
        }
        self.end_sounding_hops(cycle, ended)
    }

    #[cold]
    #[inline(never)]
    fn end_sounding_hops(&mut self, cycle: u64, ended: u32) -> DetectorOutput {
        let settings = self.sounding_settings();
        let mask = self.sounding.mask;
        let (mut moved, mut jumps) = (false, 0u32);
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if ended & (1 << i) != 0 {
                moved |= t.end_block(&settings);
                if t.take_jump() {
                    jumps |= 1 << i;
                }
                // Under the sine the tones are quiet and the windows read a step of their own
                // mode the wrong way first (eq 35's second, a step up at 5.1 s: 65.66 and
                // 64.69 Hz for 0.5 s): while its own windows change in a burst the tracker
                // keeps its estimate. And no drift line: one fitted through a step's reads
                // carried the notch 1 Hz past the new peak (a step at 4.3 s).
                if t.window_burst() > 0.0 {
                    t.undo_hop();
                }
                t.drop_trend();
            }
        }
        self.after_hops(ended, jumps, mask);
        if moved {
            self.update_cascade();
        }
        DetectorOutput {
            plan: moved.then(|| self.plan(cycle + 1)),
            notch_set: self.publish(cycle),
        }
    }
}

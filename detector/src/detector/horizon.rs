//! The detector's silent horizon: how many of the coming cycles cannot give a notch set or
//! an excitation plan.
//!
//! Everything [`Detector::step`] publishes comes from a counter running out: a tracker's or
//! a scout's block ([`Tracker::steps_to_block_end`]), the drift check of a tracker on a
//! drift line, the end of the excitation, the reference probe's hop, a sounding tracker's
//! block, a band probe's hop, an injected fault's time. Each counts down one per step and
//! only the step that empties it can publish, so the smallest count bounds the steps that
//! publish nothing. Lockstep uses it: a set from
//! cycle j takes effect at j + 1, so while the detector is silent the controller may run
//! ahead of it with every set that takes effect already in its queue, bit for bit as if it
//! waited each cycle.

use super::Detector;
use crate::tracker::Tracker;

/// The longest horizon announced, cycles: the samples the controller may run ahead of the
/// detector stay well inside the tap's buffer (4 096) with the lockstep lead beside them.
pub const MAX_SILENT_CYCLES: u64 = 1024;

impl Detector {
    /// How many steps from cycle `next_cycle` on publish nothing, at most
    /// [`MAX_SILENT_CYCLES`] (0: the next step may publish). Steps fed a non-finite input
    /// publish nothing and count nothing down, so they only lengthen the silence.
    pub fn silent_cycles(&self, next_cycle: u64) -> u64 {
        // A counter whose n-th step from now may publish: n − 1 silent steps.
        let before = |steps: u64| steps.saturating_sub(1);
        let mut silent = MAX_SILENT_CYCLES;
        if let Some(&(at, _)) = self.faults.get(self.next_fault) {
            silent = silent.min(at.saturating_sub(next_cycle));
        }
        if next_cycle < self.excite_until_cycle {
            // The plan that ends the tones comes from cycle excite_until − 1.
            silent = silent.min(self.excite_until_cycle - 1 - next_cycle);
            let scouting = self
                .scouts
                .iter()
                .filter(|s| !s.resting)
                .map(|s| &s.tracker);
            for t in self.trackers.iter().chain(scouting) {
                silent = silent.min(before(t.steps_to_block_end()));
            }
            if self.trackers.iter().any(Tracker::extrapolating) {
                silent = silent.min(before(self.drift_check_left));
            }
        } else {
            if let Some(fw) = &self.follower {
                silent = silent.min(before(fw.probe.steps_to_hop_end()));
            }
            // A sounding tracker's block and a band probe's hop can publish too (the
            // pipeline's lockstep run, whose bench sounds under its sine, equals `sim`'s
            // bit for bit only with them).
            if let Some(n) = self.sounding_steps_to_block_end() {
                silent = silent.min(before(n));
            }
            if self.cfg.broadband_probe
                && let Some(n) = self.bands.steps_to_hop_end()
            {
                silent = silent.min(before(n));
            }
        }
        silent
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DetectorConfig;
    use crate::detector::DetectorInput;

    /// Runs `cfg` on a resonant response to its own tones for `cycles` and checks at every
    /// cycle that the horizon it announced held: no step inside it published anything.
    /// Returns (steps that published, mean horizon).
    fn horizon_holds(cfg: &DetectorConfig, cycles: u64) -> (u64, f64) {
        let rate_hz = 2000.0;
        let mut det = Detector::new(cfg, rate_hz).unwrap();
        // A lightly damped 2nd-order mode at 40 Hz (bilinear biquad) driven by the tones,
        // and a 20 Hz reference sine once the tones end: any input exercises the counters.
        let (w, zeta) = (2.0 * core::f64::consts::PI * 40.0 / rate_hz, 0.02);
        let (mut y1, mut y2, mut u1) = (0.0f64, 0.0f64, 0.0f64);
        let mut plan = det.initial_plan();
        let mut silent_until = 0u64; // steps below this must publish nothing
        let (mut published, mut sum) = (0u64, 0u64);
        for k in 0..cycles {
            let t = k as f64 / rate_hz;
            let reference = 0.5 * (2.0 * core::f64::consts::PI * 20.0 * t).sin();
            let tones: f64 = plan.components[..plan.count as usize]
                .iter()
                .map(|c| {
                    let n = k.saturating_sub(plan.effective_cycle) as f64;
                    c.amplitude
                        * (2.0 * core::f64::consts::PI * c.f_hz * n / rate_hz + c.phase_rad).cos()
                })
                .sum();
            let drive = tones + 0.1 * reference;
            let y = 2.0 * (1.0 - zeta * w) * y1 - (1.0 - 2.0 * zeta * w) * y2 + w * w * u1;
            (y2, y1, u1) = (y1, y, drive);
            let out = det.step(
                k,
                &DetectorInput {
                    acceleration_m_s2: reference + y,
                    reference_m_s2: reference,
                    drive,
                    test_level: true,
                },
            );
            let emitted = out.notch_set.is_some() || out.plan.is_some();
            assert!(
                !emitted || k >= silent_until,
                "cycle {k} published inside the horizon (silent until {silent_until})"
            );
            if let Some(p) = out.plan {
                plan = p;
            }
            published += u64::from(emitted);
            let s = det.silent_cycles(k + 1);
            sum += s;
            silent_until = k + 1 + s;
        }
        (published, sum as f64 / cycles as f64)
    }

    #[test]
    fn no_step_inside_the_announced_horizon_publishes() {
        // The tones for 3 s, then the reference probe on the sine; with scouts in a search
        // band and an injected fault as well.
        let mut cfg = DetectorConfig {
            excite_until_s: 3.0,
            ..DetectorConfig::default()
        };
        let (published, mean) = horizon_holds(&cfg, 12_000);
        // It published, and its horizon was not the trivial 0 that would make this vacuous.
        assert!(published >= 3, "{published} outputs");
        assert!(mean > 20.0, "mean horizon {mean:.1} cycles");
        cfg.search = vec![toml::from_str("lo_hz = 44.0\nhi_hz = 58.0").unwrap()];
        cfg.faults = vec![toml::from_str("at_s = 1.2\nkind = \"nan\"").unwrap()];
        let (published, mean) = horizon_holds(&cfg, 12_000);
        assert!(published >= 3, "{published} outputs with scouts");
        assert!(mean > 5.0, "mean horizon {mean:.1} cycles with scouts");
    }
}

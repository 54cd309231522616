//! What the detector sends the controller: the excitation plan (eq 23), the cascade of
//! notches its trackers see each other through, and the notch sets (eqs 33–34), published
//! only when an estimate moved by more than a threshold.

use protocol::{ExcitationPlan, MAX_NOTCHES, NotchSet};

use super::{Detector, sounding};
use crate::design::notch_eq34;
use crate::fir_lms::hz_to_lambda;
use crate::tracker::{CASCADE_XI, Finding, SCOUT_TONE_XI, Tracker};

impl Detector {
    /// Tracker in section s plays components 2s and 2s + 1; scout k, 2·[`MAX_NOTCHES`] + 2k
    /// and the next (a resting one at amplitude 0). A slot keeps its component's running
    /// phase across plans, so the tones of the others do not jump when one comes or goes.
    pub(super) fn plan(&self, effective_cycle: u64) -> ExcitationPlan {
        let mut plan = ExcitationPlan {
            effective_cycle,
            ..ExcitationPlan::default()
        };
        // After the tones, only the trackers that sound under a sine play ([`sounding`]).
        let after = effective_cycle >= self.excite_until_cycle;
        if after && self.sounding.mask == 0 {
            return plan;
        }
        for (i, (slot, t)) in self.slotted().enumerate() {
            let tones = &mut plan.components[2 * slot..2 * slot + 2];
            t.comb(tones);
            let silent = (!self.scouts.is_empty() && t.finding() == Finding::Nothing)
                || (after && self.sounding.mask & (1 << i) == 0);
            if silent {
                tones.iter_mut().for_each(|c| c.amplitude = 0.0);
            }
        }
        plan.count = (2 * self.section_count()) as u32;
        if after {
            return plan;
        }
        for (k, sc) in self.scouts.iter().enumerate() {
            let at = 2 * (MAX_NOTCHES + k);
            let tones = &mut plan.components[at..at + 2];
            sc.tracker.comb(tones);
            if sc.resting {
                tones.iter_mut().for_each(|c| c.amplitude = 0.0);
            }
            plan.count = (at + 2) as u32;
        }
        plan
    }

    /// Gives every tracker wide notches at the tone centres of the nearest
    /// [`MAX_NOTCHES`] − 1 other trackers and narrow ones at every waking scout's two tones;
    /// every waking scout, wide notches at the centres of the nearest [`MAX_NOTCHES`] others.
    pub(super) fn update_cascade(&mut self) {
        let period = self.settings.period_s;
        const ALL: usize = MAX_NOTCHES + crate::scout::MAX_SCOUTS;
        let mut centres = [f64::NAN; ALL];
        let mut scout_tones = [(0.0, SCOUT_TONE_XI); 2 * crate::scout::MAX_SCOUTS];
        let mut n = 0;
        let mut m = 0;
        for t in &self.trackers {
            centres[n] = t.centre_hz();
            n += 1;
        }
        let trackers = n;
        for sc in self.scouts.iter().filter(|s| !s.resting) {
            centres[n] = sc.tracker.centre_hz();
            n += 1;
            let mut comb = [protocol::ExcitationComponent::default(); 2];
            sc.tracker.comb(&mut comb);
            for c in comb {
                scout_tones[m].0 = c.f_hz;
                m += 1;
            }
        }
        let centres = &centres[..n];
        let scout_tones = &scout_tones[..m];
        let awake = self.scouts.iter_mut().filter(|s| !s.resting);
        for (i, t) in self
            .trackers
            .iter_mut()
            .chain(awake.map(|s| &mut s.tracker))
            .enumerate()
        {
            let own = centres[i];
            // A tracker: the other trackers only (the scouts' tones come after); a scout:
            // everyone else.
            let pool = if i < trackers {
                &centres[..trackers]
            } else {
                centres
            };
            let mut others = [0.0; ALL];
            let mut k = 0;
            for (j, c) in pool.iter().enumerate() {
                if j != i {
                    others[k] = *c;
                    k += 1;
                }
            }
            let others = &mut others[..k];
            others.sort_by(|a, b| (a - own).abs().total_cmp(&(b - own).abs()));
            let nearest = &mut others[..k.min(MAX_NOTCHES)];
            nearest.sort_by(f64::total_cmp);
            let mut notches = [(0.0, CASCADE_XI); crate::tracker::MAX_PRE];
            let mut q = 0;
            for c in nearest.iter() {
                notches[q].0 = *c;
                q += 1;
            }
            if i < trackers {
                for tone in scout_tones {
                    notches[q] = *tone;
                    q += 1;
                }
                if self.sounding.mask & (1 << i) != 0 && q < notches.len() {
                    notches[q] = (self.sounding.sine_hz, sounding::SINE_NOTCH_XI);
                    q += 1;
                }
            }
            t.set_cascade(&notches[..q], period);
        }
    }

    /// The notch set for the current estimates, effective at `cycle`: a section with no
    /// tracker is a pass-through.
    ///
    /// A released tracker's section becomes the same notch at depth 1 (eq 34 with a = 1 is
    /// H = 1 exactly: α₂ = 1, α₁ = β₁, α₀ = β₀), not the identity section: the output then
    /// changes by (ξ r Δa / D)(x₀ − x₂) at the switch (a of its depth, r = sin ω_c T), and
    /// the notch's state decays into the pass-through at the notch's own rate, where the
    /// identity section would step the drive by the whole component the notch removed
    /// (`cargo test --release -p shaketable-tests --test e2e new_mode::a_section_switches`).
    pub fn notch_set(&self, effective_cycle: u64) -> NotchSet {
        let mut set = NotchSet {
            effective_cycle,
            sequence: self.sequence,
            count: self.section_count() as u32,
            ..NotchSet::default()
        };
        for (slot, lambda) in self.released_lambda.iter().enumerate() {
            if lambda.is_finite() {
                set.sections[slot] = notch_eq34(*lambda, self.cfg.notch.xi, 1.0);
            }
        }
        let mut zeta = [None; protocol::MAX_NOTCHES];
        if self.cfg.notch.depth_from_damping {
            for (slot, t) in self.slotted() {
                zeta[slot] = t.mode_fit().map(|m| m.zeta);
            }
        }
        for (slot, f_hz) in self.sections_hz() {
            let lambda = hz_to_lambda(f_hz, self.settings.period_s);
            let depth = self.cfg.notch.depth_for(zeta[slot]);
            set.sections[slot] = notch_eq34(lambda, self.cfg.notch.xi, depth);
            set.centre_hz[slot] = f_hz;
        }
        set
    }

    /// Publishes a notch set effective at `cycle + 1` if an estimate moved by more than
    /// `publish_threshold_hz` (or a mode came or went), warm-up is over and the last set
    /// is `min_publish_interval_s` old.
    pub(super) fn publish(&mut self, cycle: u64) -> Option<NotchSet> {
        let interval_ok = self.last_publish_cycle.is_none_or(|last| {
            (cycle - last) as f64 * self.settings.period_s >= self.cfg.min_publish_interval_s
        });
        let changed = self.slots_changed
            || self.sections_hz().any(|(slot, f)| {
                let moved = (f - self.published_hz[slot]).abs();
                moved.is_nan() || moved > self.cfg.publish_threshold_hz
            });
        if self.blocks >= self.cfg.warmup_blocks && interval_ok && changed {
            self.sequence += 1;
            self.slots_changed = false;
            // The windows keep sliding under a new set: the tones enter after the notches,
            // and the ratio of response to drive at them is the plant's whatever the loop.
            let mut published = self.published_hz;
            for (slot, f) in self.sections_hz() {
                published[slot] = f;
            }
            self.published_hz = published;
            self.last_publish_cycle = Some(cycle);
            return Some(self.notch_set(cycle + 1));
        }
        None
    }

    /// Between hops: every [`DRIFT_CHECK_S`], a set if a tracker on a drift line moved.
    #[cold]
    #[inline(never)]
    pub(super) fn publish_drift(&mut self, cycle: u64) -> Option<NotchSet> {
        self.drift_check_left = self.drift_check_cycles;
        if self.trackers.iter().any(Tracker::extrapolating) {
            self.publish(cycle)
        } else {
            None
        }
    }
}

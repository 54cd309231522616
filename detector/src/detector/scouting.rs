//! The scouts of `[[detector.search]]` inside the detector: their windows judged, the
//! sections they take and free, when they rest, and a tracker's band handed over to them.

use protocol::MAX_NOTCHES;

use super::Detector;
use crate::fir_lms::hz_to_lambda;
use crate::scout::{Judgement, Scout};
use crate::tracker::{Finding, Tracker, TrackerSettings};

impl Detector {
    /// The scouts whose hop ended (bit k: scout k): their windows judged; a mode one finds
    /// gets a free notch section, one that fades frees its section. Returns true if the
    /// plan changed.
    #[cold]
    #[inline(never)]
    pub(super) fn scout(&mut self, ended: u32) -> bool {
        let mut replan = false;
        // While a tracker's band is handed over (it found nothing), a scout plays no louder
        // than the loudest tracker did: its amplitude follows its band's response through
        // its cascade, whose wide notches at the other scouts' centres hide most of what
        // its tones excite, and the band may hold a resonance no notch holds yet
        // (`hydraulic`, eq 35's trackers handing over to a 55–95 Hz band: the 60 and
        // 70 Hz scouts climbed to 6.6e-4, 10× the trackers', and the table's 84 Hz mode
        // rang 1.05 m/s²; capped, 0.24 m/s²).
        let (floor, mut ceiling) = self.settings.amplitude_range;
        if self
            .trackers
            .iter()
            .any(|t| t.finding() == Finding::Nothing)
        {
            let loudest = self
                .trackers
                .iter()
                .map(Tracker::amplitude)
                .fold(0.0, f64::max);
            ceiling = ceiling.min(loudest.max(floor));
        }
        let scouting = TrackerSettings {
            target_rms_m_s2: crate::scout::TARGET_FRACTION * self.settings.target_rms_m_s2,
            amplitude_range: (floor, ceiling),
            ..self.settings
        };
        for k in 0..self.scouts.len() {
            if ended & (1 << k) == 0 {
                continue;
            }
            let hop = self.scouts[k].tracker.scan_hop(&scouting);
            replan |= hop.replan;
            // Every other mode tracked or held.
            let mut others = [f64::NAN; MAX_NOTCHES];
            let mut n = 0;
            for (slot, f) in self.sections_hz() {
                if self.scout_slots[k] != Some(slot) && n < MAX_NOTCHES {
                    others[n] = f;
                    n += 1;
                }
            }
            let free = (0..MAX_NOTCHES)
                .find(|s| !self.slots.contains(s) && !self.scout_slots.contains(&Some(*s)));
            let band = &self.cfg.search[self.scouts[k].band];
            match self.scouts[k].judge(hop.response, band, &others[..n], free.is_some()) {
                Judgement::Found(_) => {
                    // (judge holds only with a free section)
                    let Some(slot) = free else { continue };
                    self.scout_slots[k] = Some(slot);
                    self.released_lambda[slot] = f64::NAN;
                    self.slots_changed = true;
                }
                Judgement::Lost => {
                    if let Some(slot) = self.scout_slots[k].take() {
                        let last = self.published_hz[slot];
                        self.released_lambda[slot] = hz_to_lambda(last, self.settings.period_s);
                        self.published_hz[slot] = f64::NAN;
                        self.slots_changed = true;
                    }
                }
                Judgement::Nothing | Judgement::Holding(_) => {}
            }
        }
        replan | self.rest_scouts()
    }

    /// Puts the scouts near a tracked estimate to rest (all of them while a tracker is
    /// cold) and wakes the others. Returns true
    /// if any changed.
    pub(super) fn rest_scouts(&mut self) -> bool {
        // A tracker that found nothing rests no scout: its band is theirs.
        let mut estimates = [f64::NAN; MAX_NOTCHES];
        for (e, t) in estimates.iter_mut().zip(&self.trackers) {
            if t.finding() != Finding::Nothing {
                *e = t.estimate_hz();
            }
        }
        let n = self.trackers.len();
        // The scouts start once every tracker is calibrated: a scout's tones beside a
        // tracker's cold calibration skewed it (eq 35's first mode calibrated at +0.35 Hz
        // with the scouts of a 44–58 Hz band beside it, and sat 0.38 Hz low).
        // (At most for SCOUT_WAIT_S: a tracker that never moves its tones never calibrates.)
        // (A tracker that found nothing never calibrates, and waits for no one.)
        let cold = self
            .trackers
            .iter()
            .any(|t| !t.calibrated() && t.finding() != Finding::Nothing)
            && self
                .trackers
                .first()
                .is_some_and(|t| t.elapsed_s() < crate::scout::SCOUT_WAIT_S);
        let mut changed = false;
        for sc in self.scouts.iter_mut() {
            let spacing = self.cfg.search[sc.band].spacing_hz;
            if sc.rest_if_near(&estimates[..n], spacing, cold) {
                changed = true;
                if !sc.resting {
                    // Waking, from the amplitude the nearest tracker learned, at the
                    // scouts' fraction of its target: the ramp from the initial amplitude
                    // (a restart per 4×) took 0.5 s, most of what is left of the tones
                    // when a tracker hands its band over.
                    let c = sc.tracker.centre_hz();
                    let learned = self
                        .trackers
                        .iter()
                        .min_by(|a, b| {
                            (a.centre_hz() - c)
                                .abs()
                                .total_cmp(&(b.centre_hz() - c).abs())
                        })
                        .map_or(self.cfg.initial_amplitude, |t| {
                            (crate::scout::TARGET_FRACTION * t.amplitude())
                                .max(self.cfg.initial_amplitude)
                        });
                    let band = &self.cfg.search[sc.band];
                    *sc = Scout::new(band, sc.band, sc.position, &self.settings, learned);
                }
            }
        }
        changed
    }
}

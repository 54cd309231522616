//! The random test's work spread over the cycles of a hop: an update of the drive (three
//! passes over the lines) and the next frame's amplitudes and phases, `CHUNK` lines a cycle
//! ([module docs](super)).

use super::{C, MAX_STEP, RandomControl, RandomPhase, SMOOTH};

/// An update of the drive in progress: pass 0 the loop's gain per line, pass 1 each line's
/// step and the power it predicts, pass 2 the steps scaled and applied.
#[derive(Debug, Clone, Copy)]
pub(super) struct Update {
    pub(super) identify: bool,
    pub(super) drive_level: f64,
    pub(super) gamma: f64,
    pub(super) measured: f64,
    pub(super) predicted: f64,
    pub(super) pass: u8,
    pub(super) cursor: usize,
}

/// The work spread over the cycles of a hop.
#[derive(Debug, Clone, Copy)]
pub(super) enum Job {
    /// An update of the drive.
    Update(Update),
    /// The next frame's amplitudes and phases, from line `cursor` on.
    Coeffs { cursor: usize, var: f64 },
    /// The next frame is made.
    Ready,
}

impl RandomControl {
    /// Does the deferred work to its end (at construction).
    pub(super) fn finish_work(&mut self) {
        while !matches!(self.job, Job::Ready) {
            self.work(usize::MAX);
        }
    }

    /// Finishes the next frame's amplitudes if they are being made (a hop too short for
    /// them), not an update.
    pub(super) fn finish_coeffs(&mut self) {
        if matches!(self.job, Job::Coeffs { .. }) {
            self.finish_work();
        }
    }

    /// Advances the deferred work by `lines` lines: the update first (three passes), then
    /// the next frame's amplitudes and phases.
    pub(super) fn work(&mut self, lines: usize) {
        let n = self.target.len();
        match self.job {
            Job::Ready => {}
            Job::Update(mut u) => {
                let end = u.cursor.saturating_add(lines).min(n);
                match u.pass {
                    0 => {
                        for i in u.cursor..end {
                            self.h2[i] = self.avg[i] / (u.drive_level * self.drive_psd[i]);
                        }
                    }
                    1 => {
                        for i in u.cursor..end {
                            let h2 = SMOOTH[0] * self.h2[i.saturating_sub(1)]
                                + SMOOTH[1] * self.h2[i]
                                + SMOOTH[0] * self.h2[(i + 1).min(n - 1)];
                            let control = h2 * self.drive_psd[i];
                            let q = if control > 0.0 {
                                (self.target[i] / control).powf(u.gamma)
                            } else {
                                MAX_STEP
                            };
                            // The identification takes the whole step; an update at most
                            // 3 dB per line.
                            let q = if u.identify {
                                q
                            } else {
                                q.clamp(1.0 / MAX_STEP, MAX_STEP)
                            };
                            u.predicted += q * if u.identify {
                                control
                            } else {
                                self.target[i] * u.measured / self.target_power
                            };
                            self.q[i] = q;
                        }
                    }
                    _ => {
                        let aim = self.target_power.powf(u.gamma) * u.measured.powf(1.0 - u.gamma);
                        let norm = if u.predicted > 0.0 {
                            aim / u.predicted
                        } else {
                            1.0
                        };
                        let boost = 10f64.powf(self.test.max_boost_db / 10.0);
                        for i in u.cursor..end {
                            let q = self.q[i] * norm;
                            let q = if u.identify {
                                q
                            } else {
                                q.clamp(1.0 / MAX_STEP, MAX_STEP)
                            };
                            let t = self.target[i];
                            self.drive_psd[i] = (self.drive_psd[i] * q).clamp(t / boost, t * boost);
                        }
                    }
                }
                u.cursor = end;
                if end < n {
                    self.job = Job::Update(u);
                } else if u.pass < 2 {
                    u.pass += 1;
                    u.cursor = 0;
                    self.job = Job::Update(u);
                } else {
                    if u.identify {
                        self.level = 1.0;
                        self.phase = RandomPhase::Equalise;
                    }
                    self.job = Job::Coeffs {
                        cursor: 0,
                        var: 0.0,
                    };
                }
            }
            Job::Coeffs { cursor, mut var } => {
                let end = cursor.saturating_add(lines).min(n);
                let live = self.abort.is_none() && self.phase != RandomPhase::Ending;
                for i in cursor..end {
                    let u = (dsp::spectral_matching::splitmix(&mut self.phase_state) >> 11) as f64
                        / (1u64 << 53) as f64;
                    let a = if live {
                        (2.0 * self.drive_psd[i] * self.level * self.df_hz).sqrt()
                    } else {
                        0.0
                    };
                    var += 0.5 * a * a;
                    self.c_next[i] = C::from_polar(a, core::f64::consts::TAU * u);
                }
                if end < n {
                    self.job = Job::Coeffs { cursor: end, var };
                } else {
                    self.var_next = var;
                    self.next_at_test_level = live && self.phase != RandomPhase::Identify;
                    self.job = Job::Ready;
                }
            }
        }
    }

    /// The test stops or ends: the next frame is silent, so the drive fades out within a
    /// hop (the work in progress is dropped).
    pub(super) fn silence_next(&mut self) {
        self.c_next.iter_mut().for_each(|c| *c = C::new(0.0, 0.0));
        self.var_next = 0.0;
        self.next_at_test_level = false;
        self.job = Job::Ready;
    }
}

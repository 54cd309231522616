//! A neighbour's step, seen while it is under way.
//!
//! When one mode steps, every tracker's window that holds the step reads it: the stepping
//! mode's own tracker the most, the others through the step's ring leaking into their bands
//! ([`crate::tracker`]'s neighbour rule undoes two windows once the stepping tracker's
//! window jumps). Before that jump is seen (eq 35, reference off, a 3 Hz step of the first
//! mode: 0.22 s after the step) the second tracker's windows had already taken its estimate
//! 0.48 Hz down or 0.61 Hz up. A step shows much sooner in how far each window's response at
//! the tones moves from the previous window's ([`Tracker::window_change`]): 1 % in both
//! trackers in the window that holds one hop of the step, then 4.5 / 11 / 17 % in the
//! stepping tracker's against 2.5 / 2.9 / 2.1 % in the other's (0.02–0.2 % when steady). A
//! tracker whose window changed less than a neighbour's that is changing
//! ([`CHANGING_WINDOW`]) keeps the estimate it had before the hop.

use super::Detector;

impl Detector {
    /// The neighbour rules after the hops of `ended` (bits) among the trackers of
    /// `among` (those that measure now): a tracker whose window jumped makes the others
    /// undo their windows that hold its step ([`crate::tracker::Tracker::neighbour_jumped`]); otherwise
    /// each that ended a hop keeps its estimate while another's window changes more
    /// ([`Self::hold_for_changing_neighbours`]).
    pub(super) fn after_hops(&mut self, ended: u32, jumps: u32, among: u32) {
        if jumps != 0 {
            for (i, t) in self.trackers.iter_mut().enumerate() {
                if among & (1 << i) != 0 && jumps & !(1 << i) != 0 {
                    t.neighbour_jumped();
                }
            }
        } else {
            self.hold_for_changing_neighbours(ended, among);
        }
    }

    /// For each tracker that ended a hop (bits of `ended`): if another tracker of `among`
    /// has a window changing more than its own, the hop measured that neighbour's step,
    /// not this mode ([`crate::tracker::Tracker::undo_hop`]).
    fn hold_for_changing_neighbours(&mut self, ended: u32, among: u32) {
        let n = self.trackers.len();
        for i in (0..n).filter(|i| ended & (1 << i) != 0) {
            let own = self.trackers[i].window_change();
            let neighbour = (0..n)
                .filter(|&j| j != i && among & (1 << j) != 0)
                .map(|j| self.trackers[j].window_burst())
                .fold(0.0, f64::max);
            if neighbour > own {
                self.trackers[i].undo_hop();
            }
        }
    }
}

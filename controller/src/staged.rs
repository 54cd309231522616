//! The detector's outputs waiting for their effective cycle: a fixed ring in arrival order,
//! no allocation. In lockstep a set derived from cycle k takes effect at k +
//! `lockstep_detector_lead_cycles`, so several may be in flight at once; each is applied at
//! its own cycle, none overwrites another still waiting.

/// Up to `N` items of `T`, oldest first.
#[derive(Debug, Clone)]
pub struct Staged<T: Copy + Default, const N: usize> {
    items: [T; N],
    head: usize,
    len: usize,
}

impl<T: Copy + Default, const N: usize> Default for Staged<T, N> {
    fn default() -> Self {
        Self {
            items: [T::default(); N],
            head: 0,
            len: 0,
        }
    }
}

impl<T: Copy + Default, const N: usize> Staged<T, N> {
    /// Stages `item` behind the others. Full (N waiting, more than a detector publishes
    /// within any lead), the newest waiting item is replaced: the latest wins, as a single
    /// staging slot behaves.
    #[inline]
    pub fn push(&mut self, item: T) {
        if self.len == N {
            self.items[(self.head + N - 1) % N] = item;
        } else {
            self.items[(self.head + self.len) % N] = item;
            self.len += 1;
        }
    }

    /// The oldest item, if `due` says it has come; removed.
    #[inline]
    pub fn pop_due(&mut self, due: impl Fn(&T) -> bool) -> Option<T> {
        if self.len == 0 || !due(&self.items[self.head]) {
            return None;
        }
        let item = self.items[self.head];
        self.head = (self.head + 1) % N;
        self.len -= 1;
        Some(item)
    }

    /// How many wait.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_item_comes_out_at_its_own_cycle_in_arrival_order() {
        let mut s = Staged::<u64, 4>::default();
        for at in [10, 20, 30] {
            s.push(at);
        }
        let due = |k: u64| move |at: &u64| *at <= k;
        assert_eq!(s.pop_due(due(9)), None);
        assert_eq!(s.pop_due(due(10)), Some(10));
        assert_eq!(s.pop_due(due(10)), None);
        assert_eq!(s.pop_due(due(35)), Some(20));
        assert_eq!(s.pop_due(due(35)), Some(30));
        assert!(s.is_empty());
    }

    #[test]
    fn a_full_ring_keeps_the_oldest_and_the_latest() {
        let mut s = Staged::<u64, 3>::default();
        for at in 1..=5 {
            s.push(at);
        }
        assert_eq!(s.len(), 3);
        let all: Vec<_> = std::iter::from_fn(|| s.pop_due(|_| true)).collect();
        assert_eq!(all, [1, 2, 5]);
        // It wraps.
        for at in 6..=8 {
            s.push(at);
            assert_eq!(s.pop_due(|_| true), Some(at));
        }
    }
}

//! What `shaketable report` keeps of a recording while it streams through it, in memory
//! bounded whatever the file's length: min/max envelopes whose buckets double in width when
//! they fill ([`Envelope`]), the last value per bucket of sparse series ([`Points`]), a
//! Welch power spectrum ([`Welch`]) and the samples around the largest tracking error
//! ([`Zoom`]).

pub use crate::spectral::Welch;

/// Buckets an envelope or point series keeps at most (the plots are ~1 500 px wide).
pub const MAX_BUCKETS: usize = 2_048;

/// Min and max of a sampled signal per bucket of cycles; when the buckets fill, pairs merge
/// and the width doubles, so memory stays below [`MAX_BUCKETS`] for any run length.
#[derive(Debug, Clone)]
pub struct Envelope {
    width: u64,
    /// (bucket index, min, max), in cycle order.
    buckets: Vec<(u64, f64, f64)>,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            width: 1,
            buckets: Vec::new(),
        }
    }
}

impl Envelope {
    /// The part from cycle `k` on (whole buckets).
    pub fn after(&self, k: u64) -> Envelope {
        Envelope {
            width: self.width,
            buckets: self
                .buckets
                .iter()
                .filter(|b| b.0 * self.width >= k)
                .copied()
                .collect(),
        }
    }

    /// Adds the value of cycle `k` (cycles in increasing order; NaN is skipped).
    pub fn push(&mut self, k: u64, v: f64) {
        if !v.is_finite() {
            return;
        }
        let b = k / self.width;
        match self.buckets.last_mut() {
            Some((last, lo, hi)) if *last == b => {
                *lo = lo.min(v);
                *hi = hi.max(v);
            }
            _ => {
                self.buckets.push((b, v, v));
                if self.buckets.len() > MAX_BUCKETS {
                    self.coarsen();
                }
            }
        }
    }

    fn coarsen(&mut self) {
        self.width *= 2;
        let mut merged: Vec<(u64, f64, f64)> = Vec::with_capacity(MAX_BUCKETS);
        for &(b, lo, hi) in &self.buckets {
            let b = b / 2;
            match merged.last_mut() {
                Some((last, l, h)) if *last == b => {
                    *l = l.min(lo);
                    *h = h.max(hi);
                }
                _ => merged.push((b, lo, hi)),
            }
        }
        self.buckets = merged;
    }

    /// (first cycle of the bucket, min, max) per bucket.
    pub fn buckets(&self) -> impl Iterator<Item = (u64, f64, f64)> + '_ {
        self.buckets
            .iter()
            .map(move |&(b, lo, hi)| (b * self.width, lo, hi))
    }

    /// Whether nothing was pushed.
    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The largest |value| seen.
    pub fn peak_abs(&self) -> f64 {
        self.buckets
            .iter()
            .fold(0.0, |m, &(_, lo, hi)| m.max(lo.abs()).max(hi.abs()))
    }
}

/// The last value per bucket of a sparse series of `N` channels (estimates, notch centres):
/// buckets double in width when they fill, like [`Envelope`].
#[derive(Debug, Clone)]
pub struct Points<const N: usize> {
    width: u64,
    points: Vec<(u64, u64, [f64; N])>,
}

impl<const N: usize> Default for Points<N> {
    fn default() -> Self {
        Self {
            width: 1,
            points: Vec::new(),
        }
    }
}

impl<const N: usize> Points<N> {
    /// Adds the values at cycle `k` (NaN where a channel has none).
    pub fn push(&mut self, k: u64, v: [f64; N]) {
        let b = k / self.width;
        match self.points.last_mut() {
            Some((last, cycle, values)) if *last == b => {
                *cycle = k;
                *values = v;
            }
            _ => {
                self.points.push((b, k, v));
                if self.points.len() > MAX_BUCKETS {
                    self.width *= 2;
                    let mut merged: Vec<(u64, u64, [f64; N])> = Vec::with_capacity(MAX_BUCKETS);
                    for &(b, k, v) in &self.points {
                        match merged.last_mut() {
                            Some(last) if last.0 == b / 2 => *last = (b / 2, k, v),
                            _ => merged.push((b / 2, k, v)),
                        }
                    }
                    self.points = merged;
                }
            }
        }
    }

    /// (cycle, values) in order.
    pub fn points(&self) -> impl Iterator<Item = (u64, &[f64; N])> + '_ {
        self.points.iter().map(|(_, k, v)| (*k, v))
    }

    /// Whether nothing was pushed.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// One sample of the zoomed window: cycle, reference, measured, error (m/s²).
pub type ZoomSample = (u64, f64, f64, f64);

/// The `len` samples centred on the largest |tracking error| of a stream: a ring of the
/// last `len` samples, copied out `len / 2` samples after each new maximum.
#[derive(Debug, Clone)]
pub struct Zoom {
    len: usize,
    ring: Vec<ZoomSample>,
    next: usize,
    pushed: u64,
    worst: f64,
    worst_cycle: Option<u64>,
    capture_in: Option<usize>,
    window: Vec<ZoomSample>,
}

impl Zoom {
    /// Keeps windows of `len` samples.
    pub fn new(len: usize) -> Self {
        let len = len.max(2);
        Self {
            len,
            ring: Vec::with_capacity(len),
            next: 0,
            pushed: 0,
            worst: 0.0,
            worst_cycle: None,
            capture_in: None,
            window: Vec::new(),
        }
    }

    /// Adds a drive's sample.
    pub fn push(&mut self, s: ZoomSample) {
        if self.ring.len() < self.len {
            self.ring.push(s);
        } else {
            self.ring[self.next] = s;
        }
        self.next = (self.next + 1) % self.len;
        self.pushed += 1;
        if s.3.is_finite() && s.3.abs() > self.worst {
            self.worst = s.3.abs();
            self.worst_cycle = Some(s.0);
            self.capture_in = Some(self.len / 2);
        }
        if let Some(n) = self.capture_in.as_mut() {
            if *n == 0 {
                self.capture();
            } else {
                *n -= 1;
            }
        }
    }

    fn capture(&mut self) {
        self.capture_in = None;
        self.window.clear();
        let n = self.ring.len();
        let start = if n < self.len { 0 } else { self.next };
        self.window
            .extend((0..n).map(|i| self.ring[(start + i) % n.max(1)]));
    }

    /// Ends the stream: a window still waiting for its later half takes what there is.
    pub fn finish(&mut self) {
        if self.capture_in.is_some() {
            self.capture();
        }
    }

    /// The largest |error| and its cycle.
    pub fn worst(&self) -> Option<(u64, f64)> {
        self.worst_cycle.map(|k| (k, self.worst))
    }

    /// The captured window, in cycle order.
    pub fn window(&self) -> &[ZoomSample] {
        &self.window
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_envelope_stays_bounded_and_keeps_every_extreme() {
        let mut e = Envelope::default();
        let n = 1_000_003u64;
        for k in 0..n {
            let v = (k as f64 * 0.001).sin();
            e.push(k, if k == 777_777 { 5.0 } else { v });
        }
        let b: Vec<_> = e.buckets().collect();
        assert!(
            b.len() <= MAX_BUCKETS && b.len() > MAX_BUCKETS / 4,
            "{}",
            b.len()
        );
        assert_eq!(e.peak_abs(), 5.0);
        let hit = b.iter().find(|(_, _, hi)| *hi == 5.0).unwrap();
        assert!(hit.0 <= 777_777, "{hit:?}");
        // Buckets tile the cycles in order.
        assert!(b.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn the_zoom_is_centred_on_the_largest_error() {
        let mut z = Zoom::new(100);
        for k in 0..10_000u64 {
            let e = if k == 6_543 { 9.0 } else { (k as f64).sin() };
            z.push((k, 0.0, 0.0, e));
        }
        z.finish();
        assert_eq!(z.worst(), Some((6_543, 9.0)));
        let w = z.window();
        assert_eq!(w.len(), 100);
        assert_eq!(w[0].0, 6_543 - 49);
        assert!(w.windows(2).all(|p| p[1].0 == p[0].0 + 1));
        // At the very end: the window takes what there is.
        let mut z = Zoom::new(100);
        for k in 0..1_000u64 {
            z.push((k, 0.0, 0.0, k as f64));
        }
        z.finish();
        assert_eq!(z.window().last().unwrap().0, 999);
    }
}

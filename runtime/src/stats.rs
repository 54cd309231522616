//! Accumulators every process and the reference simulation share.

/// FNV-1a 64 over the IEEE bits of every drive value.
#[derive(Debug, Clone, Copy)]
pub struct DriveDigest(u64);

impl Default for DriveDigest {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl DriveDigest {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        for b in v.to_bits().to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// The digest as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Max and RMS of a signal.
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorStats {
    max: f64,
    sum_sq: f64,
    n: u64,
}

impl ErrorStats {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        self.max = self.max.max(v.abs());
        self.sum_sq += v * v;
        self.n += 1;
    }

    /// Largest |v|.
    pub fn max_abs(&self) -> f64 {
        self.max
    }

    /// Root mean square.
    pub fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
}

/// A latency histogram of fixed 100 ns bins up to 1 ms (and one overflow bin), allocated
/// once: pushing never allocates.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Box<[u64]>,
    count: u64,
    max_ns: u64,
}

const BIN_NS: u64 = 100;
const BINS: usize = 10_000;

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS + 1].into_boxed_slice(),
            count: 0,
            max_ns: 0,
        }
    }
}

impl LatencyHistogram {
    /// Adds one latency, ns.
    #[inline]
    pub fn push(&mut self, ns: u64) {
        let i = ((ns / BIN_NS) as usize).min(BINS);
        self.bins[i] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Values pushed.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest value, ns.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The `q`-quantile (0..=1), ns: the upper edge of its bin (0 when empty).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target {
                return if i == BINS {
                    self.max_ns
                } else {
                    (i as u64 + 1) * BIN_NS
                };
            }
        }
        self.max_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_set() {
        let mut h = LatencyHistogram::default();
        for ns in 1..=1000u64 {
            h.push(ns * 1000); // 1..1000 µs, uniform
        }
        assert_eq!(h.count(), 1000);
        // 500th value is 500 µs: its bin's upper edge.
        assert_eq!(h.quantile_ns(0.5), 500_100);
        assert_eq!(h.quantile_ns(0.99), 990_100);
        assert_eq!(h.max_ns(), 1_000_000);
        // Past 1 ms: the overflow bin reports the maximum.
        h.push(5_000_000);
        assert_eq!(h.quantile_ns(1.0), 5_000_000);
    }
}

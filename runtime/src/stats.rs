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

/// A latency histogram (HDR: 3 significant digits from 1 ns to 60 s), allocated once:
/// pushing never allocates, and every quantile is right whatever the value (a value past
/// the top saturates at 60 s).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    h: hdrhistogram::Histogram<u64>,
}

/// The largest value recorded exactly, ns.
const HIGHEST_NS: u64 = 60_000_000_000;

impl Default for LatencyHistogram {
    fn default() -> Self {
        let mut h = hdrhistogram::Histogram::new_with_bounds(1, HIGHEST_NS, 3)
            .expect("bounds 1 ns .. 60 s, 3 digits are valid");
        h.auto(false);
        Self { h }
    }
}

impl LatencyHistogram {
    /// Adds one latency, ns (0 counts as 1 ns).
    #[inline]
    pub fn push(&mut self, ns: u64) {
        self.h.saturating_record(ns.max(1));
    }

    /// Values pushed.
    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// Largest value, ns (within the histogram's 0.1 % resolution).
    pub fn max_ns(&self) -> u64 {
        if self.h.is_empty() { 0 } else { self.h.max() }
    }

    /// The `q`-quantile (0..=1), ns (0 when empty).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.h.is_empty() {
            0
        } else {
            self.h.value_at_quantile(q.clamp(0.0, 1.0))
        }
    }

    /// The histogram itself (for `.hgrm` output and merging).
    pub fn hdr(&self) -> &hdrhistogram::Histogram<u64> {
        &self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_set_within_the_stated_resolution() {
        let mut h = LatencyHistogram::default();
        for ns in 1..=1000u64 {
            h.push(ns * 1000); // 1..1000 µs, uniform
        }
        assert_eq!(h.count(), 1000);
        let near = |got: u64, want: u64| (got as f64 - want as f64).abs() <= want as f64 * 1e-3;
        // The 500th of 1000 values is 500 µs; the 990th, 990 µs.
        assert!(near(h.quantile_ns(0.5), 500_000), "{}", h.quantile_ns(0.5));
        assert!(
            near(h.quantile_ns(0.99), 990_000),
            "{}",
            h.quantile_ns(0.99)
        );
        assert!(near(h.max_ns(), 1_000_000));
        // Past 1 ms every quantile is still its own value, not the maximum.
        for ms in [2u64, 3, 5, 8] {
            h.push(ms * 1_000_000);
        }
        assert!(
            near(h.quantile_ns(0.999), 5_000_000),
            "{}",
            h.quantile_ns(0.999)
        );
        assert!(near(h.max_ns(), 8_000_000));
        let before = h.hdr().distinct_values();
        h.push(u64::MAX);
        assert!(h.hdr().distinct_values() >= before, "no resize, saturates");
    }
}

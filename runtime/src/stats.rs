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

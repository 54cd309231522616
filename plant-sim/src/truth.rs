//! Ground truth for the detector: the plant's lightly damped modes at the current instant.

use nalgebra::{Complex, DefaultAllocator, Dim, OVector, allocator::Allocator};

/// Most resonances reported at once.
pub const MAX_RESONANCES: usize = 4;

/// Modes with damping ratio below this count as resonances (Q = 1/2ζ > 3.3). The valve's
/// ζ = 0.7 does not, nor the default hydraulic specimen mode (28 Hz, ζ = 0.16 with Table 2's
/// B): in the table's velocity response it rises only 2 dB above its floor, nothing a notch
/// should cut.
pub const RESONANCE_MAX_ZETA: f64 = 0.15;

/// One lightly damped mode: undamped natural frequency |λ|/2π and damping ratio −Re λ/|λ|.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Resonance {
    /// Natural frequency, Hz.
    pub f_hz: f64,
    /// Damping ratio, dimensionless.
    pub zeta: f64,
}

/// The plant's resonances, lowest frequency first; fixed capacity, no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Resonances {
    len: usize,
    modes: [Resonance; MAX_RESONANCES],
}

impl Resonances {
    /// The resonances as a slice, ascending in frequency.
    pub fn as_slice(&self) -> &[Resonance] {
        &self.modes[..self.len]
    }

    /// Adds a mode, keeping ascending order; beyond capacity the highest mode is dropped.
    pub fn push(&mut self, r: Resonance) {
        let mut i = self.len.min(MAX_RESONANCES - 1);
        if self.len == MAX_RESONANCES && r.f_hz >= self.modes[i].f_hz {
            return;
        }
        self.modes[i] = r;
        while i > 0 && self.modes[i - 1].f_hz > self.modes[i].f_hz {
            self.modes.swap(i - 1, i);
            i -= 1;
        }
        self.len = (self.len + 1).min(MAX_RESONANCES);
    }

    /// The lightly damped modes among the eigenvalues `lambda` (rad/s) of a system matrix.
    pub fn from_eigenvalues<D: Dim>(lambda: &OVector<Complex<f64>, D>) -> Self
    where
        DefaultAllocator: Allocator<D>,
    {
        let mut out = Self::default();
        for l in lambda.iter().filter(|l| l.im > 0.0) {
            let wn = l.norm();
            let zeta = -l.re / wn;
            if zeta < RESONANCE_MAX_ZETA {
                out.push(Resonance {
                    f_hz: wn / core::f64::consts::TAU,
                    zeta,
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_keeps_order_and_capacity() {
        let mut r = Resonances::default();
        for f in [65.0, 39.0, 80.0, 10.0, 100.0, 5.0] {
            r.push(Resonance { f_hz: f, zeta: 0.1 });
        }
        let f: Vec<f64> = r.as_slice().iter().map(|m| m.f_hz).collect();
        assert_eq!(f, vec![5.0, 10.0, 39.0, 65.0]);
    }
}

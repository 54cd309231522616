//! A tracker's measurements: the sums of one hop, the tones' powers and complex response,
//! the peak's shape and the estimate from them, the bias calibration, the amplitude.

use nalgebra::Complex;
use protocol::ExcitationComponent;

use super::Tracker;
use super::settings::*;
use crate::design::bandpass;
use crate::lock_in::{LockIn, LockInSums, ModeFit, fit_quadratic};
use crate::peak_fit::{PeakFit, fit_peak, pair_vertex};

/// Sums of one hop, of the band-passed response y, drive u and reference r; the sums of
/// consecutive hops add to those of their union.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct HopSums {
    pub(super) y_sxx: f64,
    pub(super) y_sxy: f64,
    pub(super) u_sxx: f64,
    pub(super) u_sxy: f64,
    pub(super) yy: f64,
    pub(super) uu: f64,
    pub(super) rr: f64,
    pub(super) lambda_sum: f64,
    /// The lock-in's sums, which also count the samples.
    pub(super) lock: LockInSums,
}

impl HopSums {
    pub(super) fn add(&mut self, o: &HopSums) {
        self.y_sxx += o.y_sxx;
        self.y_sxy += o.y_sxy;
        self.u_sxx += o.u_sxx;
        self.u_sxy += o.u_sxy;
        self.yy += o.yy;
        self.uu += o.uu;
        self.rr += o.rr;
        self.lambda_sum += o.lambda_sum;
        self.lock.add(&o.lock);
    }
}

impl Tracker {
    /// The band-pass and the lock-in at the tones around the current centre.
    pub(super) fn retune(&mut self, s: &TrackerSettings) {
        self.bp = bandpass(self.centre_hz, s.bandpass_q, s.period_s);
        let delta = 0.5 * self.spacing_hz;
        self.lock_in = LockIn::new([self.centre_hz - delta, self.centre_hz + delta], s.period_s);
        self.fit_due = true;
        self.quad_due = true;
    }

    /// On the first fresh window after the tones first moved: the bias of the two-point mode fit
    /// ([`fit_mode`], exact for one mode alone) against the general quadratic through the
    /// pairs at both positions ([`fit_quadratic`]), which takes up what else shapes the plant
    /// nearby. Kept while the two agree within [`CONSISTENT_FRACTION`] of the spacing (the
    /// older pair is then still this resonance's, not one before a step).
    pub(super) fn calibrate_bias(&mut self, fresh: bool, pair: Option<f64>, range_hz: (f64, f64)) {
        if !(fresh && self.quad_due && self.cpoint_count == 4) || self.bias_hz.is_finite() {
            return;
        }
        self.quad_due = false;
        // Only from cold (later the older pair may be from before a step), at the first
        // moves; without a calibration by then the bias is taken as none.
        self.calibration_attempts += 1;
        if self.calibration_attempts >= CALIBRATION_ATTEMPTS {
            self.bias_hz = 0.0;
        }
        // Interpolated only: the peak between the inner two of the four frequencies (a
        // quadratic extrapolated past its points bends where the plant does not).
        let mut f: [f64; 4] = self.cpoints.map(|p| p.0);
        f.sort_by(f64::total_cmp);
        let quad = fit_quadratic(&self.cpoints, range_hz).filter(|q| (f[1]..=f[2]).contains(q));
        if let (Some(p), Some(q)) = (pair, quad) {
            let bias = p - q;
            if bias.abs() <= CONSISTENT_FRACTION * self.spacing_hz {
                // Smaller than the calibration's own error is none.
                self.bias_hz = if bias.abs() <= BIAS_DEADBAND_FRACTION * self.spacing_hz {
                    0.0
                } else {
                    bias
                };
            }
        }
    }

    /// [`Self::tone_response`] with the free ring of `mode` in the model
    /// ([`LockIn::response_with_decay`]).
    pub(super) fn tone_response_with_decay(
        &self,
        mode: &ModeFit,
        s: &TrackerSettings,
    ) -> Option<[(f64, Complex<f64>); 2]> {
        let mut hops = [LockInSums::default(); HOPS];
        for (k, h) in hops.iter_mut().enumerate() {
            *h = self.ring[(self.ring_next + k) % HOPS].lock;
        }
        let wn = core::f64::consts::TAU * mode.natural_hz;
        let zeta = mode.zeta.min(0.99);
        let z3 = Complex::from_polar(
            (-zeta * wn * s.period_s).exp(),
            wn * (1.0 - zeta * zeta).sqrt() * s.period_s,
        );
        let h = self.lock_in.response_with_decay(&hops, z3)?;
        let delta = 0.5 * self.spacing_hz;
        let f = [self.centre_hz - delta, self.centre_hz + delta];
        Some([
            (f[0], h[0] * s.weighting.correction(f[0])),
            (f[1], h[1] * s.weighting.correction(f[1])),
        ])
    }

    /// The plant's complex response at the two tones over the window, the input
    /// weighting's exact deviation from the ideal divided out.
    pub(super) fn tone_response(
        &self,
        w: &HopSums,
        s: &TrackerSettings,
    ) -> Option<[(f64, Complex<f64>); 2]> {
        let h = self.lock_in.response(&w.lock)?;
        let delta = 0.5 * self.spacing_hz;
        let f = [self.centre_hz - delta, self.centre_hz + delta];
        Some([
            (f[0], h[0] * s.weighting.correction(f[0])),
            (f[1], h[1] * s.weighting.correction(f[1])),
        ])
    }

    /// Ends the priming block, which holds the start-up transient: it only sets the
    /// amplitude. Returns true if the amplitude changed (a new plan is needed).
    pub(super) fn end_priming(&mut self, rms_in: f64, s: &TrackerSettings) -> bool {
        self.blocks = 1;
        self.restart_block();
        let changed = self.adjust_amplitude(rms_in, s);
        self.settling |= changed;
        changed
    }

    /// Moves the amplitude towards the target response RMS (square-root steps), only when
    /// the response is off by more than 2× (each change disturbs the next measurement).
    pub(super) fn adjust_amplitude(&mut self, rms_in: f64, s: &TrackerSettings) -> bool {
        if !(rms_in.is_finite() && rms_in > 0.0) {
            return false;
        }
        let k = s.target_rms_m_s2 / rms_in;
        if (0.5..=2.0).contains(&k) {
            return false;
        }
        let step = k.sqrt().clamp(0.5, 4.0);
        let next = (self.amplitude * step).clamp(s.amplitude_range.0, s.amplitude_range.1);
        let changed = next != self.amplitude;
        self.amplitude = next;
        changed
    }

    /// The powers at the two tones c ∓ δ of one filtered signal, from its block λ* (eq 30)
    /// and mean square.
    ///
    /// For two tones, λ* = cos cT cos δT − b sin cT sin δT exactly, b = (P₊ − P₋)/(P₊ + P₋)
    /// the balance of the two powers; the mean square is (P₊ + P₋)/2 in amplitude² terms.
    /// Response and drive go through the same filters, so their ratio at each tone is
    /// |H(jω)|² of the plant from valve command to (weighted) acceleration, whatever the
    /// loop, the notches or the filters do.
    pub(super) fn tone_powers(
        &self,
        lambda: f64,
        mean_square: f64,
        period_s: f64,
    ) -> Option<[(f64, f64); 2]> {
        let c = self.centre_hz;
        let delta = 0.5 * self.spacing_hz;
        let w = core::f64::consts::TAU * period_s;
        let (sc, cc) = (w * c).sin_cos();
        let (sd, cd) = (w * delta).sin_cos();
        let b = ((cc * cd - lambda) / (sc * sd)).clamp(-0.999, 0.999);
        let lower = mean_square * (1.0 - b);
        let upper = mean_square * (1.0 + b);
        (lower.is_finite() && upper.is_finite() && lower > 0.0 && upper > 0.0)
            .then_some([(c - delta, lower), (c + delta, upper)])
    }

    /// The estimate. With points at two tone positions, a least-squares quadratic in
    /// v = (f/c)² through 1/P — exact for one mode, whose
    /// 1/|H(jω)|² = (ω⁴ − 2ω_n²(1 − 2ζ²)ω² + ω_n⁴)/K is least at ω² = ω_n²(1 − 2ζ²) —
    /// updates the peak's shape (smoothed over fits); the estimate is the vertex of that
    /// shape through the newest pair ([`pair_vertex`]). Before the first fit, or when
    /// neither lands nearby: a mean-shift step c + b δ towards the stronger tone.
    pub(super) fn next_estimate(&mut self, tones: [(f64, f64); 2], fresh: bool) -> f64 {
        let c = self.centre_hz;
        let (pl, pu) = (tones[0].1, tones[1].1);
        let shift = c + 0.5 * self.spacing_hz * (pu - pl) / (pu + pl);
        let fitted = self.update_shape(fresh);
        let near = |f: &f64| (f - c).abs() <= 2.0 * self.spacing_hz;
        let v_prev = (self.estimate_hz / c).powi(2);
        let from_pair = self
            .shape_q
            .is_finite()
            .then(|| pair_vertex(tones, c, self.shape_q / (v_prev * v_prev)))
            .flatten()
            .filter(near);
        from_pair
            .or(fitted.map(|fit| fit.peak_hz).filter(near))
            .unwrap_or(shift)
    }

    /// Updates the peak's shape from the points (smoothed over fits): from a fresh window
    /// only (a sliding one repeats most of the last), and once per tone position (the older
    /// pair is from before the last move; while the tones stay it only grows staler, and a
    /// resonance that stepped would skew the shape).
    pub(super) fn update_shape(&mut self, fresh: bool) -> Option<PeakFit> {
        let fitted = (fresh && self.fit_due && self.point_count == 4)
            .then(|| fit_peak(&self.points, self.centre_hz))
            .flatten();
        if let Some(fit) = fitted {
            self.fit_due = false;
            self.shape_q = if self.shape_q.is_finite() {
                0.5 * (self.shape_q + fit.shape_q)
            } else {
                fit.shape_q
            };
        }
        fitted
    }

    /// The two tones at the centre ∓ δ (δ = spacing / 2), phases 0 and π/2.
    pub fn comb(&self, out: &mut [ExcitationComponent]) {
        let delta = 0.5 * self.spacing_hz;
        for (i, c) in out.iter_mut().take(2).enumerate() {
            *c = ExcitationComponent {
                f_hz: self.centre_hz + if i == 0 { -delta } else { delta },
                amplitude: self.amplitude,
                phase_rad: i as f64 * core::f64::consts::FRAC_PI_2,
            };
        }
    }
}

/// Keeps the latest value at up to four distinct frequencies (two tone positions): a pair
/// at the newest position replaces it, a new position pushes the oldest out.
pub(super) fn add_pair<T: Copy>(
    points: &mut [(f64, T); 4],
    count: &mut usize,
    pair: [(f64, T); 2],
) {
    let same = *count >= 2 && (points[*count - 2].0 - pair[0].0).abs() < 1e-9;
    if same {
        let k = *count - 2;
        points[k..k + 2].copy_from_slice(&pair);
    } else if *count < 4 {
        points[*count..*count + 2].copy_from_slice(&pair);
        *count += 2;
    } else {
        points.rotate_left(2);
        points[2..].copy_from_slice(&pair);
    }
}

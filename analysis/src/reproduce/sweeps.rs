//! Figs. 8, 9, 12 and 13 from the sweeps without and with notches: the closed loop's gain
//! |a/a_r| at each response peak (the notch's centre) and its worst over the band around
//! the peak, where a notch on a lightly damped mode leaves two side lobes; the response
//! spectrum at the resonance.

use super::rows::row;
use super::{Outcome, Row};
use crate::report::Collected;

/// Half-width of the band around a peak, as a fraction of its frequency (the band also
/// stops halfway to a neighbouring peak).
const BAND_FRACTION: f64 = 0.2;
/// Spacing of the band's probes, Hz: finer than a side lobe (about 1 Hz wide on eq 35).
const BAND_STEP_HZ: f64 = 0.1;

/// The band around `peaks_hz[i]`, Hz.
fn band(peaks_hz: &[f64], i: usize) -> (f64, f64) {
    let f = peaks_hz[i];
    let mut lo = f * (1.0 - BAND_FRACTION);
    let mut hi = f * (1.0 + BAND_FRACTION);
    if i > 0 {
        lo = lo.max(0.5 * (peaks_hz[i - 1] + f));
    }
    if let Some(next) = peaks_hz.get(i + 1) {
        hi = hi.min(0.5 * (f + next));
    }
    (lo, hi)
}

/// The frequencies a sweep is probed at: each peak first (in order), then the bands'
/// grids. [`sweep`] reads the probes back in this order.
pub fn probe_frequencies_hz(peaks_hz: &[f64]) -> Vec<f64> {
    let mut out = peaks_hz.to_vec();
    for i in 0..peaks_hz.len() {
        let (lo, hi) = band(peaks_hz, i);
        let n = ((hi - lo) / BAND_STEP_HZ).floor() as usize;
        out.extend((0..=n).map(|j| lo + j as f64 * BAND_STEP_HZ));
    }
    out
}

/// The worst gain over the band around peak `i`: (|a/a_r|, at Hz).
pub(super) fn worst_in_band(c: &Collected, i: usize) -> (f64, f64) {
    let (lo, hi) = band(&c.peaks_hz, i);
    c.probes
        .iter()
        .skip(c.peaks_hz.len())
        .filter(|p| (lo..=hi).contains(&p.f_hz))
        .map(|p| (p.gain(), p.f_hz))
        .filter(|(g, _)| g.is_finite())
        .fold((f64::NAN, f64::NAN), |w, x| {
            if w.0.is_nan() || x.0 > w.0 { x } else { w }
        })
}

fn db(x: f64) -> f64 {
    20.0 * x.log10()
}

/// Two rows per peak: the gain at the centre and the worst in its band, without → with.
pub(super) fn sweep(off: &Outcome, on: &Outcome, id: &str, figure: &str) -> Vec<Row> {
    let mut rows = Vec::new();
    let n = off
        .collected
        .peaks_hz
        .len()
        .min(on.collected.peaks_hz.len());
    for i in 0..n {
        let (a, b) = (&off.collected.probes[i], &on.collected.probes[i]);
        let (ga, gb) = (a.gain(), b.gain());
        let drop = db(ga / gb);
        rows.push(
            row(
                &format!("{id}_peak{}_drop_db", i + 1),
                figure,
                &format!("closed-loop |a/a_r| at the {:.2} Hz peak (the notch's centre), sweep, without → with notches", a.f_hz),
                "\"significantly attenuated\" (a plot)",
                format!("{ga:.3} → {gb:.4} ({drop:.1} dB)"),
            )
            .why("a notch of depth a = 0.02 (−34 dB) centred on the peak; the loop around it gives some back")
            .verdict("reproduced (at the centre; the band's worst is the next row)".to_owned())
            .from(on, drop),
        );
        let (lo, hi) = band(&off.collected.peaks_hz, i);
        let (wa, fa) = worst_in_band(&off.collected, i);
        let (wb, fb) = worst_in_band(&on.collected, i);
        let drop = db(wa / wb);
        let verdict = if wb <= std::f64::consts::SQRT_2 {
            "reproduced".to_owned()
        } else {
            format!(
                "not reproduced in the band (the notch splits the peak: a side lobe of {:+.1} dB at {fb:.1} Hz remains)",
                db(wb)
            )
        };
        rows.push(
            row(
                &format!("{id}_band{}_worst_db", i + 1),
                figure,
                &format!("worst closed-loop |a/a_r| in {lo:.1}–{hi:.1} Hz around the {:.2} Hz peak, sweep, without → with notches", a.f_hz),
                "\"significantly attenuated\" (a plot)",
                format!("{wa:.3} ({:+.1} dB) at {fa:.1} Hz → {wb:.3} ({:+.1} dB) at {fb:.1} Hz ({drop:.1} dB)", db(wa), db(wb)),
            )
            .why("a notch on a lightly damped mode removes the peak at its centre and leaves a lobe on each side, where the loop's phase has turned; the band is ±20 % of the peak, at most halfway to the next, probed every 0.1 Hz")
            .verdict(verdict)
            .from(on, drop),
        );
    }
    rows
}

fn psd_at(c: &Collected, f_hz: f64) -> f64 {
    let Some(w) = &c.response_psd else {
        return f64::NAN;
    };
    let d = w.density(c.rate_hz);
    let df = d.get(1).map_or(1.0, |p| p.0);
    d.iter()
        .filter(|(f, _)| (f - f_hz).abs() <= 2.0 * df)
        .map(|p| p.1)
        .fold(f64::NAN, f64::max)
}

pub(super) fn spectrum(off: &Outcome, on: &Outcome) -> Row {
    let f = off.collected.peaks_hz.first().copied().unwrap_or(f64::NAN);
    let (a, b) = (psd_at(&off.collected, f), psd_at(&on.collected, f));
    let drop = 10.0 * (a / b).log10();
    row(
        "fig13_psd_drop_db",
        "Fig. 13",
        &format!("response power spectral density at the {f:.2} Hz resonance, sweep, without → with notches"),
        "\"significantly attenuated at the resonance frequency\" (a plot)",
        format!("{a:.2e} → {b:.2e} (m/s²)²/Hz ({drop:.1} dB)"),
    )
    .why("on `hydraulic-gentle`, whose loop is stable without notches (`hydraulic` without them is not: Fig. 12's row)")
    .verdict("reproduced under other conditions (on `hydraulic-gentle`: `hydraulic` is unstable without the notch)".to_owned())
    .from(on, drop)
}

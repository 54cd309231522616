//! `spectra.png` of a run's page (Fig. 13): the response's and the tracking error's power
//! spectral densities.

use plotters::prelude::*;

use super::{Area, COLOURS, caption};
use crate::plot::err;
use crate::report::Collected;

/// Fig. 13: power spectral densities of the response and of the tracking error.
pub(super) fn spectra(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let curves: Vec<(&str, Vec<(f64, f64)>)> = [
        ("measured acceleration a", &c.response_psd),
        ("tracking error a_r − a", &c.error_psd),
    ]
    .into_iter()
    .map(|(name, w)| {
        let d = w.as_ref().map(|w| w.density(c.rate_hz)).unwrap_or_default();
        (
            name,
            d.into_iter()
                .filter(|(f, p)| *f > 0.0 && *p > 0.0)
                .collect(),
        )
    })
    .collect();
    let empty = curves.iter().all(|(_, d)| d.is_empty());
    let f_lo = curves
        .iter()
        .filter_map(|(_, d)| d.first().map(|p| p.0))
        .fold(f64::INFINITY, f64::min);
    let f_lo = if f_lo.is_finite() { f_lo } else { 1.0 };
    // The band the run is about, not the whole Nyquist range: three times the highest
    // resonance peak, twice the frequency where the response's density peaks, at least
    // 250 Hz (a 10–120 Hz sweep on a 10 kHz loop is not drawn out to 5 kHz).
    let peak_of_response = curves[0]
        .1
        .iter()
        .fold(
            (0.0, 0.0),
            |m: (f64, f64), p| if p.1 > m.1 { *p } else { m },
        )
        .0;
    let highest_mode = c.peaks_hz.iter().copied().fold(0.0, f64::max);
    let f_hi = (3.0 * highest_mode)
        .max(2.0 * peak_of_response)
        .max(250.0)
        .min(c.rate_hz / 2.0)
        .max(f_lo * 10.0);
    let curves: Vec<(&str, Vec<(f64, f64)>)> = curves
        .into_iter()
        .map(|(n, d)| (n, d.into_iter().filter(|p| p.0 <= f_hi).collect()))
        .collect();
    let (p_lo, p_hi) = curves
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.1))
        .fold((f64::INFINITY, 0.0f64), |(l, h), p| (l.min(p), h.max(p)));
    let p_hi = if p_hi > 0.0 { p_hi * 10.0 } else { 1.0 };
    // Twelve decades below the peak at most: the floor of a clean simulation is ~1e-30.
    let p_lo = if p_lo.is_finite() {
        p_lo.max(p_hi * 1e-12)
    } else {
        p_hi * 1e-6
    };
    let segment = c.response_psd.as_ref().map_or(0, |w| w.segments());
    let title = format!(
        "power spectral density (Welch, Hann, {:.1} s segments, {segment} averaged), to {f_hi:.0} Hz",
        crate::report::WELCH_S
    );
    let mut chart = ChartBuilder::on(root)
        .caption(caption(&title, empty), ("sans-serif", 24))
        .margin(14)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), (p_lo..p_hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc("PSD, (m/s²)²/Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_label_formatter(&|p| format!("{p:.0e}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (name, d)) in curves.into_iter().enumerate() {
        let colour = COLOURS[i];
        let pts = d.into_iter().map(|(f, p)| (f, p.max(p_lo)));
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    if !empty {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

//! The report's figures (plotters, the shipped font): each a titled PNG with units on its
//! axes and a legend. A figure whose data the recording lacks says so in its title.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::plot::{err, register_font};

use super::Collected;
use super::collect::{Envelope, Points};

mod spectra;
use spectra::spectra;

/// Figure size, px.
pub const SIZE: (u32, u32) = (1400, 900);

pub(super) const COLOURS: [RGBColor; 4] = [
    RGBColor(30, 90, 200),
    RGBColor(200, 40, 40),
    RGBColor(20, 140, 60),
    RGBColor(150, 60, 170),
];
const GREY: RGBColor = RGBColor(90, 90, 90);

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
pub(super) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws every figure into `out`; returns their paths in page order.
pub fn all(c: &Collected, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    register_font()?;
    type Draw = fn(&Collected, &Area) -> anyhow::Result<()>;
    let figures: [(&str, Draw); 7] = [
        ("estimates.png", estimates),
        ("tracking.png", tracking),
        ("tracking_zoom.png", zoom),
        ("spectra.png", spectra),
        ("notches.png", notches),
        ("drive.png", drive),
        ("faults.png", faults),
    ];
    let mut paths = Vec::new();
    for (name, draw) in figures {
        let path = out.join(name);
        {
            let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            draw(c, &root)?;
            root.present().map_err(err)?;
        }
        paths.push(path);
    }
    Ok(paths)
}

/// The run's time span, s (at least a millisecond).
pub(super) fn span_s(c: &Collected) -> (f64, f64) {
    let (a, b) = c.cycles.unwrap_or((0, 0));
    let (t0, t1) = (c.t_s(a), c.t_s(b));
    (t0, if t1 > t0 { t1 } else { t0 + 1e-3 })
}

/// A symmetric or padded range around `lo..hi`.
pub(super) fn padded_range(lo: f64, hi: f64) -> std::ops::Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 + hi.abs().max(lo.abs()) * 0.02);
    (lo - pad)..(hi + pad)
}

/// `r` with room above the data for the legend in the upper right (five lines of it).
pub(super) fn legend_room(r: std::ops::Range<f64>) -> std::ops::Range<f64> {
    r.start..r.end + 0.45 * (r.end - r.start)
}

pub(super) fn envelope_range(envelopes: &[&Envelope]) -> std::ops::Range<f64> {
    let (lo, hi) = envelopes
        .iter()
        .flat_map(|e| e.buckets())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (_, lo, hi)| {
            (l.min(lo), h.max(hi))
        });
    padded_range(lo, hi)
}

fn caption(title: &str, empty: bool) -> String {
    if empty {
        format!("{title} (not in this recording)")
    } else {
        title.to_owned()
    }
}

/// A time-axis chart on `area`.
pub(super) fn time_chart<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    x: (f64, f64),
    y: std::ops::Range<f64>,
    y_desc: &str,
) -> anyhow::Result<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(14)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x.0..x.1, y)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

pub(super) fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)
}

/// An envelope as a band: a vertical stroke per bucket from its min to its max.
pub(super) fn draw_envelope(
    chart: &mut Chart<'_, '_>,
    c: &Collected,
    e: &Envelope,
    (colour, alpha): (RGBColor, f64),
    label: &str,
    clamp: Option<(f64, f64)>,
) -> anyhow::Result<()> {
    if e.is_empty() {
        return Ok(());
    }
    let style = colour.mix(alpha).stroke_width(1);
    let (lo_max, hi_max) = clamp.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let clamped: Vec<(u64, f64, f64)> = e
        .buckets()
        .map(|(k, lo, hi)| (k, lo.clamp(lo_max, hi_max), hi.clamp(lo_max, hi_max)))
        .collect();
    chart
        .draw_series(
            clamped
                .iter()
                .map(|&(k, lo, hi)| PathElement::new([(c.t_s(k), lo), (c.t_s(k), hi)], style)),
        )
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3)));
    chart
        .draw_series(LineSeries::new(
            clamped.iter().map(|&(k, _, hi)| (c.t_s(k), hi)),
            style,
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            clamped.iter().map(|&(k, lo, _)| (c.t_s(k), lo)),
            style,
        ))
        .map_err(err)?;
    Ok(())
}

/// Channel `i` of a point series as (t s, value), its NaNs (no value) left out.
fn channel<const N: usize>(c: &Collected, points: &Points<N>, i: usize) -> Vec<(f64, f64)> {
    points
        .points()
        .map(|(k, v)| (c.t_s(k), v[i]))
        .filter(|p| p.1.is_finite())
        .collect()
}

/// Figs. 7, 11: the detector's estimates beside the plant's natural frequencies.
fn estimates(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let values = c
        .estimates
        .points()
        .chain(c.truth.points())
        .chain(c.truth_peaks.points())
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    let empty = c.estimates.is_empty() && c.truth.is_empty();
    let mut chart = time_chart(
        root,
        &caption(
            "resonance frequencies: detector estimates and the plant's truth",
            empty,
        ),
        span_s(c),
        legend_room(padded_range(lo, hi)),
        "frequency, Hz",
    )?;
    for (i, &colour) in COLOURS.iter().enumerate() {
        let est: Vec<(f64, f64)> = channel(c, &c.estimates, i);
        if !est.is_empty() {
            chart
                .draw_series(LineSeries::new(est, colour.stroke_width(2)))
                .map_err(err)?
                .label(format!("estimate, mode {}", i + 1))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        let truth: Vec<(f64, f64)> = channel(c, &c.truth, i);
        if !truth.is_empty() {
            chart
                .draw_series(
                    truth
                        .into_iter()
                        .map(|p| Cross::new(p, 4, BLACK.stroke_width(1))),
                )
                .map_err(err)?
                .label(format!("truth: natural frequency (pole) {}", i + 1))
                .legend(move |(x, y)| Cross::new((x + 10, y), 4, BLACK));
        }
    }
    for i in 0..4 {
        let pts: Vec<(f64, f64)> = channel(c, &c.truth_peaks, i);
        if pts.is_empty() {
            continue;
        }
        let s = chart
            .draw_series(DashedLineSeries::new(pts, 8, 6, BLACK.stroke_width(1)))
            .map_err(err)?;
        if i == 0 {
            s.label("truth: acceleration response peak (the plant's model under its schedule)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
        }
    }
    if !empty {
        legend(&mut chart)?;
    }
    Ok(())
}

/// Figs. 10, 14, 15: reference and measured acceleration, and the tracking error.
fn tracking(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let (top, bottom) = root.split_vertically(SIZE.1 / 2);
    let empty = c.reference.is_empty();
    let title = match c.error_stats() {
        Some((rms, max)) => format!(
            "table acceleration: reference and measured (error from {:.2} s: rms {rms:.4}, max {max:.4} m/s²)",
            c.t_s(c.report_from)
        ),
        None => "table acceleration: reference and measured".to_owned(),
    };
    let mut chart = time_chart(
        &top,
        &caption(&title, empty),
        span_s(c),
        envelope_range(&[&c.reference, &c.measured]),
        "acceleration, m/s²",
    )?;
    // The reference light underneath, the measured band over it: where they coincide
    // the measured shows, and where it leaves the reference the reference shows beside it.
    draw_envelope(
        &mut chart,
        c,
        &c.reference,
        (COLOURS[0], 0.35),
        "reference a_r",
        None,
    )?;
    draw_envelope(
        &mut chart,
        c,
        &c.measured,
        (COLOURS[1], 0.8),
        "measured a",
        None,
    )?;
    if !empty {
        legend(&mut chart)?;
    }
    // The error at the scale of the report window (the steady state), when the start's
    // transient is much larger: the axis says which, and the transient is clamped to it
    // with its size in the caption.
    let whole = envelope_range(&[&c.error]);
    let (range, clamp, title) = match c.error_stats() {
        Some((_, steady_max)) if steady_max > 0.0 && whole.end > 5.0 * 1.08 * steady_max => {
            let y = 1.6 * steady_max;
            (
                -y..y,
                Some((-y, y)),
                format!(
                    "tracking error a_r − a (min/max per pixel), at the scale from {:.2} s; before, up to {:.3} m/s², clamped to the axis",
                    c.t_s(c.report_from),
                    c.whole_run.tracking_error_max_m_s2
                ),
            )
        }
        _ => (
            whole,
            None,
            "tracking error a_r − a (min/max per pixel)".to_owned(),
        ),
    };
    let mut chart = time_chart(
        &bottom,
        &caption(&title, c.error.is_empty()),
        span_s(c),
        range,
        "error, m/s²",
    )?;
    draw_envelope(&mut chart, c, &c.error, (COLOURS[1], 0.8), "a_r − a", clamp)?;
    if !c.error.is_empty() {
        legend(&mut chart)?;
    }
    Ok(())
}

/// The window around the largest tracking error, every sample.
fn zoom(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let w = c.zoom.as_ref().map(|z| z.window()).unwrap_or(&[]);
    let title = match c.zoom.as_ref().and_then(|z| z.worst()) {
        Some((k, e)) => format!(
            "around the largest tracking error, {e:.4} m/s² at t = {:.4} s",
            c.t_s(k)
        ),
        None => "around the largest tracking error".to_owned(),
    };
    let x = match (w.first(), w.last()) {
        (Some(a), Some(b)) if b.0 > a.0 => (c.t_s(a.0), c.t_s(b.0)),
        _ => span_s(c),
    };
    let (lo, hi) = w
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
            (l.min(s.1).min(s.2).min(s.3), h.max(s.1).max(s.2).max(s.3))
        });
    let mut chart = time_chart(
        root,
        &caption(&title, w.is_empty()),
        x,
        padded_range(lo, hi),
        "acceleration, m/s²",
    )?;
    let series: [(usize, &str); 3] = [
        (0, "reference a_r"),
        (1, "measured a"),
        (2, "error a_r − a"),
    ];
    for (i, label) in series {
        let colour = COLOURS[i];
        let pts = w.iter().map(|s| {
            let v = [s.1, s.2, s.3][i];
            (c.t_s(s.0), v)
        });
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    if !w.is_empty() {
        legend(&mut chart)?;
    }
    Ok(())
}

/// Notch sets: centres and depths at each set's effective cycle; markers where the
/// controller began to apply a new one.
fn notches(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let (top, bottom) = root.split_vertically(SIZE.1 / 2);
    let empty = c.notch_sets.is_empty();
    let range = |from: usize| {
        let (lo, hi) = c
            .notch_sets
            .points()
            .flat_map(|(_, v)| v[from..from + 4].iter().copied())
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        padded_range(lo, hi)
    };
    let panels = [
        (&top, 0, "notch centres of each published set", "centre, Hz"),
        (&bottom, 4, "notch depth at each centre", "|N(f_c)|, dB"),
    ];
    for (area, from, title, y_desc) in panels {
        let y = range(from);
        let mut chart = time_chart(area, &caption(title, empty), span_s(c), y.clone(), y_desc)?;
        let applied: Vec<f64> = c.applied.points().map(|(k, _)| c.t_s(k)).collect();
        if !applied.is_empty() {
            chart
                .draw_series(
                    applied
                        .iter()
                        .map(|t| PathElement::new([(*t, y.start), (*t, y.end)], GREY.mix(0.35))),
                )
                .map_err(err)?
                .label("a new set takes effect (drive)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GREY));
        }
        for (i, &colour) in COLOURS.iter().enumerate() {
            let pts: Vec<(f64, f64)> = channel(c, &c.notch_sets, from + i);
            if pts.is_empty() {
                continue;
            }
            chart
                // Earlier sections wider: sets of equal depth stay visible one over another.
                .draw_series(LineSeries::new(
                    pts.clone(),
                    colour.stroke_width(2 + 2 * (3 - i as u32)),
                ))
                .map_err(err)?
                .label(format!("section {}", i + 1))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                .map_err(err)?;
        }
        if !empty {
            legend(&mut chart)?;
        }
    }
    Ok(())
}

/// The valve drive and the excitation's share of it.
fn drive(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let share = match (c.drive.peak_abs(), c.excitation.peak_abs()) {
        (d, e) if d > 0.0 => format!(", excitation peak {:.1} % of the drive's", 100.0 * e / d),
        _ => String::new(),
    };
    let mut chart = time_chart(
        root,
        &caption(
            &format!("valve drive and its excitation part{share}"),
            c.drive.is_empty(),
        ),
        span_s(c),
        envelope_range(&[&c.drive, &c.excitation]),
        "drive (normalised valve command)",
    )?;
    draw_envelope(&mut chart, c, &c.drive, (COLOURS[0], 0.8), "drive", None)?;
    draw_envelope(
        &mut chart,
        c,
        &c.excitation,
        (COLOURS[2], 0.8),
        "excitation tones",
        None,
    )?;
    if !c.drive.is_empty() {
        legend(&mut chart)?;
    }
    Ok(())
}

/// Deadline misses (cumulative) and trips over time.
fn faults(c: &Collected, root: &Area) -> anyhow::Result<()> {
    let misses: Vec<(f64, f64)> = c.misses.points().map(|(k, v)| (c.t_s(k), v[0])).collect();
    // The count is cumulative; the last sample may be a stop message that carries none.
    let total = misses.iter().map(|p| p.1).fold(0.0, f64::max);
    let trips: Vec<&protocol::Event> = c
        .events
        .iter()
        .filter(|e| e.kind != protocol::event::LINK)
        .collect();
    let title = format!(
        "deadline misses (cumulative, {total:.0} in all) and events ({} trips)",
        c.trips().count()
    );
    let y = 0.0..(total.max(1.0) * 1.15);
    let mut chart = time_chart(root, &title, span_s(c), y.clone(), "deadline misses")?;
    chart
        .draw_series(LineSeries::new(misses, COLOURS[0].stroke_width(2)))
        .map_err(err)?
        .label("deadline misses")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], COLOURS[0].stroke_width(2)));
    for e in trips {
        let t = c.t_s(e.cycle);
        let colour = if e.kind == protocol::event::TRIP {
            COLOURS[1]
        } else {
            COLOURS[3]
        };
        chart
            .draw_series([PathElement::new(
                [(t, y.start), (t, y.end)],
                colour.stroke_width(2),
            )])
            .map_err(err)?;
        chart
            .draw_series([Text::new(
                format!(
                    "{} {} = {:.3} (limit {:.3})",
                    if e.kind == protocol::event::TRIP {
                        "trip:"
                    } else {
                        "degraded:"
                    },
                    e.signal(),
                    e.value,
                    e.limit
                ),
                (t, y.end * 0.92),
                ("sans-serif", 16).into_font().color(&colour),
            )])
            .map_err(err)?;
    }
    legend(&mut chart)?;
    Ok(())
}

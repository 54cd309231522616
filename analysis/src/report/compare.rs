//! `shaketable report A.mcap B.mcap … --out DIR`: the runs overlaid, each in its own
//! colour, in the paper's formats: the tracking error of each against time, the whole run
//! and the report window at its own scale (Figs. 10, 14); the measured acceleration of
//! each over the reference (Fig. 15); the response spectra (Fig. 13); and, when every run
//! is a sweep, the closed loop's gain |a/a_r| and phase against frequency (Figs. 8–9).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::plot::{
    Area, COLOURS, SIZE, draw_envelope, envelope_range, legend, legend_room, span_s, time_chart,
};
use super::{Collected, Options};
use crate::plot::{err, register_font, upper_right_legend};

/// Run `i`'s curve through `points`, in its colour, with its legend entry (any chart, as
/// [`crate::plot::upper_right_legend`]).
macro_rules! run_curve {
    ($chart:expr, $i:expr, $label:expr, $points:expr) => {{
        let colour = COLOURS[$i];
        $chart
            .draw_series(LineSeries::new($points, colour.stroke_width(2)))
            .map_err(err)?
            .label($label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3)));
    }};
}

/// Probes of a sweep's gain per run, log-spaced over the sweep's band.
const SWEEP_PROBES: usize = 400;

/// The colour of the i-th run, RGB (for checks of the figures).
pub fn run_colour(i: usize) -> (u8, u8, u8) {
    let c = COLOURS[i % COLOURS.len()];
    (c.0, c.1, c.2)
}

/// One run of the comparison: its label and what was collected.
#[derive(Debug)]
pub struct Run {
    /// The legend's name (the file's stem).
    pub label: String,
    /// The recording, read with a sweep's probes where it is one.
    pub collected: Collected,
}

/// The recorded configuration's sweep band, if the reference is a sweep, Hz.
fn sweep_band(c: &Collected) -> Option<(f64, f64)> {
    let cfg = c
        .metadata
        .get("shaketable")
        .and_then(|m| m.get("config"))
        .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())?;
    match cfg.controller.reference {
        controller::reference::ReferenceKind::Sweep { f0_hz, f1_hz, .. } => {
            Some((f0_hz.min(f1_hz), f0_hz.max(f1_hz)))
        }
        _ => None,
    }
}

/// Reads `file` (twice if it is a sweep: the second pass with the gain's probes).
pub fn read(file: &Path) -> anyhow::Result<Run> {
    let mut c = super::collect(file, |_, _| {})?;
    if let Some((lo, hi)) = sweep_band(&c) {
        let cfg_start = c
            .metadata
            .get("shaketable")
            .and_then(|m| m.get("config"))
            .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())
            .map_or(0.0, |cfg| cfg.controller.reference_start_s);
        let options = Options {
            probe_hz: crate::margins::linear::log_grid(lo, hi, SWEEP_PROBES),
            probe_from_s: cfg_start,
        };
        c = super::collect_with(file, &options, |_, _| {})?;
    }
    let label = file.file_stem().map_or_else(
        || file.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    Ok(Run {
        label,
        collected: c,
    })
}

/// Draws the comparison of `runs` into `out`; returns the figures' paths.
pub fn write(runs: &[Run], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    anyhow::ensure!(
        (2..=COLOURS.len()).contains(&runs.len()),
        "a comparison takes 2 to {} recordings, got {}",
        COLOURS.len(),
        runs.len()
    );
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    register_font()?;
    type Draw = fn(&[Run], &Area) -> anyhow::Result<()>;
    let mut figures: Vec<(&str, Draw)> = vec![
        ("compare_error.png", error),
        ("compare_acceleration.png", acceleration),
        ("compare_spectra.png", spectra),
    ];
    if runs.iter().all(|r| !r.collected.probes.is_empty()) {
        figures.push(("compare_sweep_gain.png", sweep_gain));
    }
    let mut paths = Vec::new();
    for (name, draw) in figures {
        let path = out.join(name);
        {
            let root = BitMapBackend::new(&path, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            draw(runs, &root)?;
            root.present().map_err(err)?;
        }
        paths.push(path);
    }
    Ok(paths)
}

fn span(runs: &[Run]) -> (f64, f64) {
    runs.iter()
        .map(|r| span_s(&r.collected))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, b| {
            (a.0.min(b.0), a.1.max(b.1))
        })
}

/// The runs' indices, the widest envelope of `of` first: each run drawn over the wider
/// ones, so none is hidden under a run that moved more (in their own order where they moved
/// about as much).
fn widest_first(runs: &[Run], of: impl Fn(&Collected) -> &super::collect::Envelope) -> Vec<usize> {
    let width = |i: usize| {
        let r = envelope_range(&[of(&runs[i].collected)]);
        r.end - r.start
    };
    // Widths within about 25 % of each other keep the runs' order (a stable sort on the
    // width's step of a 1.25 ratio).
    let step = |i: usize| -(width(i).max(1e-12).ln() / 1.25f64.ln()).round() as i64;
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by_key(|i| step(*i));
    order
}

/// Tracking error of each run: the whole run, then from the report window at its scale.
fn error(runs: &[Run], root: &Area) -> anyhow::Result<()> {
    let (top, bottom) = root.split_vertically(SIZE.1 / 2);
    let all: Vec<_> = runs.iter().map(|r| &r.collected.error).collect();
    let mut chart = time_chart(
        &top,
        "tracking error a_r − a of each run, the whole run (min/max per pixel)",
        span(runs),
        legend_room(envelope_range(&all)),
        "error, m/s²",
    )?;
    for i in widest_first(runs, |c| &c.error) {
        let (r, c) = (&runs[i], &runs[i].collected);
        draw_envelope(&mut chart, c, &c.error, (COLOURS[i], 0.7), &r.label, None)?;
    }
    legend(&mut chart)?;
    // The report window on a log axis of |a_r − a| (the largest per pixel): a steady
    // error of 0.02 m/s² beside one of 30 m/s², each with its figures in the legend.
    let from = runs
        .iter()
        .map(|r| r.collected.t_s(r.collected.report_from))
        .fold(0.0, f64::max);
    let curves: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let c = &r.collected;
            let label = match c.error_stats() {
                Some((rms, max)) => format!("{}: max {max:.3}, rms {rms:.3} m/s²", r.label),
                None => r.label.clone(),
            };
            let pts = c
                .error
                .after(c.report_from)
                .buckets()
                .map(|(k, lo, hi)| (c.t_s(k), lo.abs().max(hi.abs())))
                .filter(|p| p.1 > 0.0)
                .collect();
            (label, pts)
        })
        .collect();
    let (e_lo, e_hi) = curves
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.1))
        .fold((f64::INFINITY, 0.0f64), |(l, h), e| (l.min(e), h.max(e)));
    let (e_lo, e_hi) = if e_hi > 0.0 {
        (e_lo.max(e_hi * 1e-8) / 3.0, e_hi * 30.0)
    } else {
        (1e-6, 1.0)
    };
    let (_, t1) = span(runs);
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            format!("|a_r − a| from {from:.2} s (the report window; largest per pixel, log axis)"),
            ("sans-serif", 24),
        )
        .margin(14)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(from..t1.max(from + 1e-3), (e_lo..e_hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("|error|, m/s²")
        .y_label_formatter(&|e| format!("{e:.0e}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (label, d)) in curves.into_iter().enumerate() {
        run_curve!(chart, i, label, d);
    }
    upper_right_legend!(chart)
}

/// Measured acceleration of each run over the reference (of the first run, grey).
fn acceleration(runs: &[Run], root: &Area) -> anyhow::Result<()> {
    let mut all: Vec<_> = runs.iter().map(|r| &r.collected.measured).collect();
    all.push(&runs[0].collected.reference);
    let mut chart = time_chart(
        root,
        "table acceleration: the reference (grey) and each run's measured a",
        span(runs),
        legend_room(envelope_range(&all)),
        "acceleration, m/s²",
    )?;
    let first = &runs[0].collected;
    draw_envelope(
        &mut chart,
        first,
        &first.reference,
        (RGBColor(90, 90, 90), 0.35),
        "reference a_r",
        None,
    )?;
    for i in widest_first(runs, |c| &c.measured) {
        let (r, c) = (&runs[i], &runs[i].collected);
        draw_envelope(
            &mut chart,
            c,
            &c.measured,
            (COLOURS[i], 0.6),
            &r.label,
            None,
        )?;
    }
    legend(&mut chart)
}

/// The response's power spectral density of each run.
fn spectra(runs: &[Run], root: &Area) -> anyhow::Result<()> {
    let curves: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let c = &r.collected;
            let d = c
                .response_psd
                .as_ref()
                .map(|w| w.density(c.rate_hz))
                .unwrap_or_default();
            (
                r.label.clone(),
                d.into_iter()
                    .filter(|(f, p)| *f > 0.0 && *p > 0.0)
                    .collect(),
            )
        })
        .collect();
    let highest = runs
        .iter()
        .flat_map(|r| r.collected.peaks_hz.iter().copied())
        .fold(0.0, f64::max);
    let rate = runs[0].collected.rate_hz;
    let f_lo = curves
        .iter()
        .filter_map(|(_, d)| d.first().map(|p| p.0))
        .fold(f64::INFINITY, f64::min);
    let f_lo = if f_lo.is_finite() { f_lo } else { 1.0 };
    let f_hi = (3.0 * highest).max(250.0).min(rate / 2.0).max(10.0 * f_lo);
    let shown = |d: &Vec<(f64, f64)>| {
        d.iter()
            .filter(|p| p.0 <= f_hi)
            .map(|p| p.1)
            .collect::<Vec<_>>()
    };
    let p_hi = curves
        .iter()
        .flat_map(|(_, d)| shown(d))
        .fold(0.0, f64::max);
    let p_hi = if p_hi > 0.0 { 10.0 * p_hi } else { 1.0 };
    let p_lo = p_hi * 1e-10;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("response power spectral density of each run, to {f_hi:.0} Hz (below {p_lo:.0e}: on the axis)"),
            ("sans-serif", 24),
        )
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
    for (i, (label, d)) in curves.into_iter().enumerate() {
        let pts = d
            .into_iter()
            .filter(|p| p.0 <= f_hi)
            .map(|(f, p)| (f, p.max(p_lo)));
        run_curve!(chart, i, label, pts);
    }
    upper_right_legend!(chart)
}

/// Fig. 8's format from the sweeps: the closed loop's gain |a/a_r| (dB, above) and phase
/// (below, unwrapped along frequency) of each run (the probes: single-bin transforms of a
/// and a_r at each frequency over the sweep).
fn sweep_gain(runs: &[Run], root: &Area) -> anyhow::Result<()> {
    let (top, bottom) = root.split_vertically(SIZE.1 * 11 / 20);
    let curves: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let pts = r
                .collected
                .probes
                .iter()
                .map(|p| (p.f_hz, 20.0 * p.gain().log10()))
                .filter(|p| p.1.is_finite())
                .collect();
            (r.label.clone(), pts)
        })
        .collect();
    let (f_lo, f_hi) = curves
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.0))
        .fold((f64::INFINITY, 0.0f64), |(l, h), f| (l.min(f), h.max(f)));
    let (g_lo, g_hi) = curves
        .iter()
        .flat_map(|(_, d)| d.iter().map(|p| p.1))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| {
            (l.min(g), h.max(g))
        });
    anyhow::ensure!(
        f_hi > f_lo && g_hi >= g_lo,
        "no sweep gain in the recordings"
    );
    let g_lo = (g_lo - 3.0).floor();
    let g_hi = (g_hi + 0.45 * (g_hi - g_lo) + 3.0).ceil();
    let mut chart = ChartBuilder::on(&top)
        .caption(
            "closed-loop gain |a/a_r| along the sweep of each run",
            ("sans-serif", 24),
        )
        .margin(14)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), g_lo..g_hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc("|a/a_r|, dB")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (label, d)) in curves.into_iter().enumerate() {
        run_curve!(chart, i, label, d);
    }
    upper_right_legend!(chart)?;
    let phases: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| {
            crate::margins::plot::unwrap_deg(
                r.collected
                    .probes
                    .iter()
                    .map(|p| (p.f_hz, p.phase_rad().to_degrees()))
                    .filter(|p| p.1.is_finite()),
            )
        })
        .collect();
    let (p_lo, p_hi) = phases
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.1), h.max(p.1))
        });
    anyhow::ensure!(p_hi >= p_lo, "no sweep phase in the recordings");
    let p_lo = (p_lo / 90.0).floor() * 90.0 - 30.0;
    let p_hi = (p_hi / 90.0).ceil() * 90.0 + 30.0;
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "phase of a/a_r along the sweep of each run (unwrapped along frequency)",
            ("sans-serif", 22),
        )
        .margin(14)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), p_lo..p_hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc("∠(a/a_r), deg")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, d) in phases.into_iter().enumerate() {
        chart
            .draw_series(LineSeries::new(d, COLOURS[i].stroke_width(2)))
            .map_err(err)?;
    }
    Ok(())
}

/// `shaketable report A B … --out DIR`: reads the runs and draws them together.
pub fn run(files: &[PathBuf], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let runs = files
        .iter()
        .map(|f| read(f))
        .collect::<anyhow::Result<Vec<_>>>()?;
    write(&runs, out)
}

//! `margins.png`: the Bode plot of the loop gain L (magnitude and phase) and the
//! closed-loop |a / a_r|, without and with notches; lines from the linearised loop, points
//! measured through the process set. A loop without feedback (eq 35 driven open loop) gets
//! Fig. 8's two panels instead: the magnitude and phase of a / a_r.

use std::path::Path;

use plotters::prelude::*;

use crate::plot::{err, register_font};

use super::{Curves, Report};

const COLOURS: [RGBColor; 2] = [RGBColor(200, 40, 40), RGBColor(30, 90, 200)];
const NAMES: [&str; 2] = ["without notches", "with notches"];

/// Draws the three panels to `path` (1200 × 1300 px); for a loop without feedback, whose L
/// is zero, the two of Fig. 8 instead ([`png_tracking`]).
pub fn png(report: &Report, curves: &[Curves; 2], path: &Path) -> anyhow::Result<()> {
    register_font()?;
    let feedback = curves
        .iter()
        .any(|c| c.loop_gain.iter().any(|l| l.norm() > 1e-9));
    if !feedback {
        return png_tracking(report, curves, path);
    }
    let root = BitMapBackend::new(path, (1200, 1300)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    let f_lo = 1.0;
    let f_hi = curves[0].f_hz.last().copied().unwrap_or(1000.0).min(1000.0);
    let in_band = |f: f64| (f_lo..=f_hi).contains(&f);
    let db = |c: nalgebra::Complex<f64>| 20.0 * c.norm().max(1e-12).log10();
    let deg = |c: nalgebra::Complex<f64>| c.arg().to_degrees();

    // |L|, dB.
    let mut chart = ChartBuilder::on(&panels[0])
        .caption(
            format!(
                "loop gain L at the valve, {} plant at {} Hz",
                report.plant_model, report.rate_hz
            ),
            ("sans-serif", 24),
        )
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -60.0f64..40.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_desc("|L|, dB")
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new([(f_lo, 0.0), (f_hi, 0.0)], BLACK.mix(0.4)))
        .map_err(err)?;
    for (i, c) in curves.iter().enumerate() {
        let pts = c
            .f_hz
            .iter()
            .zip(&c.loop_gain)
            .filter(|(f, _)| in_band(**f))
            .map(|(f, l)| (*f, db(*l).clamp(-60.0, 40.0)));
        chart
            .draw_series(LineSeries::new(pts, COLOURS[i].stroke_width(2)))
            .map_err(err)?
            .label(format!("{} (model)", NAMES[i]))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], COLOURS[i]));
        if let Some(m) = &c.measured {
            let pts: Vec<_> = m
                .loop_hz
                .iter()
                .zip(&m.loop_gain)
                .filter(|(f, _)| in_band(**f))
                .map(|(f, l)| (*f, db(*l).clamp(-60.0, 40.0)))
                .collect();
            chart
                .draw_series(
                    pts.into_iter()
                        .map(|p| Circle::new(p, 4, COLOURS[i].filled())),
                )
                .map_err(err)?
                .label(format!("{} (measured, lockstep)", NAMES[i]))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, COLOURS[i].filled()));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(err)?;

    // ∠L, deg.
    let mut chart = ChartBuilder::on(&panels[1])
        .caption("phase of L (−180° is the crossover)", ("sans-serif", 22))
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -180.0f64..180.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_desc("∠L, deg")
        .draw()
        .map_err(err)?;
    for (i, c) in curves.iter().enumerate() {
        // Broken where the phase wraps, so no vertical lines.
        let mut segment: Vec<(f64, f64)> = Vec::new();
        let mut segments = Vec::new();
        for (f, l) in c
            .f_hz
            .iter()
            .zip(&c.loop_gain)
            .filter(|(f, _)| in_band(**f))
        {
            let p = (*f, deg(*l));
            if segment.last().is_some_and(|q| (q.1 - p.1).abs() > 180.0) {
                segments.push(std::mem::take(&mut segment));
            }
            segment.push(p);
        }
        segments.push(segment);
        for s in segments {
            chart
                .draw_series(LineSeries::new(s, COLOURS[i].stroke_width(2)))
                .map_err(err)?;
        }
        if let Some(m) = &c.measured {
            chart
                .draw_series(
                    m.loop_hz
                        .iter()
                        .zip(&m.loop_gain)
                        .filter(|(f, _)| in_band(**f))
                        .map(|(f, l)| Circle::new((*f, deg(*l)), 4, COLOURS[i].filled())),
                )
                .map_err(err)?;
        }
    }

    // |a / a_r|, dB.
    let mut chart = ChartBuilder::on(&panels[2])
        .caption(
            "closed loop: a / a_r (solid, with feedforward) and L / (1 + L) (light, feedback only)",
            ("sans-serif", 22),
        )
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -40.0f64..30.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_desc("|a / a_r|, dB")
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            [(f_lo, -3.0), (f_hi, -3.0)],
            BLACK.mix(0.4),
        ))
        .map_err(err)?;
    for (i, c) in curves.iter().enumerate() {
        let t = super::complementary(&c.loop_gain);
        let pts = c
            .f_hz
            .iter()
            .zip(&t)
            .filter(|(f, _)| in_band(**f))
            .map(|(f, t)| (*f, db(*t).clamp(-40.0, 30.0)));
        chart
            .draw_series(LineSeries::new(pts, COLOURS[i].mix(0.35).stroke_width(2)))
            .map_err(err)?;
        let pts = c
            .f_hz
            .iter()
            .zip(&c.tracking)
            .filter(|(f, _)| in_band(**f))
            .map(|(f, t)| (*f, db(*t).clamp(-40.0, 30.0)));
        chart
            .draw_series(LineSeries::new(pts, COLOURS[i].stroke_width(2)))
            .map_err(err)?;
        if let Some(m) = &c.measured {
            chart
                .draw_series(
                    m.tracking_hz
                        .iter()
                        .zip(&m.tracking)
                        .filter(|(f, _)| in_band(**f))
                        .map(|(f, t)| {
                            Circle::new((*f, db(*t).clamp(-40.0, 30.0)), 4, COLOURS[i].filled())
                        }),
                )
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Fig. 8's format for a loop without feedback (eq 35 driven open loop, where L is zero
/// and the loop-gain panels would be empty): the magnitude and the phase of a / a_r,
/// without and with notches, model lines and lockstep points (1200 × 900 px). The phase is
/// unwrapped along the model's line; each measured point is drawn on the branch nearest it.
fn png_tracking(report: &Report, curves: &[Curves; 2], path: &Path) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((2, 1));
    let f_lo = 1.0;
    let f_hi = curves[0].f_hz.last().copied().unwrap_or(1000.0).min(1000.0);
    let in_band = |f: f64| (f_lo..=f_hi).contains(&f);
    let db = |c: nalgebra::Complex<f64>| 20.0 * c.norm().max(1e-12).log10();
    let lines: Vec<Vec<(f64, nalgebra::Complex<f64>)>> = curves
        .iter()
        .map(|c| {
            c.f_hz
                .iter()
                .zip(&c.tracking)
                .filter(|(f, _)| in_band(**f))
                .map(|(f, t)| (*f, *t))
                .collect()
        })
        .collect();
    // The range from the lines, so nothing is clamped along an axis.
    let (g_lo, g_hi) = lines
        .iter()
        .flatten()
        .map(|(_, t)| db(*t))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| {
            (l.min(g), h.max(g))
        });
    let (g_lo, g_hi) = if g_hi > g_lo {
        (
            ((g_lo / 10.0).floor() * 10.0).max(-120.0),
            (g_hi / 10.0).ceil() * 10.0 + 5.0,
        )
    } else {
        (-40.0, 30.0)
    };
    let mut chart = ChartBuilder::on(&panels[0])
        .caption(
            format!(
                "amplitude of a / a_r, {} plant at {} Hz (no feedback: the open-loop drive)",
                report.plant_model, report.rate_hz
            ),
            ("sans-serif", 24),
        )
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), g_lo..g_hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_desc("|a / a_r|, dB")
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            [(f_lo, -3.0), (f_hi, -3.0)],
            BLACK.mix(0.4),
        ))
        .map_err(err)?;
    for (i, (c, line)) in curves.iter().zip(&lines).enumerate() {
        let pts = line.iter().map(|(f, t)| (*f, db(*t).clamp(g_lo, g_hi)));
        chart
            .draw_series(LineSeries::new(pts, COLOURS[i].stroke_width(2)))
            .map_err(err)?
            .label(format!("{} (model)", NAMES[i]))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], COLOURS[i]));
        if let Some(m) = &c.measured {
            chart
                .draw_series(
                    m.tracking_hz
                        .iter()
                        .zip(&m.tracking)
                        .filter(|(f, _)| in_band(**f))
                        .map(|(f, t)| {
                            Circle::new((*f, db(*t).clamp(g_lo, g_hi)), 4, COLOURS[i].filled())
                        }),
                )
                .map_err(err)?
                .label(format!("{} (measured, lockstep)", NAMES[i]))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, COLOURS[i].filled()));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(err)?;

    let unwrapped: Vec<Vec<(f64, f64)>> = lines
        .iter()
        .map(|line| unwrap_deg(line.iter().map(|(f, t)| (*f, t.arg().to_degrees()))))
        .collect();
    let (p_lo, p_hi) = unwrapped
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.1), h.max(p.1))
        });
    let (p_lo, p_hi) = if p_hi > p_lo {
        (
            (p_lo / 90.0).floor() * 90.0 - 45.0,
            (p_hi / 90.0).ceil() * 90.0 + 45.0,
        )
    } else {
        (-360.0, 90.0)
    };
    let mut chart = ChartBuilder::on(&panels[1])
        .caption(
            "phase of a / a_r (unwrapped along the model)",
            ("sans-serif", 22),
        )
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), p_lo..p_hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .x_label_formatter(&|f| format!("{f:.0}"))
        .y_desc("∠(a / a_r), deg")
        .draw()
        .map_err(err)?;
    for (i, (c, line)) in curves.iter().zip(&unwrapped).enumerate() {
        chart
            .draw_series(LineSeries::new(
                line.iter().copied(),
                COLOURS[i].stroke_width(2),
            ))
            .map_err(err)?;
        if let Some(m) = &c.measured {
            let pts: Vec<_> = m
                .tracking_hz
                .iter()
                .zip(&m.tracking)
                .filter(|(f, _)| in_band(**f))
                .filter_map(|(f, t)| {
                    let near = nearest_branch(line, *f, t.arg().to_degrees())?;
                    Some(Circle::new((*f, near), 4, COLOURS[i].filled()))
                })
                .collect();
            chart.draw_series(pts).map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// The phase made continuous along increasing frequency, degrees.
pub fn unwrap_deg(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut offset = 0.0;
    for (f, p) in points {
        if let Some(&(_, last)) = out.last() {
            let step = p + offset - last;
            offset -= 360.0 * (step / 360.0).round();
        }
        out.push((f, p + offset));
    }
    out
}

/// `phase_deg` moved by whole turns to the branch nearest `line` at `f_hz`.
fn nearest_branch(line: &[(f64, f64)], f_hz: f64, phase_deg: f64) -> Option<f64> {
    let at = line
        .iter()
        .min_by(|a, b| (a.0 - f_hz).abs().total_cmp(&(b.0 - f_hz).abs()))?
        .1;
    Some(phase_deg + 360.0 * ((at - phase_deg) / 360.0).round())
}

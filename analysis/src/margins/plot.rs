//! `margins.png`: the Bode plot of the loop gain L (magnitude and phase) and the
//! closed-loop |a / a_r|, without and with notches; lines from the linearised loop, points
//! measured through the process set.

use std::path::Path;

use plotters::prelude::*;

use crate::plot::{err, register_font};

use super::{Curves, Report};

const COLOURS: [RGBColor; 2] = [RGBColor(200, 40, 40), RGBColor(30, 90, 200)];
const NAMES: [&str; 2] = ["without notches", "with notches"];

/// Draws the three panels to `path` (1200 × 1300 px).
pub fn png(report: &Report, curves: &[Curves; 2], path: &Path) -> anyhow::Result<()> {
    register_font()?;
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
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -60.0f64..40.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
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
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -180.0f64..180.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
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
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -40.0f64..30.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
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

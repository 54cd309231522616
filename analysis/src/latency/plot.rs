//! `latency.png`: each figure's latency against percentile (log scale), and the loop
//! latency over the run. The font is shipped in `data/fonts` (no system font library).

use std::path::Path;

use plotters::prelude::*;

use crate::plot::{err, register_font};

use super::report::LatencyReport;

/// Draws the report.
pub fn png(report: &LatencyReport, loop_series: &[(u64, u64)], path: &Path) -> anyhow::Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, (1200, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(560);
    let curves: Vec<(String, Vec<(f64, f64)>)> = report
        .figures
        .iter()
        .chain(&report.baselines)
        .filter(|f| f.count > 0)
        .map(|f| {
            let pts = f
                .hist()
                .iter_quantiles(1)
                .map(|v| {
                    // x: number of nines, -log10(1 - q), capped at 5 (99.999 %).
                    let q = v.quantile_iterated_to().min(0.99999);
                    (
                        -(1.0 - q).log10(),
                        (v.value_iterated_to().max(1) as f64) * 1e-3,
                    )
                })
                .collect();
            (f.key.clone(), pts)
        })
        .collect();
    let ymax = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|x| x.1))
        .fold(1.0f64, f64::max)
        * 2.0;
    let mut chart = ChartBuilder::on(&top)
        .caption(
            format!(
                "latency at {} Hz, {} cycles, {} deadline misses",
                report.rate_hz, report.cycles, report.deadline_misses
            ),
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0f64..5.0, (0.01f64..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("percentile (0 = 0 %, 1 = 90 %, 2 = 99 %, 3 = 99.9 %, 4 = 99.99 %)")
        .y_desc("latency, µs (log)")
        .draw()
        .map_err(err)?;
    for (i, (name, pts)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;

    let t = |k: u64| k as f64 / report.rate_hz;
    let tmax = loop_series.last().map_or(1.0, |p| t(p.0)).max(1e-3);
    let lmax = loop_series
        .iter()
        .map(|p| p.1 as f64 * 1e-3)
        .fold(1.0f64, f64::max)
        * 2.0;
    let mut over = ChartBuilder::on(&bottom)
        .caption(
            "whole loop over the run (worst per bucket)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0f64..tmax, (0.1f64..lmax).log_scale())
        .map_err(err)?;
    over.configure_mesh()
        .x_desc("time, s")
        .y_desc("loop latency, µs (log)")
        .draw()
        .map_err(err)?;
    over.draw_series(LineSeries::new(
        loop_series
            .iter()
            .map(|p| (t(p.0), (p.1.max(1) as f64) * 1e-3)),
        BLUE.stroke_width(1),
    ))
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

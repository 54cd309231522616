//! The spectrum's figure: PSA against frequency (log), the reference's beside a
//! recording's, and the motion's PGA (the spectrum's rigid limit) dashed.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::SpectrumReport;
use crate::plot::{err, register_font, upper_right_legend};

const SIZE: (u32, u32) = (1400, 900);
const MEASURED: RGBColor = RGBColor(30, 90, 200);
const REFERENCE: RGBColor = RGBColor(90, 90, 90);
const RRS: RGBColor = RGBColor(200, 40, 40);

/// Draws `r` as a PNG at `path`.
pub fn draw(r: &SpectrumReport, path: &Path) -> anyhow::Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let f_lo = r.frequency_hz.first().copied().unwrap_or(1.0);
    let f_hi = r
        .frequency_hz
        .last()
        .copied()
        .unwrap_or(2.0)
        .max(f_lo * 1.01);
    let band_top = r.rrs.iter().flat_map(|j| {
        j.points
            .iter()
            .map(|p| p.rrs_g * j.tolerance_high.max(p.ratio))
    });
    let top = r
        .pseudo_acceleration_g
        .iter()
        .copied()
        .chain(r.reference_pseudo_acceleration_g.iter().flatten().copied())
        .chain(band_top)
        .fold(r.pga_g, f64::max);
    let top = if top > 0.0 { top * 1.1 } else { 1.0 };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "response spectrum, {} % damping: {}",
                r.damping * 100.0,
                r.source
            ),
            ("sans-serif", 24),
        )
        .margin(20)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), 0.0..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc("pseudo-acceleration, g")
        .x_labels(12)
        .x_label_formatter(&|f| {
            if *f >= 1.0 {
                format!("{f:.0}")
            } else {
                format!("{f:.1}")
            }
        })
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    let curve = |v: &[f64]| -> Vec<(f64, f64)> {
        r.frequency_hz
            .iter()
            .copied()
            .zip(v.iter().copied())
            .collect()
    };
    if let Some(j) = &r.rrs {
        draw_rrs(&mut chart, j, (f_lo, f_hi))?;
    }
    if let Some(reference) = &r.reference_pseudo_acceleration_g {
        chart
            .draw_series(LineSeries::new(curve(reference), REFERENCE.stroke_width(2)))
            .map_err(err)?
            .label("reference a_r")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], REFERENCE.stroke_width(3)));
    }
    chart
        .draw_series(LineSeries::new(
            curve(&r.pseudo_acceleration_g),
            MEASURED.stroke_width(3),
        ))
        .map_err(err)?
        .label(if r.reference_pseudo_acceleration_g.is_some() {
            "measured table acceleration (TRS)"
        } else {
            "the record"
        })
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], MEASURED.stroke_width(3)));
    chart
        .draw_series(DashedLineSeries::new(
            [(f_lo, r.pga_g), (f_hi, r.pga_g)],
            8,
            6,
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label(format!("PGA {:.3} g", r.pga_g))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    upper_right_legend!(chart)?;
    root.present().map_err(err)
}

/// The RRS (red), its band (dashed) and the judged TRS points (filled: in the band).
fn draw_rrs<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<LogCoord<f64>, RangedCoordf64>>,
    j: &super::rrs::RrsJudgement,
    (f_lo, f_hi): (f64, f64),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let visible = |p: &&super::rrs::RrsPoint| (f_lo..=f_hi).contains(&p.frequency_hz);
    // Through the table's own corners and the judged points.
    let mut through: Vec<(f64, f64)> = j
        .rrs_points
        .iter()
        .map(|p| (p[0], p[1]))
        .chain(j.points.iter().map(|p| (p.frequency_hz, p.rrs_g)))
        .filter(|p| (f_lo..=f_hi).contains(&p.0))
        .collect();
    through.sort_by(|a, b| a.0.total_cmp(&b.0));
    let line = |k: f64| -> Vec<(f64, f64)> { through.iter().map(|(f, a)| (*f, k * a)).collect() };
    chart
        .draw_series(LineSeries::new(line(1.0), RRS.stroke_width(3)))
        .map_err(err)?
        .label(format!("RRS ({})", if j.pass { "met" } else { "not met" }))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RRS.stroke_width(3)));
    for k in [j.tolerance_low, j.tolerance_high] {
        chart
            .draw_series(DashedLineSeries::new(line(k), 8, 6, RRS.stroke_width(1)))
            .map_err(err)?;
    }
    chart
        .draw_series(j.points.iter().filter(visible).map(|p| {
            let style = if p.pass {
                MEASURED.filled()
            } else {
                RRS.filled()
            };
            Circle::new((p.frequency_hz, p.trs_g), 5, style)
        }))
        .map_err(err)?;
    Ok(())
}

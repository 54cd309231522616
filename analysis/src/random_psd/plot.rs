//! The random test's figure: the control PSD against the target (log–log), with the
//! tolerance band (dashed) and the abort band (dotted).

use std::path::Path;

use plotters::prelude::*;

use super::PsdReport;
use crate::plot::{err, register_font, upper_right_legend};

const SIZE: (u32, u32) = (1400, 900);
const CONTROL: RGBColor = RGBColor(30, 90, 200);
const TARGET: RGBColor = RGBColor(200, 40, 40);
const ABORT: RGBColor = RGBColor(120, 120, 120);

/// Draws `r` as a PNG at `path`.
pub fn draw(r: &PsdReport, path: &Path) -> anyhow::Result<()> {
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
    let abort = 10f64.powf(r.abort_db / 10.0);
    let positive = |v: &f64| *v > 0.0 && v.is_finite();
    let top = r
        .psd_m2_s4_hz
        .iter()
        .chain(&r.target_m2_s4_hz)
        .copied()
        .filter(positive)
        .map(|v| v * abort)
        .fold(f64::MIN_POSITIVE, f64::max)
        * 2.0;
    let bottom = r
        .psd_m2_s4_hz
        .iter()
        .chain(&r.target_m2_s4_hz)
        .copied()
        .filter(positive)
        .map(|v| v / abort)
        .fold(top, f64::min)
        / 2.0;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "random test: {} ({}; {:.0} dof, {:.1} % of lines within ±{} dB, rms {:+.1} %)",
                r.source,
                if r.pass { "PASS" } else { "FAIL" },
                r.dof,
                100.0 * r.share_within,
                r.tolerance_db,
                100.0 * r.rms_error
            ),
            ("sans-serif", 22),
        )
        .margin(20)
        .margin_right(32)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), (bottom..top).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frequency, Hz")
        .y_desc("PSD, (m/s²)²/Hz")
        .x_labels(12)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    let curve = |v: &[f64], k: f64| -> Vec<(f64, f64)> {
        r.frequency_hz
            .iter()
            .copied()
            .zip(v.iter().map(|p| p * k))
            .filter(|(_, p)| positive(p))
            .collect()
    };
    let tol = 10f64.powf(r.tolerance_db / 10.0);
    chart
        .draw_series(LineSeries::new(
            curve(&r.target_m2_s4_hz, 1.0),
            TARGET.stroke_width(3),
        ))
        .map_err(err)?
        .label("target")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], TARGET.stroke_width(3)));
    for k in [tol, 1.0 / tol] {
        chart
            .draw_series(DashedLineSeries::new(
                curve(&r.target_m2_s4_hz, k),
                8,
                6,
                TARGET.stroke_width(1),
            ))
            .map_err(err)?;
    }
    for k in [abort, 1.0 / abort] {
        chart
            .draw_series(DashedLineSeries::new(
                curve(&r.target_m2_s4_hz, k),
                2,
                5,
                ABORT.stroke_width(1),
            ))
            .map_err(err)?;
    }
    chart
        .draw_series(LineSeries::new(
            curve(&r.psd_m2_s4_hz, 1.0),
            CONTROL.stroke_width(2),
        ))
        .map_err(err)?
        .label("control PSD (measured table acceleration)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], CONTROL.stroke_width(3)));
    upper_right_legend!(chart)?;
    root.present().map_err(err)
}

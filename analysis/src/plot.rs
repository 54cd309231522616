//! What every figure shares: the shipped font and the plotting error in words.

static FONT: &[u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");

/// Registers the shipped font as `sans-serif` (every figure of the project uses it; no
/// system font library).
pub fn register_font() -> anyhow::Result<()> {
    plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT)
        .map_err(|_| anyhow::anyhow!("the shipped font does not load"))
}

/// A plotting backend's error, as a sentence.
pub fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("cannot draw the figure: {e:?}")
}

/// The legend, upper right, on any chart (the log-axis charts have no common type with
/// `report::plot::legend`'s); evaluates to the draw's `anyhow::Result<()>`.
macro_rules! upper_right_legend {
    ($chart:expr) => {
        $chart
            .configure_series_labels()
            .background_style(plotters::style::colors::WHITE.mix(0.85))
            .border_style(plotters::style::colors::BLACK)
            .label_font(("sans-serif", 16))
            .position(plotters::chart::SeriesLabelPosition::UpperRight)
            .draw()
            .map_err($crate::plot::err)
    };
}
pub(crate) use upper_right_legend;

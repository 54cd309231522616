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

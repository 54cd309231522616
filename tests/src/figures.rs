//! Checks of drawn figures and recomputations by the official Python reader.

use std::path::Path;

/// (width, height, variance of the grey level, share of coloured pixels) of a PNG: the
/// axes, grid and text are grey; only the data series are in colour.
pub fn png_stats(path: &Path) -> (u32, u32, f64, f64) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = &buf[..info.buffer_size()];
    let grey: Vec<f64> = px
        .chunks(channels)
        .map(|p| p.iter().take(3).map(|v| *v as f64).sum::<f64>() / 3.0_f64.min(channels as f64))
        .collect();
    let mean = grey.iter().sum::<f64>() / grey.len() as f64;
    let var = grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / grey.len() as f64;
    let coloured = px
        .chunks(channels)
        .filter(|p| {
            let (lo, hi) = p
                .iter()
                .take(3)
                .fold((255u8, 0u8), |(l, h), v| (l.min(*v), h.max(*v)));
            hi - lo > 60
        })
        .count();
    (
        info.width,
        info.height,
        var,
        coloured as f64 / grey.len() as f64,
    )
}

/// How many pixels of the PNG at `path` are within 40 of `rgb` in every channel.
pub fn pixels_of(path: &Path, rgb: (u8, u8, u8)) -> usize {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let near = |a: u8, b: u8| a.abs_diff(b) <= 40;
    buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|p| near(p[0], rgb.0) && near(p[1], rgb.1) && near(p[2], rgb.2))
        .count()
}

/// Asserts that `path` is a PNG of `size` with data drawn on it: not blank (grey-level
/// variance above what a white page has) and with coloured pixels (axes, grid and text are
/// grey; only data series are in colour).
#[track_caller]
pub fn assert_figure(path: &Path, size: (u32, u32)) {
    assert_figure_with(path, size, true);
}

/// [`assert_figure`], the coloured-pixel check only if `data` (a run that tripped before a
/// series began draws its axes and says so in the title).
#[track_caller]
pub fn assert_figure_with(path: &Path, size: (u32, u32), data: bool) {
    let (w, h, var, coloured) = png_stats(path);
    eprintln!(
        "RESULT figure {}: {w}x{h}, grey variance {var:.0}, coloured {:.2} %",
        path.display(),
        100.0 * coloured
    );
    assert_eq!((w, h), size, "{}", path.display());
    assert!(
        var > 150.0,
        "{} looks blank: variance {var}",
        path.display()
    );
    assert!(
        !data || coloured > 1e-3,
        "{} has no data drawn: {coloured}",
        path.display()
    );
}

/// (rms, max) of the tracking error a recording holds from its config's `report_after_s`,
/// recomputed by the official Python `mcap` reader (`python/error_stats.py`), m/s².
pub fn error_stats(mcap: &Path) -> (f64, f64) {
    let py = std::process::Command::new(crate::python::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("python/error_stats.py"))
        .arg(mcap)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&py.stdout);
    assert!(
        py.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    (
        v["rms_m_s2"].as_f64().unwrap(),
        v["max_m_s2"].as_f64().unwrap(),
    )
}

//! A test response spectrum (TRS) judged against its required one (RRS): at every
//! ⅙-octave point of the RRS table's span, the TRS of the measured motion at the RRS's
//! damping, within [tolerance_low, tolerance_high] × the RRS.

use controller::history::G_M_S2;
use controller::reference::ReferenceKind;
use dsp::response_spectrum::{pseudo_acceleration, sixth_octave_hz};
use dsp::spectral_matching::rrs_at;
use serde::{Deserialize, Serialize};

/// One judged point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RrsPoint {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// The RRS there, g.
    pub rrs_g: f64,
    /// The TRS of the measured motion, g.
    pub trs_g: f64,
    /// TRS / RRS.
    pub ratio: f64,
    /// Within the band.
    pub pass: bool,
}

/// The TRS against the RRS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RrsJudgement {
    /// Damping ratio of both.
    pub damping: f64,
    /// The band, as shares of the RRS.
    pub tolerance_low: f64,
    /// …
    pub tolerance_high: f64,
    /// The RRS table, (Hz, g).
    pub rrs_points: Vec<[f64; 2]>,
    /// Every ⅙-octave point of the table's span.
    pub points: Vec<RrsPoint>,
    /// Every point passed.
    pub pass: bool,
    /// The smallest and the largest ratio.
    pub ratio_min: f64,
    /// …
    pub ratio_max: f64,
}

/// Judges `measured_m_s2` (sampled every `dt_s`) against `kind`'s RRS; None if `kind` is not
/// an `rrs` reference or the motion is shorter than two samples.
pub fn judge(measured_m_s2: &[f64], dt_s: f64, kind: &ReferenceKind) -> Option<RrsJudgement> {
    let ReferenceKind::Rrs {
        points,
        damping,
        tolerance_low,
        tolerance_high,
        ..
    } = kind
    else {
        return None;
    };
    let table: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[1])).collect();
    let (lo, hi) = (table.first()?.0, table.last()?.0);
    let judged: Vec<RrsPoint> = sixth_octave_hz(lo, hi)
        .into_iter()
        .map(|f| {
            let rrs_g = rrs_at(&table, f)?;
            let trs_g = pseudo_acceleration(measured_m_s2, dt_s, f, *damping)? / G_M_S2;
            let ratio = trs_g / rrs_g;
            Some(RrsPoint {
                frequency_hz: f,
                rrs_g,
                trs_g,
                ratio,
                pass: (*tolerance_low..=*tolerance_high).contains(&ratio),
            })
        })
        .collect::<Option<_>>()?;
    let ratio_min = judged.iter().map(|p| p.ratio).fold(f64::INFINITY, f64::min);
    let ratio_max = judged.iter().map(|p| p.ratio).fold(0.0, f64::max);
    Some(RrsJudgement {
        damping: *damping,
        tolerance_low: *tolerance_low,
        tolerance_high: *tolerance_high,
        rrs_points: points.clone(),
        pass: !judged.is_empty() && judged.iter().all(|p| p.pass),
        points: judged,
        ratio_min,
        ratio_max,
    })
}

impl RrsJudgement {
    /// The pass/fail table.
    pub fn render(&self) -> String {
        use std::fmt::Write;
        let mut s = format!(
            "TRS against the RRS ({} % damping, band {:.0}-{:.0} %): {}\n{:>12} {:>8} {:>8} {:>7}\n",
            self.damping * 100.0,
            self.tolerance_low * 100.0,
            self.tolerance_high * 100.0,
            if self.pass { "PASS" } else { "FAIL" },
            "frequency Hz",
            "RRS g",
            "TRS g",
            "TRS/RRS"
        );
        for p in &self.points {
            let _ = writeln!(
                s,
                "{:>12.3} {:>8.4} {:>8.4} {:>6.1}%{}",
                p.frequency_hz,
                p.rrs_g,
                p.trs_g,
                p.ratio * 100.0,
                if p.pass { "" } else { "  out of band" }
            );
        }
        s
    }
}

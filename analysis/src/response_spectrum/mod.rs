//! `shaketable spectrum`: the pseudo-acceleration response spectrum of a motion (issue #33
//! item 1): the table's measured acceleration in a recording (its test response spectrum,
//! TRS, with the reference's beside it), or a time-history record (`.AT2`, or one value per
//! line). The numerics are `dsp::response_spectrum` (Nigam–Jennings: the record a
//! straight line between samples, each oscillator advanced exactly over each step).

mod plot;
pub mod rrs;

use std::path::Path;

use anyhow::Context;
use controller::history::G_M_S2;
pub use dsp::response_spectrum::STANDARD_ZETA;
use dsp::response_spectrum::{sixth_octave_hz, spectrum};
use serde::{Deserialize, Serialize};

pub use plot::draw;

/// What the motion is (its unit, when the file does not say).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Standard gravity, 9.80665 m/s².
    G,
    /// m/s².
    #[value(name = "m/s2")]
    #[serde(rename = "m/s2")]
    MS2,
}

/// A motion read from a file, in m/s².
#[derive(Debug, Clone)]
pub struct Motion {
    /// What it is, in words (a recording's table acceleration, or a record's name).
    pub source: String,
    /// The acceleration, m/s².
    pub samples_m_s2: Vec<f64>,
    /// Sample interval, s.
    pub dt_s: f64,
    /// A recording's reference acceleration a_r over the same cycles, m/s².
    pub reference_m_s2: Option<Vec<f64>>,
    /// Cycles absent from the recording within its range (held at the last value).
    pub missing_samples: u64,
    /// A recording that ends early: where it was cut, and why.
    pub damage: Option<String>,
    /// A recording's reference, when its configuration is known (an `rrs` one is judged).
    pub reference_kind: Option<controller::reference::ReferenceKind>,
}

/// How to read a time-history record (a recording carries its own).
#[derive(Debug, Clone, Copy, Default)]
pub struct RecordFormat {
    /// Sample interval, s: needed for a one-column file; for an `.AT2` or a recording it
    /// must agree with the file's own when given.
    pub dt_s: Option<f64>,
    /// The unit of a one-column file (an `.AT2` is in g, a recording in m/s²).
    pub unit: Option<Unit>,
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Reads `path`: an MCAP recording (by its magic) or a time-history record.
pub fn read_motion(path: &Path, format: RecordFormat) -> anyhow::Result<Motion> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if bytes.starts_with(MCAP_MAGIC) {
        anyhow::ensure!(
            format.unit.is_none(),
            "--unit: a recording's acceleration is in m/s² (the flag is for a one-column record)"
        );
        return from_recording(&bytes, format.dt_s, path);
    }
    let text = String::from_utf8(bytes).map_err(|_| {
        anyhow::anyhow!("{}: neither an MCAP file nor a text record", path.display())
    })?;
    let h = controller::history::parse(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let dt_s = match (h.dt_s, format.dt_s) {
        (Some(file), Some(flag)) => {
            anyhow::ensure!(
                (file - flag).abs() <= 1e-9 * file,
                "--dt {flag}: the record's header says DT = {file} s"
            );
            file
        }
        (Some(file), None) => file,
        (None, Some(flag)) => flag,
        (None, None) => anyhow::bail!(
            "{}: a one-column record needs --dt (its sample interval, s)",
            path.display()
        ),
    };
    anyhow::ensure!(
        dt_s.is_finite() && dt_s > 0.0,
        "--dt {dt_s}: must be a sample interval > 0 s"
    );
    let unit_m_s2 = match (h.dt_s.is_some(), format.unit) {
        (true, Some(Unit::MS2)) => anyhow::bail!("--unit m/s2: an .AT2 record is in g"),
        (true, _) | (false, Some(Unit::G)) => G_M_S2,
        (false, _) => 1.0,
    };
    anyhow::ensure!(
        h.samples.len() >= 2,
        "{}: {} sample(s); a spectrum needs at least two",
        path.display(),
        h.samples.len()
    );
    Ok(Motion {
        source: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        ),
        samples_m_s2: h.samples.iter().map(|v| v * unit_m_s2).collect(),
        dt_s,
        reference_m_s2: None,
        missing_samples: 0,
        damage: None,
        reference_kind: None,
    })
}

/// The table's measured acceleration (sensor messages) and the reference (drives), by
/// cycle, over the cycles the recording holds; a cycle absent holds the last value.
fn from_recording(bytes: &[u8], dt_flag: Option<f64>, path: &Path) -> anyhow::Result<Motion> {
    let rec =
        recorder::reader::read(bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let cfg = rec
        .meta("config")
        .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok());
    let rate_hz = cfg.as_ref().map(|c| c.rate_hz);
    let dt_s = match (rate_hz, dt_flag) {
        (Some(r), Some(flag)) => {
            anyhow::ensure!(
                (1.0 / r - flag).abs() <= 1e-9 / r,
                "--dt {flag}: the recording's loop runs at {r} Hz"
            );
            flag
        }
        (Some(r), None) => 1.0 / r,
        (None, Some(flag)) => flag,
        (None, None) => anyhow::bail!(
            "{}: the recording has no configuration to give its rate; pass --dt",
            path.display()
        ),
    };
    let samples: Vec<(u64, f64)> = rec
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
        .map(|s| (s.cycle, s.acceleration_m_s2))
        .collect();
    let (measured, missing) = by_cycle(&samples);
    anyhow::ensure!(
        measured.len() >= 2,
        "{}: {} sensor sample(s); a spectrum needs at least two",
        path.display(),
        measured.len()
    );
    let first = samples.iter().map(|s| s.0).min().unwrap_or(0);
    let drives: Vec<(u64, f64)> = rec
        .drives
        .iter()
        .filter(|d| d.cycle >= first && d.cycle < first + measured.len() as u64)
        .map(|d| (d.cycle, d.reference_m_s2))
        .collect();
    let reference = (!drives.is_empty()).then(|| {
        let mut r = vec![0.0; measured.len()];
        let mut last = 0.0;
        let mut at = drives.iter().peekable();
        for (i, v) in r.iter_mut().enumerate() {
            let k = first + i as u64;
            while let Some(d) = at.next_if(|d| d.0 <= k) {
                last = d.1;
            }
            *v = last;
        }
        r
    });
    Ok(Motion {
        source: format!(
            "{}: the table's measured acceleration",
            path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into()
            )
        ),
        samples_m_s2: measured,
        dt_s,
        reference_m_s2: reference,
        missing_samples: missing,
        damage: rec.damage,
        reference_kind: cfg.map(|c| c.controller.reference),
    })
}

/// `(cycle, value)` pairs as a series from the first cycle to the last, a cycle absent
/// holding the last value (a repeated cycle keeps its first); and how many were absent.
pub(crate) fn by_cycle(samples: &[(u64, f64)]) -> (Vec<f64>, u64) {
    let mut sorted = samples.to_vec();
    sorted.sort_by_key(|s| s.0);
    sorted.dedup_by_key(|s| s.0);
    let (Some(first), Some(last)) = (sorted.first(), sorted.last()) else {
        return (Vec::new(), 0);
    };
    let n = (last.0 - first.0 + 1) as usize;
    let mut out = Vec::with_capacity(n);
    let mut held = first.1;
    let mut at = sorted.iter().peekable();
    for k in first.0..=last.0 {
        if let Some(s) = at.next_if(|s| s.0 == k) {
            held = s.1;
        }
        out.push(held);
    }
    let missing = (n - sorted.len()) as u64;
    (out, missing)
}

/// The spectrum's frequencies: the ⅙-octave points 2^(k/6) Hz in `[lo, hi]`.
pub fn frequencies_hz(lo_hz: f64, hi_hz: f64) -> anyhow::Result<Vec<f64>> {
    anyhow::ensure!(
        lo_hz.is_finite() && lo_hz > 0.0,
        "--from-hz {lo_hz}: must be > 0 Hz"
    );
    anyhow::ensure!(
        hi_hz.is_finite() && hi_hz >= lo_hz,
        "--to-hz {hi_hz}: must be at least --from-hz ({lo_hz} Hz)"
    );
    let f = sixth_octave_hz(lo_hz, hi_hz);
    anyhow::ensure!(
        !f.is_empty(),
        "--from-hz {lo_hz} --to-hz {hi_hz}: no 1/6-octave point (2^(k/6) Hz) in between"
    );
    Ok(f)
}

/// `spectrum.json`: a motion's pseudo-acceleration response spectrum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectrumReport {
    /// Damping ratio of the oscillators (0.05: 5 %).
    pub damping: f64,
    /// The oscillators' natural frequencies, Hz (⅙-octave points).
    pub frequency_hz: Vec<f64>,
    /// Pseudo-acceleration ω² max|x| at each frequency, g.
    pub pseudo_acceleration_g: Vec<f64>,
    /// A recording's reference a_r: its spectrum at the same frequencies, g.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_pseudo_acceleration_g: Option<Vec<f64>>,
    /// Peak |acceleration| of the motion (the spectrum's rigid limit), g.
    pub pga_g: f64,
    /// What the motion is.
    pub source: String,
    /// Samples, and their interval, s.
    pub samples: usize,
    /// Sample interval, s.
    pub dt_s: f64,
    /// Half the sample rate, Hz: above it, the spectrum is that of the straight line
    /// between samples (a record's content there is not known).
    pub nyquist_hz: f64,
    /// Cycles absent from a recording (held at the last value).
    pub missing_samples: u64,
    /// Where a damaged recording was cut.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damage: Option<String>,
    /// How it was computed.
    pub algorithm: String,
    /// A recording of an `rrs` reference: its TRS judged against the RRS.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rrs: Option<rrs::RrsJudgement>,
}

/// The algorithm, as the report states it.
pub const ALGORITHM: &str = "Nigam-Jennings (1969): the record a straight line between \
     samples, each oscillator advanced exactly over each step (matrix exponential), steps \
     split to at most T/20";

/// The spectrum of `m` at `frequency_hz`, damping `zeta`.
pub fn compute(m: &Motion, frequency_hz: Vec<f64>, zeta: f64) -> anyhow::Result<SpectrumReport> {
    anyhow::ensure!(
        zeta.is_finite() && (0.0..1.0).contains(&zeta),
        "--damping {zeta}: must be a ratio in [0, 1)"
    );
    let in_g = |a: &[f64]| -> anyhow::Result<Vec<f64>> {
        let s = spectrum(a, m.dt_s, &frequency_hz, zeta)
            .context("the motion has fewer than two samples")?;
        Ok(s.into_iter().map(|v| v / G_M_S2).collect())
    };
    Ok(SpectrumReport {
        damping: zeta,
        pseudo_acceleration_g: in_g(&m.samples_m_s2)?,
        reference_pseudo_acceleration_g: m.reference_m_s2.as_deref().map(in_g).transpose()?,
        frequency_hz,
        pga_g: m.samples_m_s2.iter().fold(0.0f64, |p, a| p.max(a.abs())) / G_M_S2,
        source: m.source.clone(),
        samples: m.samples_m_s2.len(),
        dt_s: m.dt_s,
        nyquist_hz: 0.5 / m.dt_s,
        missing_samples: m.missing_samples,
        damage: m.damage.clone(),
        algorithm: ALGORITHM.to_owned(),
        rrs: m
            .reference_kind
            .as_ref()
            .and_then(|k| rrs::judge(&m.samples_m_s2, m.dt_s, k)),
    })
}

impl SpectrumReport {
    /// The table printed by `shaketable spectrum`.
    pub fn render(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} samples at {} s, PGA {:.4} g; damping {} %",
            self.source,
            self.samples,
            self.dt_s,
            self.pga_g,
            self.damping * 100.0
        );
        if let Some(d) = &self.damage {
            let _ = writeln!(s, "the recording is damaged; read up to: {d}");
        }
        if self.missing_samples > 0 {
            let _ = writeln!(
                s,
                "{} cycles absent from the recording (held at the last value)",
                self.missing_samples
            );
        }
        if self
            .frequency_hz
            .last()
            .is_some_and(|f| *f > self.nyquist_hz)
        {
            let _ = writeln!(
                s,
                "above {} Hz (half the sample rate) the spectrum is that of the straight line \
                 between samples",
                self.nyquist_hz
            );
        }
        let reference = self.reference_pseudo_acceleration_g.as_ref();
        let _ = writeln!(
            s,
            "{:>12} {:>10} {:>12}{}",
            "frequency Hz",
            "period s",
            "PSA g",
            if reference.is_some() {
                "  reference PSA g"
            } else {
                ""
            }
        );
        for (i, (f, a)) in self
            .frequency_hz
            .iter()
            .zip(&self.pseudo_acceleration_g)
            .enumerate()
        {
            let _ = write!(s, "{f:>12.3} {:>10.4} {a:>12.4}", 1.0 / f);
            if let Some(r) = reference {
                let _ = write!(s, "  {:>15.4}", r[i]);
            }
            let _ = writeln!(s);
        }
        if let Some(j) = &self.rrs {
            s.push_str(&j.render());
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absent_cycles_hold_the_last_value_and_are_counted() {
        let (v, missing) = by_cycle(&[(12, 3.0), (10, 1.0), (13, 4.0), (10, 9.0)]);
        assert_eq!(v, vec![1.0, 1.0, 3.0, 4.0]);
        assert_eq!(missing, 1);
        assert_eq!(by_cycle(&[]), (Vec::new(), 0));
    }

    #[test]
    fn frequencies_are_checked_and_named() {
        assert_eq!(frequencies_hz(1.0, 2.0).unwrap().len(), 7);
        for (lo, hi, flag) in [
            (0.0, 1.0, "--from-hz"),
            (2.0, 1.0, "--to-hz"),
            (1.1, 1.11, "no 1/6"),
        ] {
            let e = frequencies_hz(lo, hi).unwrap_err().to_string();
            assert!(e.contains(flag), "{e}");
        }
    }
}

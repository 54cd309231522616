//! `shaketable report RUN.mcap --out DIR`: the figures a lab engineer reads after a run,
//! drawn from any recording (a truncated one too) in one streaming pass of bounded memory,
//! and `DIR/index.html` showing them with the run's metadata.
//!
//! Figures (PNG, plotters): estimated resonance frequencies beside the plant's truth
//! (the paper's Figs. 7, 11); reference, measured acceleration and tracking error, with the
//! window around the largest error (Figs. 10, 14, 15); power spectra of the response and of
//! the error (Fig. 13); the notch sets' centres and depths and when each took effect; the
//! drive and the excitation's share of it; deadline misses and trips.

pub mod collect;
pub mod compare;
mod html;
mod plot;

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use protocol::event;
use recorder::reader::{Item, Message, Stream};

use collect::{Envelope, Points, Welch, Zoom};

/// Welch segment length, s (resolution 1/len; at 10 kHz, 8 192 samples).
const WELCH_S: f64 = 0.8;
/// The zoomed window around the largest error, s.
const ZOOM_S: f64 = 0.25;
/// Events kept (the first; a run trips once).
const MAX_EVENTS: usize = 256;

/// Everything the figures need, gathered in one pass.
#[derive(Debug)]
pub struct Collected {
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The loop rate, Hz (from the recorded config).
    pub rate_hz: f64,
    /// Whether the rate came from the recorded config (else the default was assumed).
    pub rate_known: bool,
    /// The plant's acceleration response peaks at the start, Hz (from the recorded config:
    /// what the summary calls the true resonances; the truth topic carries the poles).
    pub peaks_hz: Vec<f64>,
    /// The error statistics start at this cycle (the config's `report_after_s`).
    pub report_from: u64,
    /// Reference acceleration a_r, m/s² (drive messages).
    pub reference: Envelope,
    /// Measured table acceleration, m/s² (drive messages).
    pub measured: Envelope,
    /// Tracking error a_r − a, m/s².
    pub error: Envelope,
    /// Valve drive (normalised).
    pub drive: Envelope,
    /// The excitation's part of the drive.
    pub excitation: Envelope,
    /// PSD of the measured acceleration (sensor messages).
    pub response_psd: Option<Welch>,
    /// PSD of the tracking error.
    pub error_psd: Option<Welch>,
    /// The window around the largest tracking error.
    pub zoom: Option<Zoom>,
    /// Detector estimates, Hz (status).
    pub estimates: Points<4>,
    /// The plant's natural frequencies, Hz (truth).
    pub truth: Points<4>,
    /// The plant's acceleration response peaks at each truth message, Hz: a plant built from
    /// the recorded config and stepped through its drift schedule (the peaks depend on the
    /// schedule's time only, not on the loop).
    pub truth_peaks: Points<4>,
    /// Single-bin transforms of a_r and a at chosen frequencies ([`Options::probe_hz`]).
    pub probes: Vec<Probe>,
    shadow: Option<(plant_sim::Plant, i32)>,
    /// Notch sets by effective cycle: centres, Hz, then depths at the centres, dB.
    pub notch_sets: Points<8>,
    /// Cycles at which the controller began to apply a new set (drive.notch_sequence).
    pub applied: Points<1>,
    /// Cumulative deadline misses (sensor).
    pub misses: Points<1>,
    /// Trips and degraded modes.
    pub events: Vec<protocol::Event>,
    /// Messages per channel.
    pub counts: BTreeMap<&'static str, u64>,
    /// Messages of a wrong schema, and on unknown channels.
    pub undecodable: u64,
    /// Messages on channels this reader does not know.
    pub foreign: u64,
    /// First and last cycle seen.
    pub cycles: Option<(u64, u64)>,
    /// Sum of squared errors, count and largest |error| from [`Self::report_from`] (the
    /// run summary's window).
    pub error_ss: (f64, u64, f64),
    /// Sum of squares, count and peak |a_r| of the reference from [`Self::report_from`].
    pub reference_ss: (f64, u64, f64),
    /// The whole run from cycle 0: peak |a| (sensor), peak |a_r| and |a_r − a| (drive).
    pub whole_run: plant_sim::WholeRun,
    /// The last notch set published.
    pub last_notch_set: Option<protocol::NotchSet>,
    /// The file ended with its footer.
    pub complete: bool,
    /// Where reading stopped early.
    pub damage: Option<String>,
}

impl Default for Collected {
    fn default() -> Self {
        Self {
            metadata: BTreeMap::new(),
            rate_hz: shaketable_bench::config::RunConfig::default().rate_hz,
            rate_known: false,
            peaks_hz: Vec::new(),
            report_from: 0,
            reference: Envelope::default(),
            measured: Envelope::default(),
            error: Envelope::default(),
            drive: Envelope::default(),
            excitation: Envelope::default(),
            response_psd: None,
            error_psd: None,
            zoom: None,
            estimates: Points::default(),
            truth: Points::default(),
            truth_peaks: Points::default(),
            probes: Vec::new(),
            shadow: None,
            notch_sets: Points::default(),
            applied: Points::default(),
            misses: Points::default(),
            events: Vec::new(),
            counts: BTreeMap::new(),
            undecodable: 0,
            foreign: 0,
            cycles: None,
            error_ss: (0.0, 0, 0.0),
            reference_ss: (0.0, 0, 0.0),
            whole_run: plant_sim::WholeRun::default(),
            last_notch_set: None,
            complete: false,
            damage: None,
        }
    }
}

fn padded<const N: usize>(values: &[f64], count: u32) -> [f64; N] {
    let mut out = [f64::NAN; N];
    for (o, v) in out.iter_mut().zip(values.iter().take(count as usize)) {
        *o = *v;
    }
    out
}

impl Collected {
    /// Seconds of cycle `k`.
    pub fn t_s(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz
    }

    fn metadata(&mut self, name: String, m: BTreeMap<String, String>) {
        if name == "shaketable"
            && let Some(cfg) = m
                .get("config")
                .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())
        {
            self.rate_hz = cfg.rate_hz;
            self.rate_known = true;
            self.report_from = (cfg.report_after_s * cfg.rate_hz).round() as u64;
            if let Ok(plant) = plant_sim::Plant::new(&cfg.plant, cfg.rate_hz) {
                self.peaks_hz = plant.resonance_peaks_hz(cfg.truth_derivative());
                self.shadow = Some((plant, cfg.truth_derivative()));
            }
        }
        self.metadata.insert(name, m);
    }

    fn seen(&mut self, k: u64) {
        self.cycles = Some(match self.cycles {
            None => (k, k),
            Some((a, b)) => (a.min(k), b.max(k)),
        });
    }

    fn count(&mut self, name: &'static str) {
        *self.counts.entry(name).or_default() += 1;
    }

    fn message(&mut self, m: Message) {
        let segment = ((WELCH_S * self.rate_hz) as usize).next_power_of_two();
        match m {
            Message::Sensor(s) => {
                self.count("sensor");
                self.seen(s.cycle);
                self.response_psd
                    .get_or_insert_with(|| Welch::new(segment))
                    .push(s.acceleration_m_s2);
                // The stop message of recordings made before session 10 carries a count of 0.
                if s.flags & protocol::flags::STOP == 0 {
                    self.whole_run.measured(s.cycle, s.acceleration_m_s2);
                }
                if s.flags & protocol::flags::STOP == 0 || s.deadline_misses > 0 {
                    self.misses.push(s.cycle, [s.deadline_misses as f64]);
                }
            }
            Message::Drive(d) => {
                self.count("drive");
                self.seen(d.cycle);
                self.reference.push(d.cycle, d.reference_m_s2);
                self.measured.push(d.cycle, d.acceleration_m_s2);
                if d.flags & protocol::flags::STOP == 0 {
                    self.whole_run
                        .commanded(d.reference_m_s2, d.acceleration_m_s2);
                }
                self.error.push(d.cycle, d.tracking_error_m_s2);
                self.drive.push(d.cycle, d.drive);
                self.excitation.push(d.cycle, d.excitation);
                let zoom_len = (ZOOM_S * self.rate_hz) as usize;
                let t_s = d.cycle as f64 / self.rate_hz;
                for p in &mut self.probes {
                    p.push(t_s, d.reference_m_s2, d.acceleration_m_s2);
                }
                self.zoom.get_or_insert_with(|| Zoom::new(zoom_len)).push((
                    d.cycle,
                    d.reference_m_s2,
                    d.acceleration_m_s2,
                    d.tracking_error_m_s2,
                ));
                let e = d.tracking_error_m_s2;
                if e.is_finite() && d.cycle >= self.report_from {
                    self.error_ss.0 += e * e;
                    self.error_ss.1 += 1;
                    self.error_ss.2 = self.error_ss.2.max(e.abs());
                    let r = d.reference_m_s2;
                    self.reference_ss.0 += r * r;
                    self.reference_ss.1 += 1;
                    self.reference_ss.2 = self.reference_ss.2.max(r.abs());
                    self.error_psd
                        .get_or_insert_with(|| Welch::new(segment))
                        .push(d.tracking_error_m_s2);
                }
                let seq = d.notch_sequence as f64;
                let last = self.applied.points().last().map(|(_, v)| v[0]);
                if d.notch_sequence != 0 && last != Some(seq) {
                    self.applied.push(d.cycle, [seq]);
                }
            }
            Message::Notch(n) => {
                self.count("notch");
                let set = &n.set;
                let period_s = 1.0 / self.rate_hz;
                let mut v = [f64::NAN; 8];
                for i in 0..(set.count as usize).min(4) {
                    let f = set.centre_hz[i];
                    v[i] = f;
                    let (mag, _) = dsp::biquad::response(&set.sections[i], f, period_s);
                    v[4 + i] = 20.0 * mag.max(1e-12).log10();
                }
                self.notch_sets.push(set.effective_cycle, v);
                self.last_notch_set = Some(*set);
            }
            Message::Status(s) => {
                self.count("status");
                self.estimates
                    .push(s.next_cycle, padded(&s.estimate_hz, s.count));
            }
            Message::Truth(t) => {
                self.count("truth");
                self.truth.push(t.cycle, padded(&t.natural_hz, t.count));
                if let Some((plant, derivative)) = self.shadow.as_mut() {
                    // Zero drive: only the schedule's parameters matter to the peaks.
                    while plant.cycle() < t.cycle {
                        plant.step(0.0);
                    }
                    let peaks = plant.resonance_peaks_hz(*derivative);
                    self.truth_peaks
                        .push(t.cycle, padded(&peaks, peaks.len() as u32));
                }
            }
            Message::Event(e) => {
                self.count("events");
                if self.events.len() < MAX_EVENTS {
                    self.events.push(e);
                }
            }
            Message::Excitation(_) => self.count("excitation"),
            Message::Other => self.count("other"),
        }
    }

    /// The tracking error's rms and max from [`Self::report_from`], m/s² (the run
    /// summary's figures, recomputed from the recording).
    pub fn error_stats(&self) -> Option<(f64, f64)> {
        let (ss, n, max) = self.error_ss;
        (n > 0).then(|| ((ss / n as f64).sqrt(), max))
    }

    /// The reference's rms and peak from [`Self::report_from`], m/s².
    pub fn reference_stats(&self) -> Option<(f64, f64)> {
        let (ss, n, peak) = self.reference_ss;
        (n > 0).then(|| ((ss / n as f64).sqrt(), peak))
    }

    /// The named trips, in order.
    pub fn trips(&self) -> impl Iterator<Item = &protocol::Event> {
        self.events.iter().filter(|e| e.kind == event::TRIP)
    }
}

/// A single-bin transform of the reference a_r and the measured a at one frequency, from a
/// start time on: |A/R| there is the closed loop's gain for a sweep that passes it.
#[derive(Debug, Clone)]
pub struct Probe {
    /// Frequency, Hz.
    pub f_hz: f64,
    /// Samples before this time are left out, s.
    pub from_s: f64,
    r: (f64, f64),
    a: (f64, f64),
}

impl Probe {
    /// A probe at `f_hz` from `from_s`.
    pub fn new(f_hz: f64, from_s: f64) -> Self {
        Self {
            f_hz,
            from_s,
            r: (0.0, 0.0),
            a: (0.0, 0.0),
        }
    }

    fn push(&mut self, t_s: f64, r: f64, a: f64) {
        if t_s < self.from_s || !(r.is_finite() && a.is_finite()) {
            return;
        }
        let (s, c) = (core::f64::consts::TAU * self.f_hz * t_s).sin_cos();
        self.r.0 += r * c;
        self.r.1 -= r * s;
        self.a.0 += a * c;
        self.a.1 -= a * s;
    }

    /// |A(f) / R(f)|.
    pub fn gain(&self) -> f64 {
        self.a.0.hypot(self.a.1) / self.r.0.hypot(self.r.1)
    }

    /// A(f) / R(f).
    pub fn response(&self) -> nalgebra::Complex<f64> {
        nalgebra::Complex::new(self.a.0, self.a.1) / nalgebra::Complex::new(self.r.0, self.r.1)
    }

    /// ∠(A(f) / R(f)), rad in (−π, π].
    pub fn phase_rad(&self) -> f64 {
        let (ar, ai) = self.a;
        let (rr, ri) = self.r;
        // A / R ∝ A · conj(R).
        (ai * rr - ar * ri).atan2(ar * rr + ai * ri)
    }
}

/// What to compute beyond the figures.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Probe the closed loop's gain at these frequencies, Hz ([`Probe`]), from `probe_from_s`.
    pub probe_hz: Vec<f64>,
    /// Start of the probes, s.
    pub probe_from_s: f64,
}

/// Streams `path` into a [`Collected`]; `progress` gets (bytes read, file size).
pub fn collect(path: &Path, progress: impl FnMut(u64, u64)) -> anyhow::Result<Collected> {
    collect_with(path, &Options::default(), progress)
}

/// [`collect`] with [`Options`].
pub fn collect_with(
    path: &Path,
    options: &Options,
    mut progress: impl FnMut(u64, u64),
) -> anyhow::Result<Collected> {
    let file = std::fs::File::open(path)
        .map_err(|e| anyhow::anyhow!("cannot open {}: {e}", path.display()))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut stream = Stream::new(BufReader::with_capacity(1 << 20, file), Some(size));
    stream
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut c = Collected {
        probes: options
            .probe_hz
            .iter()
            .map(|f| Probe::new(*f, options.probe_from_s))
            .collect(),
        ..Collected::default()
    };
    let mut last_report = 0;
    while let Some(item) = stream.next() {
        match item {
            Item::Metadata(name, m) => c.metadata(name, m),
            Item::Message(_, m) => c.message(m),
            Item::Undecodable(_) => c.undecodable += 1,
            Item::Foreign => c.foreign += 1,
            Item::Footer => c.complete = true,
        }
        let read = stream.bytes_read();
        if read - last_report > 1 << 20 {
            last_report = read;
            progress(read, size);
        }
    }
    progress(stream.bytes_read(), size);
    c.damage = stream.damage().map(str::to_owned);
    if let Some(z) = c.zoom.as_mut() {
        z.finish();
    }
    Ok(c)
}

/// What `report` wrote.
#[derive(Debug)]
pub struct Written {
    /// The figures, in the order of the page.
    pub figures: Vec<PathBuf>,
    /// The page.
    pub index: PathBuf,
}

/// Draws every figure of `c` into `out` and writes `out/index.html`; `source` is the
/// recording's path as the page names it.
pub fn write(c: &Collected, source: &Path, out: &Path) -> anyhow::Result<Written> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    let mut figures = plot::all(c, out)?;
    let trs = trs_figure(c, source, out)?;
    if let Some((path, _)) = &trs {
        figures.push(path.clone());
    }
    let random = psd_figure(c, source, out)?;
    if let Some((path, _)) = &random {
        figures.push(path.clone());
    }
    let index = out.join("index.html");
    let judged = html::Judged {
        rrs: trs.as_ref().map(|t| &t.1),
        random: random.as_ref().map(|r| &r.1),
    };
    std::fs::write(&index, html::page(c, source, &figures, judged))
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", index.display()))?;
    Ok(Written { figures, index })
}

/// A recording of an `rrs` reference: the TRS of its measured motion against the RRS,
/// drawn (`trs.png`) and judged (the page's pass/fail table). Reads the file a second time,
/// whole: the TRS needs every sample.
fn trs_figure(
    c: &Collected,
    source: &Path,
    out: &Path,
) -> anyhow::Result<Option<(PathBuf, crate::response_spectrum::rrs::RrsJudgement)>> {
    use crate::response_spectrum::{compute, draw, frequencies_hz, read_motion};
    let kind = c
        .metadata
        .get("shaketable")
        .and_then(|m| m.get("config"))
        .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())
        .map(|cfg| cfg.controller.reference);
    let Some((points, settings)) = kind.and_then(|k| k.rrs_settings()) else {
        return Ok(None);
    };
    let (Some(lo), Some(hi)) = (points.first(), points.last()) else {
        return Ok(None);
    };
    let motion = read_motion(source, Default::default())?;
    let spectrum = compute(&motion, frequencies_hz(lo.0, hi.0)?, settings.zeta)?;
    let Some(judged) = spectrum.rrs.clone() else {
        return Ok(None);
    };
    let path = out.join("trs.png");
    draw(&spectrum, &path)?;
    Ok(Some((path, judged)))
}

/// A recording of a `random` reference: its control PSD against the target, drawn
/// (`psd.png`) and judged (the page's pass/fail table). Reads the file a second time, whole.
fn psd_figure(
    c: &Collected,
    source: &Path,
    out: &Path,
) -> anyhow::Result<Option<(PathBuf, crate::random_psd::PsdReport)>> {
    let random = c
        .metadata
        .get("shaketable")
        .and_then(|m| m.get("config"))
        .and_then(|t| shaketable_bench::config::RunConfig::parse(t).ok())
        .is_some_and(|cfg| {
            matches!(
                cfg.controller.reference,
                controller::reference::ReferenceKind::Random(_)
            )
        });
    if !random {
        return Ok(None);
    }
    let judged = crate::random_psd::judge(&crate::random_psd::read(source)?)?;
    let path = out.join("psd.png");
    crate::random_psd::draw(&judged, &path)?;
    Ok(Some((path, judged)))
}

/// `shaketable report FILE --out DIR`, with a progress bar on stderr.
pub fn run(file: &Path, out: &Path, quiet: bool) -> anyhow::Result<Written> {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "reading {msg} [{bar:40}] {bytes}/{total_bytes} ({eta})",
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?,
    );
    bar.set_message(file.display().to_string());
    let c = collect(file, |read, size| {
        bar.set_length(size);
        bar.set_position(read);
    })?;
    bar.finish_and_clear();
    if let Some(d) = &c.damage {
        tracing::warn!(
            "{}: damaged, drawing the readable prefix: {d}",
            file.display()
        );
    } else if !c.complete {
        tracing::warn!(
            "{}: truncated (no footer), drawing what it holds",
            file.display()
        );
    }
    write(&c, file, out)
}

//! The loop measured through the real process set (lockstep, recorded): after the
//! detector's identification, a multi-sine injected at the valve
//! (`controller.valve_injection`) in one run, a multi-sine reference in another, on
//! interleaved frequency grids, and, over a window of whole periods of every tone, the loop
//! gain L = −C/U (U the valve command, C its controller part) at the injected tones and
//! T_a = A/A_r at the reference tones, from the recorded /drive channel. (In one run, the
//! hydraulic model's orifice mixed the two: products of reference and injected tones fell on
//! the injected ones and moved L at low frequency by up to 13 dB.)

use nalgebra::Complex;

use super::linear::LinearLoop;
use controller::injection::{InjectionTone, ValveInjection};
use controller::reference::{ReferenceKind, SineComponent};
use shaketable_bench::config::RunConfig;

type C = Complex<f64>;

/// The experiment's timing and levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The detector excites (identifies) until here, s.
    pub identify_s: f64,
    /// The signals start here (after the detector's identification), s.
    pub start_s: f64,
    /// The window starts this long after them (transients decay), s.
    pub settle_s: f64,
    /// Frequency resolution: the window is 1/Δf long, every tone a multiple of Δf, Hz.
    pub resolution_hz: f64,
    /// Acceleration each tone should produce, m/s² (from the linear model).
    pub tone_m_s2: f64,
}

impl Plan {
    /// The plan for `cfg`: start after its identification (`detector.excite_until_s`, or
    /// the default bench's 1.5 s when it excites for the whole run).
    pub fn for_config(cfg: &RunConfig) -> Self {
        let identify_s = if cfg.detector.excite_until_s > 0.0 {
            cfg.detector.excite_until_s
        } else {
            shaketable_bench::config::DEFAULT_IDENTIFY_S
        };
        Self {
            identify_s,
            start_s: identify_s + 0.2,
            settle_s: 1.0,
            resolution_hz: 0.125,
            tone_m_s2: 0.1,
        }
    }

    /// The run length, s.
    pub fn duration_s(&self) -> f64 {
        self.start_s + self.settle_s + 1.0 / self.resolution_hz + 0.01
    }
}

/// Frequencies of one measurement: injected tones at odd multiples of Δf, reference tones at
/// even multiples, from `wanted` (Hz) rounded to those grids.
pub fn tone_grids(wanted: &[f64], resolution_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let mut odd: Vec<u64> = Vec::new();
    let mut even: Vec<u64> = Vec::new();
    for f in wanted {
        let k = (f / resolution_hz).round().max(2.0) as u64;
        let (o, e) = if k % 2 == 1 { (k, k + 1) } else { (k + 1, k) };
        odd.push(o);
        even.push(e);
    }
    for v in [&mut odd, &mut even] {
        v.sort_unstable();
        v.dedup();
    }
    let hz = |v: Vec<u64>| v.into_iter().map(|k| k as f64 * resolution_hz).collect();
    (hz(odd), hz(even))
}

/// Schroeder's phases for `n` tones (a low crest factor).
fn schroeder(i: usize, n: usize) -> f64 {
    -core::f64::consts::PI * (i * (i + 1)) as f64 / n as f64
}

/// What one measured run gave.
#[derive(Debug, Clone)]
pub struct Measured {
    /// The injected tones, Hz.
    pub loop_hz: Vec<f64>,
    /// L at them.
    pub loop_gain: Vec<C>,
    /// The reference tones, Hz.
    pub tracking_hz: Vec<f64>,
    /// T_a at them.
    pub tracking: Vec<C>,
    /// The run tripped (the loop is not measurable: it is unstable or hit a limit).
    pub trip: Option<protocol::Trip>,
}

/// The configuration of the measured run: `cfg` with the two multi-sines, levels set from
/// the linear model `model` of the same case.
pub fn experiment(
    cfg: &RunConfig,
    plan: &Plan,
    model: &LinearLoop,
    loop_hz: &[f64],
    tracking_hz: &[f64],
) -> RunConfig {
    let mut c = cfg.clone();
    c.duration_s = plan.duration_s();
    c.detector.excite_until_s = plan.identify_s;
    c.report_after_s = plan.start_s;
    let tones = loop_hz
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let z = model.z_of(*f);
            let (_, a) = model.plant_response(z);
            let amplitude =
                (plan.tone_m_s2 * (1.0 + model.loop_gain(z)).norm() / a.norm()).clamp(1e-7, 2e-3);
            InjectionTone {
                f_hz: *f,
                amplitude,
                phase_rad: schroeder(i, loop_hz.len()),
            }
        })
        .collect();
    c.controller.valve_injection = ValveInjection {
        start_s: plan.start_s,
        tones,
    };
    c.controller.reference = if tracking_hz.is_empty() {
        ReferenceKind::None
    } else {
        ReferenceKind::multi_sine(
            tracking_hz
                .iter()
                .enumerate()
                .map(|(i, f)| SineComponent {
                    amplitude_m_s2: plan.tone_m_s2,
                    f_hz: *f,
                    phase_rad: schroeder(i, tracking_hz.len()),
                })
                .collect(),
        )
    };
    c.controller.reference_start_s = plan.start_s;
    c.controller.reference_fade_s = 0.1;
    // The linearised loop has no amplitude-phase control; on by default for a multi-sine,
    // it would correct the reference tones it is measured with (on eq 35 the measured
    // |a/a_r| fell 10–30 dB below the model; with APC off it meets it: 53.40 Hz of tracking
    // bandwidth measured and modelled).
    c.controller.apc.enabled = false;
    c.pipeline.mode = runtime::Mode::Lockstep;
    c.pipeline.record = true;
    c
}

/// Runs `exp` through the process set and evaluates it.
pub fn run(
    exp: &RunConfig,
    plan: &Plan,
    loop_hz: &[f64],
    tracking_hz: &[f64],
) -> anyhow::Result<Measured> {
    let (summary, recording) = shaketable_bench::launcher::run_recorded(exp)?;
    let rate = exp.rate_hz;
    let k0 = ((plan.start_s + plan.settle_s) * rate).round() as u64;
    let n = (rate / plan.resolution_hz).round() as u64;
    let window: Vec<&protocol::Drive> = recording
        .drives
        .iter()
        .filter(|d| d.cycle >= k0 && d.cycle < k0 + n && d.flags & protocol::flags::STOP == 0)
        .collect();
    let trip = summary.trip.clone();
    if trip.is_some() || (window.len() as u64) < n {
        return Ok(Measured {
            loop_hz: Vec::new(),
            loop_gain: Vec::new(),
            tracking_hz: Vec::new(),
            tracking: Vec::new(),
            trip,
        });
    }
    let dft = |f: f64, x: &dyn Fn(&protocol::Drive) -> f64| -> C {
        let w = core::f64::consts::TAU * f / rate;
        window
            .iter()
            .map(|d| C::from_polar(x(d), -w * d.cycle as f64))
            .sum()
    };
    let loop_gain = loop_hz
        .iter()
        .map(|f| {
            let u = dft(*f, &|d| d.drive);
            let c = dft(*f, &|d| d.drive - d.excitation);
            -c / u
        })
        .collect();
    let tracking = tracking_hz
        .iter()
        .map(|f| dft(*f, &|d| d.acceleration_m_s2) / dft(*f, &|d| d.reference_m_s2))
        .collect();
    Ok(Measured {
        loop_hz: loop_hz.to_vec(),
        loop_gain,
        tracking_hz: tracking_hz.to_vec(),
        tracking,
        trip,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grids_interleave_and_cover_every_wanted_frequency() {
        let (odd, even) = tone_grids(&[1.0, 1.1, 39.0, 84.1, 84.2], 0.25);
        for f in &odd {
            assert_eq!(((f / 0.25).round() as u64) % 2, 1, "{f}");
        }
        for f in &even {
            assert_eq!(((f / 0.25).round() as u64) % 2, 0, "{f}");
        }
        for w in [1.0, 39.0, 84.1] {
            assert!(odd.iter().any(|f| (f - w).abs() <= 0.25), "{w}");
            assert!(even.iter().any(|f| (f - w).abs() <= 0.25), "{w}");
        }
        assert!(odd.windows(2).all(|w| w[0] < w[1]));
    }
}

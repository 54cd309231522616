//! `replay --verify` of a real-time recording: the controller and the detector re-run on what
//! they received, as copper-rs re-simulates its tasks from recorded inputs. A real-time
//! plant saw deadline misses and held drives that no simulation repeats, so the plant is not
//! re-simulated; its recorded samples are the inputs.
//!
//! - **Controller.** Every recorded Drive(k) is re-computed from the recorded Sensor(k), in
//!   the order the controller took them. A cycle without a drive is one the controller
//!   stepped through without publishing (it was behind after a stall; its drive would have
//!   been late): the re-run steps it too, from its recorded sensor sample (or, where the
//!   recording lacks it, the feedback before, as the controller steps a sample its queue
//!   lost). The controller takes in what the detector sent only at a cycle the recording
//!   names (right after a published drive in real time, before each cycle in lockstep), so
//!   a set or plan switches in at its own cycle or at that intake, the later: the set in
//!   force at each cycle is read from the drive (`notch_sequence`), the plans taken at each
//!   intake from the excitation the drives carry.
//!   Every drive, its excitation and TVC output, and the set in force compared bit for bit.
//! - **Detector.** Re-run on the taps the plant sent, rebuilt from the recording (Sensor(k),
//!   Drive(k) if it came in time, the drive applied over cycle k, which Sensor(k + 1)
//!   carries), through the same [`Inputs`] the process uses; every notch set and plan it
//!   publishes compared bit for bit with the recorded ones. A detector that lost taps in the
//!   run (its status counts them, not which) has its output taken as input, and the verdict
//!   says so.

use anyhow::{Context, bail, ensure};
use controller::excitation::ExcitationSynth;
use controller::{Controller, Feedback};
use detector::Detector;
use protocol::{CycleRecord, Drive, ExcitationPlan, NotchSet, Sensor, contents, flags};
use recorder::reader::Recording;
use shaketable_controller_process::MissRun;
use shaketable_detector_process::Inputs;

use super::Verification;
use crate::config::RunConfig;

/// The recorded samples and drives by cycle.
struct ByCycle {
    sensors: Vec<Option<Sensor>>,
    drives: Vec<Option<Drive>>,
    /// The plant's stop sample (it carries the last cycle's applied drive).
    stop: Option<Sensor>,
}

impl ByCycle {
    fn new(r: &Recording) -> anyhow::Result<Self> {
        let live = |f: u32| f & flags::STOP == 0;
        let last = r
            .sensors
            .iter()
            .filter(|s| live(s.flags))
            .map(|s| s.cycle)
            .chain(r.drives.iter().filter(|d| live(d.flags)).map(|d| d.cycle))
            .max()
            .map_or(0, |k| k + 1);
        // A cycle index far beyond the messages held is a damaged file, not a long run.
        let held = (r.sensors.len() + r.drives.len()) as u64;
        ensure!(
            last <= 2 * held + 1_000_000,
            "cycle {last} in a recording of {held} samples: the cycle numbers are damaged"
        );
        let mut s = Self {
            sensors: vec![None; last as usize],
            drives: vec![None; last as usize],
            stop: r.sensors.iter().copied().find(|s| !live(s.flags)),
        };
        for x in r.sensors.iter().filter(|x| live(x.flags)) {
            s.sensors[x.cycle as usize] = Some(*x);
        }
        for d in r.drives.iter().filter(|d| live(d.flags)) {
            ensure!(
                s.drives[d.cycle as usize].replace(*d).is_none(),
                "two drives for cycle {}",
                d.cycle
            );
        }
        Ok(s)
    }

    /// The sample after cycle k (the stop sample after the last).
    fn after(&self, k: u64) -> Option<Sensor> {
        match self.sensors.get(k as usize + 1) {
            Some(s) => *s,
            None => self.stop.filter(|s| s.cycle == k + 1),
        }
    }
}

/// Verifies a recording by re-running its controller and detector on their inputs.
pub fn verify(
    r: &Recording,
    cfg: &RunConfig,
    lockstep: bool,
    mut progress: impl FnMut(u64, u64),
) -> anyhow::Result<Verification> {
    let by = ByCycle::new(r)?;
    let mut v =
        controller(r, cfg, &by, lockstep, &mut progress).map_err(|e| match recorder_losses(r) {
            0 => e,
            n => e.context(format!(
                "the recorder lost {n} messages in this run: a lost drive reads as a skipped cycle"
            )),
        })?;
    match detector_inputs(r, &by, lockstep) {
        Err(why) => v.detector_unverified = Some(why),
        Ok(taps) => detector(r, cfg, &taps, lockstep, &mut v)?,
    }
    Ok(v)
}

/// Messages the recorder counted as lost.
fn recorder_losses(r: &Recording) -> u64 {
    r.metadata.get("recorder").map_or(0, |m| {
        m.iter()
            .filter(|(k, _)| k.ends_with(".gaps") || *k == "dropped_full_queue")
            .filter_map(|(_, v)| v.parse::<u64>().ok())
            .sum()
    })
}

/// The controller re-run on every cycle it computed.
fn controller(
    r: &Recording,
    cfg: &RunConfig,
    by: &ByCycle,
    lockstep: bool,
    progress: &mut impl FnMut(u64, u64),
) -> anyhow::Result<Verification> {
    let period_s = 1.0 / cfg.rate_hz;
    let history = crate::sim::load_history(cfg)?;
    let mut ctl = Controller::new(&cfg.controller, period_s, history)?;
    let injection = |k: u64| cfg.controller.valve_injection.value(k as f64 * period_s);
    let sets: Vec<NotchSet> = r.notches.iter().map(|c| c.set).collect();
    let plans: Vec<ExcitationPlan> = r.excitations.iter().map(|c| c.plan).collect();
    let computed: Vec<u64> = (0..by.drives.len() as u64)
        .filter(|&k| by.drives[k as usize].is_some())
        .collect();
    let mut v = Verification::default();
    let mut synth = ExcitationSynth::new(period_s);
    let (mut next_set, mut next_plan) = (0usize, 0usize);
    let (mut in_force, mut misses) = (0u32, MissRun::default());
    // The controller steps from the first sample it took, published or not.
    let mut last: Option<(u64, Feedback)> = None;
    if let (Some(j0), Some(&k0)) = (
        by.sensors.iter().position(Option::is_some),
        computed.first(),
    ) && (j0 as u64) < k0
        && let Some(s0) = by.sensors[j0]
    {
        if misses.held(s0.deadline_misses) {
            ctl.drives_held(j0 as u64);
        }
        let fb = Feedback::from(&s0);
        let _late = ctl.step(j0 as u64, &fb);
        synth.next(j0 as u64);
        last = Some((j0 as u64, fb));
    }
    for (i, &k) in computed.iter().enumerate() {
        let d = by.drives[k as usize].expect("computed cycles have drives");
        let s = by.sensors[k as usize].with_context(|| {
            format!("the recording misses Sensor({k}), which the controller answered")
        })?;
        // Where the controller took in what the detector sent (`apply_detector_output`):
        // just before this cycle in lockstep; in real time right after the drive before,
        // ahead of the catch-up between (nothing before the first drive). A set or plan in
        // force by k and not before switched in at its own cycle or there, the later.
        let intake = match (lockstep, last) {
            (true, _) => Some(k),
            (false, Some((prev, _))) if i > 0 => Some(prev + 1),
            (false, _) => None,
        };
        if d.notch_sequence != in_force {
            let Some(at) = intake else {
                bail!(
                    "Drive({k}), the first, runs notch set {}, which the controller takes in only after a drive",
                    d.notch_sequence
                );
            };
            let n = sets[next_set..]
                .iter()
                .position(|x| x.sequence as u32 == d.notch_sequence)
                .with_context(|| {
                    format!(
                        "Drive({k}) runs notch set {}, which the recording does not hold after set {in_force}",
                        d.notch_sequence
                    )
                })?;
            let set = sets[next_set + n];
            ensure!(
                set.effective_cycle <= k,
                "Drive({k}) runs notch set {}, which takes effect at cycle {}",
                d.notch_sequence,
                set.effective_cycle
            );
            // The sets between came with it (a rejected one is counted, as it was).
            for x in &sets[next_set..next_set + n] {
                let _ = ctl.propose_notches(x);
            }
            if let Err(e) = ctl.propose_notches(&set) {
                bail!(
                    "notch set {} was in force from cycle {k}, but the re-run controller rejects it: {}",
                    d.notch_sequence,
                    e.name()
                );
            }
            v.late_sets += u64::from(set.effective_cycle < at);
            (next_set, in_force) = (next_set + n + 1, d.notch_sequence);
        }
        if let Some(at) = intake {
            let next = computed
                .get(i + 1)
                .map(|&j| (j, by.drives[j as usize].expect("computed")));
            let m = plans_taken(&synth, &plans[next_plan..], at, k, &d, next, &injection);
            for p in &plans[next_plan..next_plan + m] {
                synth.propose(p);
                ctl.propose_excitation(p);
                v.late_plans += u64::from(p.effective_cycle < at);
            }
            next_plan += m;
        }
        if let Some((prev, mut fb)) = last {
            // The catch-up after a stall: stepped, not published; the excitation's
            // oscillators turn cycle by cycle, as the controller's did (a skip of n cycles
            // rounds differently).
            for j in prev + 1..k {
                if let Some(sj) = by.sensors[j as usize] {
                    if misses.held(sj.deadline_misses) {
                        ctl.drives_held(j);
                    }
                    fb = Feedback::from(&sj);
                }
                synth.next(j);
                let _late = ctl.step(j, &fb);
            }
        }
        synth.next(k);
        if misses.held(s.deadline_misses) {
            ctl.drives_held(k);
        }
        let fb = Feedback::from(&s);
        let out = ctl.step(k, &fb);
        last = Some((k, fb));
        for (name, recorded, rerun) in [
            ("drive", d.drive, out.drive),
            ("excitation", d.excitation, out.excitation),
            ("TVC output", d.tvc, out.tvc),
            ("reference", d.reference_m_s2, out.reference.a_m_s2),
        ] {
            if recorded.to_bits() != rerun.to_bits() {
                bail!(
                    "first difference at cycle {k}: recorded {name} {recorded:e}, re-run {rerun:e}"
                );
            }
        }
        let active = ctl.notches().active().sequence as u32;
        ensure!(
            active == d.notch_sequence,
            "first difference at cycle {k}: notch set {} in force, re-run {active}",
            d.notch_sequence
        );
        if i % 4096 == 0 {
            progress(i as u64, computed.len() as u64);
        }
    }
    progress(computed.len() as u64, computed.len() as u64);
    let span = computed.last().map_or(0, |k| k + 1);
    v.cycles = computed.len() as u64;
    v.skipped_cycles = span - v.cycles;
    Ok(v)
}

/// How many of `plans` (the next ones not yet in force, in the order they came) the
/// controller took in at cycle `at`, its intake before Drive(k): the most of those whose
/// cycles have come by k that reproduce the excitation Drive(k) and the next computed drive
/// carry, started at their cycles or `at`, the later (0: none had arrived yet).
fn plans_taken(
    synth: &ExcitationSynth,
    plans: &[ExcitationPlan],
    at: u64,
    k: u64,
    d: &Drive,
    next: Option<(u64, Drive)>,
    injection: &impl Fn(u64) -> f64,
) -> usize {
    let due = plans.iter().take_while(|p| p.effective_cycle <= k).count();
    // A safe-stopped drive carries no excitation: nothing to read, all are taken.
    if due == 0 || d.flags & flags::SAFE_STOP != 0 {
        return due;
    }
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    (1..=due)
        .rev()
        .find(|&m| {
            let mut s = synth.clone();
            plans[..m].iter().for_each(|p| s.propose(p));
            let x = (at..=k).fold(0.0, |_, j| s.next(j));
            if !same(x + injection(k), d.excitation) {
                return false;
            }
            // A change of frequency alone shows one cycle later; unless another plan may
            // have taken over by then.
            match next {
                Some((k1, d1))
                    if d1.flags & flags::SAFE_STOP == 0
                        && plans.get(m).is_none_or(|p| p.effective_cycle > k1) =>
                {
                    let x1 = (k + 1..=k1).fold(0.0, |_, j| s.next(j));
                    same(x1 + injection(k1), d1.excitation)
                }
                _ => true,
            }
        })
        .unwrap_or(0)
}

/// The taps the plant sent the detector, rebuilt from the recording; or why they cannot be.
fn detector_inputs(
    r: &Recording,
    by: &ByCycle,
    lockstep: bool,
) -> Result<Vec<CycleRecord>, String> {
    let lost = r.statuses.iter().map(|s| s.gaps).max().unwrap_or(0);
    if lost > 0 {
        return Err(format!(
            "it lost {lost} taps in the run (its status counts them, not which); its sets and plans were taken as inputs"
        ));
    }
    let mut taps = Vec::with_capacity(by.sensors.len());
    for (k, s) in by.sensors.iter().enumerate() {
        let k = k as u64;
        let missing = |what: &str| {
            format!("the recording misses {what}; its sets and plans were taken as inputs")
        };
        let s = s.ok_or_else(|| missing(&format!("Sensor({k})")))?;
        let after = by
            .after(k)
            .ok_or_else(|| missing(&format!("Sensor({})", k + 1)))?;
        // Sensor(k + 1) says when Drive(k) reached the plant (0: after its deadline).
        let in_time = lockstep || after.drive_receive_ns != 0;
        let drive = match (in_time, by.drives[k as usize]) {
            (true, Some(d)) => Some(d),
            (true, None) => return Err(missing(&format!("Drive({k})"))),
            (false, _) => None,
        };
        taps.push(CycleRecord {
            cycle: k,
            contents: contents::SENSOR | if drive.is_some() { contents::DRIVE } else { 0 },
            applied_drive: after.applied_drive,
            sensor: s,
            drive: drive.unwrap_or_default(),
            ..CycleRecord::default()
        });
    }
    Ok(taps)
}

/// The detector re-run on `taps`: its initial plan, then every set and plan, bit for bit.
fn detector(
    r: &Recording,
    cfg: &RunConfig,
    taps: &[CycleRecord],
    lockstep: bool,
    v: &mut Verification,
) -> anyhow::Result<()> {
    let mut det = Detector::new(&cfg.detector, cfg.rate_hz)?;
    let delay = if lockstep {
        cfg.pipeline.lockstep_detector_delay_cycles()
    } else {
        0
    };
    let (mut inputs, mut gaps) = (Inputs::default(), 0);
    let mut sets: Vec<NotchSet> = det.initial_notches().into_iter().collect();
    let mut plans = vec![det.initial_plan()];
    for tap in taps {
        let Some((k, x, _)) = inputs.take(tap, &mut gaps).input else {
            continue;
        };
        let out = det.step(k, &x).delayed(delay);
        sets.extend(out.notch_set);
        plans.extend(out.plan);
        v.detector_cycles += 1;
    }
    let bits = bytemuck::bytes_of::<NotchSet>;
    let recorded: Vec<_> = r.notches.iter().map(|c| c.set).collect();
    compare("notch set", &recorded, &sets, |s| s.effective_cycle, bits)?;
    let recorded: Vec<_> = r.excitations.iter().map(|c| c.plan).collect();
    let bits = bytemuck::bytes_of::<ExcitationPlan>;
    compare(
        "excitation plan",
        &recorded,
        &plans,
        |p| p.effective_cycle,
        bits,
    )?;
    v.notch_sets = sets.len() as u64;
    v.plans = plans.len() as u64;
    Ok(())
}

/// The recorded and re-run outputs, in order, bit for bit.
fn compare<T>(
    what: &str,
    recorded: &[T],
    rerun: &[T],
    cycle: impl Fn(&T) -> u64,
    bits: impl Fn(&T) -> &[u8],
) -> anyhow::Result<()> {
    for (i, (a, b)) in recorded.iter().zip(rerun).enumerate() {
        ensure!(
            bits(a) == bits(b),
            "detector: {what} {} differs (effective at cycle {} recorded, {} re-run)",
            i + 1,
            cycle(a),
            cycle(b)
        );
    }
    ensure!(
        recorded.len() == rerun.len(),
        "detector: {} {what}s recorded, {} re-run",
        recorded.len(),
        rerun.len()
    );
    Ok(())
}

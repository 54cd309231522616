//! `replay --verify` of a lockstep recording: the recorded config re-simulated in one thread
//! (plant, controller, detector: [`Simulation`]), every drive and notch set compared bit for
//! bit. A lockstep run equals the simulation by construction, so this checks the whole run.

use protocol::flags;
use recorder::reader::Recording;

use super::Verification;
use crate::config::RunConfig;
use crate::sim::Simulation;

/// Re-simulates the recorded config and compares every drive and notch set bit for bit.
/// Errors name the first differing cycle.
pub fn verify(
    r: &Recording,
    cfg: &RunConfig,
    mut progress: impl FnMut(u64, u64),
) -> anyhow::Result<Verification> {
    let drives: Vec<_> = r
        .drives
        .iter()
        .filter(|d| d.flags & flags::STOP == 0)
        .collect();
    let mut sim = Simulation::new(cfg)?;
    let mut sets = Vec::new();
    let n = drives.len() as u64;
    for (i, d) in drives.iter().enumerate() {
        anyhow::ensure!(
            d.cycle == i as u64,
            "the recording misses cycle {i} (next drive is for cycle {}): cannot verify past it",
            d.cycle
        );
        let before = sim.controller().notches().applied();
        let rec = sim.step();
        if rec.output.drive.to_bits() != d.drive.to_bits() {
            anyhow::bail!(
                "first difference at cycle {}: recorded drive {:e}, re-simulated {:e}",
                d.cycle,
                d.drive,
                rec.output.drive
            );
        }
        if sim.controller().notches().applied() != before {
            sets.push(*sim.controller().notches().active());
        }
        if i % 4096 == 0 {
            progress(i as u64, n);
        }
    }
    progress(n, n);
    let recorded: Vec<_> = r
        .notches
        .iter()
        .map(|c| c.set)
        .filter(|s| s.effective_cycle < n)
        .collect();
    for (i, (a, b)) in recorded.iter().zip(&sets).enumerate() {
        anyhow::ensure!(
            a == b,
            "notch set {} differs (effective at cycle {} recorded, {} re-simulated)",
            i + 1,
            a.effective_cycle,
            b.effective_cycle
        );
    }
    anyhow::ensure!(
        recorded.len() == sets.len(),
        "{} notch sets recorded, {} re-simulated",
        recorded.len(),
        sets.len()
    );
    Ok(Verification {
        cycles: n,
        resimulated: true,
        notch_sets: sets.len() as u64,
        ..Verification::default()
    })
}

//! REPRODUCTION.md's "Assumptions": every parameter the rows depend on that the paper does
//! not give, with its value read from the code that runs (so the list cannot drift from
//! the runs) and its reason, and which preset each figure group ran on.

use plant_sim::hydraulic::HydraulicParams;
use shaketable_bench::config::RunConfig;

use super::cell;

/// Four significant digits.
fn g(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

fn tvc(c: &RunConfig) -> String {
    let t = &c.controller.tvc;
    format!(
        "k_dr {}, k_vr {}, k_ar {}, k_df {}, k_vf {}, k_af {}",
        g(t.kdr),
        g(t.kvr),
        g(t.kar),
        g(t.kdf),
        g(t.kvf),
        g(t.kaf)
    )
}

/// The section, in Markdown.
pub fn markdown() -> String {
    let h = HydraulicParams::default();
    let eq35 = RunConfig::default();
    let hydraulic = RunConfig::from_preset(shaketable_bench::config::Preset::Hydraulic);
    let gentle = RunConfig::from_preset(shaketable_bench::config::Preset::HydraulicGentle);
    let rows: Vec<(String, String, &str)> = vec![
        (
            "loop rate".into(),
            format!("{} Hz", eq35.rate_hz),
            "the paper's xPC rig ran at 10 kHz",
        ),
        (
            "notch width ξ, depth a (eq 22)".into(),
            format!(
                "ξ {} (eq 35), {} (`hydraulic`); a {}",
                eq35.detector.notch.xi, hydraulic.detector.notch.xi, eq35.detector.notch.notch_depth
            ),
            "the paper does not give them; ξ 0.08 keeps |H| within 0.1 dB of 1 at half and twice the centre, a 0.02 is −34 dB; `hydraulic`'s wider notch holds its loop stable while the mode is found",
        ),
        (
            "resonance estimator".into(),
            "block least squares over the tones of eq 23, trackers started 1 Hz from the response peaks (eq 35) or at 80 Hz (`hydraulic`)".into(),
            "the paper's eq 32 LMS converges with a large initial fluctuation; the block fit is the detector's default; the paper's LMS from a far start is the row \"Fig. 7 (sensitivity)\"",
        ),
        (
            "table mass m".into(),
            format!("{} kg", h.table_mass_kg),
            "not in Table 2; puts the oil-column mode at 84 Hz, inside the paper's 20–100 Hz band",
        ),
        (
            "specimen mass m_s".into(),
            format!("{} kg", h.specimen_mass_kg),
            "not in Table 2; puts the specimen mode at 28 Hz (ζ ≈ 0.16 with Table 2's B)",
        ),
        (
            "supply pressure p_s".into(),
            format!("{} MPa", h.supply_pressure_pa / 1e6),
            "not in Table 2; the common industrial supply",
        ),
        (
            "servo valve ω_sv/2π, ζ_sv".into(),
            format!("{} Hz, {}", h.valve_natural_freq_hz, h.valve_damping),
            "not in the paper; a typical two-stage valve, above the table's modes",
        ),
        (
            "rated valve current".into(),
            format!("{} A", h.rated_current_a),
            "not in the paper; a no-load speed K_q·I/A of 0.32 m/s, enough for 3 m/s² at 3 Hz",
        ),
        (
            "`hydraulic` TVC gains (the bandwidth tuning)".into(),
            tvc(&hydraulic),
            "not in the paper; tuned for bandwidth, unstable without a notch on the 84 Hz mode (Fig. 12's point)",
        ),
        (
            "`hydraulic-gentle` TVC gains".into(),
            tvc(&gentle),
            "not in the paper; a displacement loop at about 2 Hz, stable without notches, for the rows that need a run without them (Figs. 12's attenuation, 13, 14)",
        ),
        (
            "eq 35's TVC".into(),
            tvc(&eq35),
            "eq 35 is the paper's table-with-specimen transfer function, driven open loop: no feedback",
        ),
        (
            "sensitivity: the third-pole reading".into(),
            "poles 39 Hz (ζ 0.035), 60 Hz (ζ 0.01), 65 Hz (ζ 0.05), no zero, unit DC gain; a 0.3 m/s² sine".into(),
            "the paper's text calls 60 Hz a mode; its damping is eq 35's zero's; 3 m/s² would pass the accelerometer's range on this reading",
        ),
        (
            "sensitivity: the feedback reading".into(),
            format!(
                "K_df = k·K_dr, K_dr ← (1 + k)·K_dr, k = {:.2}",
                super::sensitivity::feedback().1
            ),
            "the paper gives no loop around eq 35; k is the gain whose model error at 40 Hz is the paper's 1.8 m/s²",
        ),
        (
            "sensitivity: the shaped notch".into(),
            format!(
                "ξ·a = ζ̂ at ξ {} and at ξ {}",
                super::sensitivity::SHAPES[0].1,
                super::sensitivity::SHAPES[1].1
            ),
            "the paper's notch has a fixed ξ, a; ours puts the notch's zeros on the identified mode's poles, once at the fixed width and once at a width whose poles leave no peak (ξ ≥ 1/√2)",
        ),
        (
            "iteration (Fig. 15's last row)".into(),
            {
                let u = crate::iterate::twr::UpdateSettings::default();
                format!(
                    "{} corrections, `shaketable iterate`'s defaults (gain {}, coherence ≥ {}, regularisation {}, segments {} s)",
                    super::iteration::corrections(false),
                    u.gain,
                    u.min_coherence,
                    u.regularisation,
                    u.segment_s
                )
            },
            "our addition; the paper plays the record once",
        ),
    ];
    let mut md = String::from(
        "\n## Assumptions\n\nWhat the rows depend on that the paper does not give, read from the \
         code the runs used:\n\n| parameter | value | source or reason |\n|---|---|---|\n",
    );
    for (p, v, why) in rows {
        md += &format!("| {} | {} | {} |\n", cell(&p), cell(&v), cell(why));
    }
    md += "\nPresets by figure group: Figs. 7–10 and 15 (first row) on `paper-eq35` (eq 35 as \
           printed); Fig. 11, Fig. 12's margins, Fig. 14 (first rows) and Fig. 15 (second row) \
           on `hydraulic`; Fig. 12's attenuation, Fig. 13 and Fig. 14 (last rows) on \
           `hydraulic-gentle`, the one loop of our table model that runs without a notch.\n";
    md
}

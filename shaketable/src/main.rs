//! `shaketable`: the one command a lab engineer types. Each command's arguments and body
//! live in `shaketable::cli::<command>` (the remote ones in `shaketable::cli::remote`); this file
//! only dispatches and maps errors to exit codes.

use clap::{Parser, Subcommand};
use shaketable::cli::{self, exit};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Resonance suppression for hydraulic servo shaking tables"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the bench: plant-sim, controller, detector and recorder as separate processes
    /// over iceoryx2 (no arguments: the default bench, a 40 Hz sine in real time).
    Run(cli::run::Args),
    /// Run the config in one process through the libraries: the reference simulation.
    Sim(cli::sim::Args),
    /// Lockstep throughput: `sim`, then the process set without and with the recorder, in
    /// one run; cycles/s and ratios to `sim`.
    Throughput(cli::throughput::Args),
    /// Latency measurement run: the process set in real time, every hop measured per cycle,
    /// beside an iceoryx2 and a Unix-socket ping-pong measured in the same run.
    Latency(cli::latency::Args),
    /// (internal) The peer of a latency baseline.
    #[command(hide = true)]
    PingPeer(cli::latency::PeerArgs),
    /// The machine's floor for the real-time mode: sleep to absolute times kT with
    /// `clock_nanosleep(TIMER_ABSTIME)` and measure the wake-up lateness (cyclictest's
    /// figure), at the plant's real-time setup.
    WakeJitter(cli::wake_jitter::Args),
    /// The process graph: who publishes what to whom, buffers, wake-ups, the loop's hops.
    Graph(cli::graph::Args),
    /// What a recording holds: duration, channels, counts, rates, gaps, config (works on a
    /// truncated file).
    Info(cli::info::Args),
    /// Draw a recording: estimates vs truth, tracking, spectra, notch sets, drive, faults,
    /// as PNGs and `DIR/index.html` (streams the file; works on a truncated one).
    Report(cli::report::Args),
    /// Run every experiment of the paper's section 5 through the process set (lockstep),
    /// record and draw each, and write `DIR/REPRODUCTION.md` (paper beside ours).
    Reproduce(cli::reproduce::Args),
    /// Replay a recording: verify it bit for bit, or republish its sensors.
    Replay(cli::replay::Args),
    /// Describe the plant of a config: model, rate, true resonances.
    Plant(cli::plant::Args),
    /// Gain and phase margins and the closed-loop acceleration bandwidth of the loop,
    /// without notches and with the set the detector converges to: from the linearised loop
    /// and measured through the real process set (lockstep); a Bode plot as PNG.
    Margins(cli::margins::Args),
    /// Iterative replication of a time-history reference (time-waveform replication, as
    /// MTS RPC and Moog replication do): run, estimate the command → acceleration response,
    /// correct the command, repeat; every command written as a file `run` accepts.
    Iterate(cli::iterate::Args),
    /// The pseudo-acceleration response spectrum (SDOF oscillators at a damping, 1/6-octave
    /// points) of a recording's table motion or of a record; a table, --json, --png.
    Spectrum(cli::spectrum::Args),
    /// A closed-loop random test judged from its recording: the control PSD of the table's
    /// measured acceleration while equalised, line by line against the target profile
    /// (tolerance, abort band, rms, degrees of freedom, equalisation time), --json, --png.
    Psd(cli::psd::Args),
    /// Record a target's run from this host over Zenoh (`run --zenoh-listen` on the
    /// target): the same MCAP file a local recorder writes; waits for the run, ends with it.
    Record(shaketable::cli::remote::RecordArgs),
    /// Serve a target's runs live to Foxglove from this host (over Zenoh).
    Monitor(shaketable::cli::remote::MonitorArgs),
    /// Trip a target's run to safe state (`remote_stop`) over Zenoh.
    Stop(shaketable::cli::remote::StopArgs),
    /// Configuration: print the default or a preset, print a file's effective
    /// configuration, check a file.
    Config(cli::config::Args),
}

/// Runs `command`; the exit code on success.
fn dispatch(command: Command) -> anyhow::Result<u8> {
    let done = |r: anyhow::Result<()>| r.map(|()| exit::CLEAN);
    match command {
        Command::Run(a) => cli::run::main(&a),
        Command::Iterate(a) => cli::iterate::main(&a),
        Command::Sim(a) => done(cli::sim::main(&a)),
        Command::Throughput(a) => done(cli::throughput::main(&a)),
        Command::Latency(a) => done(cli::latency::main(&a)),
        Command::PingPeer(a) => done(cli::latency::peer(&a)),
        Command::WakeJitter(a) => done(cli::wake_jitter::main(&a)),
        Command::Graph(a) => done(cli::graph::main(&a)),
        Command::Info(a) => done(cli::info::main(&a)),
        Command::Report(a) => done(cli::report::main(&a)),
        Command::Reproduce(a) => done(cli::reproduce::main(&a)),
        Command::Replay(a) => done(cli::replay::main(&a)),
        Command::Plant(a) => done(cli::plant::main(&a)),
        Command::Margins(a) => done(cli::margins::main(&a)),
        Command::Spectrum(a) => done(cli::spectrum::main(&a)),
        Command::Psd(a) => done(cli::psd::main(&a)),
        Command::Record(a) => done(shaketable::cli::remote::record(&a).map(|_| ())),
        Command::Monitor(a) => done(shaketable::cli::remote::monitor(&a)),
        Command::Stop(a) => done(shaketable::cli::remote::stop(&a)),
        Command::Config(a) => done(cli::config::main(&a)),
    }
}

fn main() -> std::process::ExitCode {
    runtime::child::init_logging();
    match dispatch(Cli::parse().command) {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            let died = e.downcast_ref::<shaketable::supervise::Died>().is_some();
            std::process::ExitCode::from(if died { exit::DIED } else { exit::ERROR })
        }
    }
}

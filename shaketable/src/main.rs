//! `shaketable`: the one command a lab engineer types.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Resonance suppression for hydraulic servo shaking tables"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// Run configuration (TOML); the embedded default when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Start from a built-in preset instead: paper-eq35 or hydraulic.
    #[arg(long, conflicts_with = "config")]
    preset: Option<String>,
    /// Run length, s (overrides the config).
    #[arg(long)]
    duration: Option<f64>,
    /// Run length in cycles (overrides --duration).
    #[arg(long)]
    cycles: Option<u64>,
    /// Loop rate, Hz (overrides the config).
    #[arg(long)]
    rate: Option<f64>,
    /// Run without the adaptive notches (the comparison case).
    #[arg(long)]
    no_notches: bool,
    /// Write the summary as JSON to this file.
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct ProcessArgs {
    #[command(flatten)]
    run: RunArgs,
    /// realtime (periodic at the rate) or lockstep (as fast as the processes go,
    /// bit-for-bit equal to `shaketable sim`).
    #[arg(long, value_enum)]
    mode: Option<runtime::Mode>,
    /// Do not start the recorder.
    #[arg(long, conflicts_with = "out")]
    no_record: bool,
    /// Write the recording here (default: shaketable-<run id>.mcap in the current directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run id (part of every service name); a fresh one by default.
    #[arg(long)]
    run_id: Option<String>,
    /// Exit with code 4 when more than this fraction of the cycles missed their deadline.
    #[arg(long, default_value_t = 0.05)]
    max_miss_ratio: f64,
    /// Serve the run live over the Foxglove WebSocket protocol (an off-loop monitor
    /// process) on ADDR, 127.0.0.1:8765 when the flag has no value.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = shaketable_monitor::config::FOXGLOVE_DEFAULT)]
    foxglove: Option<String>,
    /// Forward every off-loop topic to Zenoh for a host (`record/monitor/stop --connect`),
    /// listening on ENDPOINT, e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_listen: Option<String>,
    /// With --zenoh-listen: cycle 0 waits until a remote recorder is connected.
    #[arg(long, requires = "zenoh_listen")]
    wait_remote_recorder: bool,
}

/// `shaketable run`'s exit codes.
mod exit {
    /// The run completed, no trip, misses within `--max-miss-ratio`.
    pub const CLEAN: u8 = 0;
    /// A configuration, a file or the setup was wrong (nothing ran, or it could not start).
    pub const ERROR: u8 = 1;
    /// An interlock tripped (the summary's `trip` names it).
    pub const TRIP: u8 = 2;
    /// A process died; the run was stopped.
    pub const DIED: u8 = 3;
    /// More deadline misses than `--max-miss-ratio`.
    pub const MISSES: u8 = 4;
}

/// How `shaketable graph` prints.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum GraphFormat {
    /// One line per edge.
    Text,
    /// A Mermaid flowchart (the README's picture).
    Mermaid,
    /// Graphviz DOT.
    Dot,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the bench: plant-sim, controller, detector and recorder as separate processes
    /// over iceoryx2 (no arguments: the embedded default, a 40 Hz sine in real time).
    Run(ProcessArgs),
    /// Run the config in one process through the libraries: the reference simulation.
    Sim(RunArgs),
    /// Lockstep throughput: `sim`, then the process set without and with the recorder, in
    /// one run; cycles/s and ratios to `sim`.
    Throughput(RunArgs),
    /// Latency measurement run: the process set in real time, every hop measured per cycle,
    /// beside an iceoryx2 and a Unix-socket ping-pong measured in the same run.
    Latency {
        #[command(flatten)]
        run: RunArgs,
        /// The controller's wait strategy (spin or event).
        #[arg(long, value_enum)]
        wait: Option<runtime::WaitStrategy>,
        /// Directory for latency.json, *.hgrm, latency.png (and the run's recording).
        #[arg(long, default_value = "latency")]
        out: PathBuf,
        /// Round trips per baseline.
        #[arg(long, default_value_t = 20_000)]
        round_trips: u64,
        /// Instead: what the monitor costs the loop. N pairs of runs without and with the
        /// monitor (Foxglove server, Zenoh gateway, a remote recorder connected); the
        /// median loop p50s and their ratio, into DIR/monitor-cost.json.
        #[arg(long, value_name = "N")]
        monitor_pairs: Option<usize>,
    },
    /// (internal) The peer of a latency baseline.
    #[command(hide = true)]
    PingPeer {
        #[arg(long, value_enum)]
        kind: shaketable::latency::baseline::Kind,
        #[arg(long)]
        id: String,
        #[arg(long)]
        n: u64,
    },
    /// The machine's floor for the real-time mode: sleep to absolute times kT with
    /// `clock_nanosleep(TIMER_ABSTIME)` and measure the wake-up lateness (cyclictest's
    /// figure), at the plant's real-time setup.
    WakeJitter {
        /// Period rate, Hz.
        #[arg(long, default_value_t = 10_000.0)]
        rate: f64,
        /// Number of wake-ups.
        #[arg(long, default_value_t = 50_000)]
        cycles: u64,
        /// SCHED_FIFO priority (0: the normal scheduler).
        #[arg(long, default_value_t = 80)]
        fifo: u8,
        /// Pin to this CPU.
        #[arg(long, default_value_t = 0)]
        cpu: usize,
        /// Also write the result as JSON (cyclictest's `--json` layout) to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The process graph: who publishes what to whom, buffers, wake-ups, the loop's hops.
    Graph {
        /// text, mermaid or dot.
        #[arg(long, value_enum, default_value = "text")]
        format: GraphFormat,
        /// The graph of a lockstep run (the controller also waits on the detector's status;
        /// the recorder paces the plant).
        #[arg(long)]
        lockstep: bool,
        /// The graph of a run without the recorder.
        #[arg(long)]
        no_record: bool,
        /// The graph of a run with the monitor (`run --foxglove` / `--zenoh-listen`).
        #[arg(long)]
        monitor: bool,
    },
    /// What a recording holds: duration, channels, counts, rates, gaps, config (works on a
    /// truncated file).
    Info {
        /// The MCAP file.
        file: PathBuf,
    },
    /// Draw a recording: estimates vs truth, tracking, spectra, notch sets, drive, faults,
    /// as PNGs and `DIR/index.html` (streams the file; works on a truncated one).
    Report {
        /// The MCAP file.
        file: PathBuf,
        /// Directory for the figures and `index.html`.
        #[arg(long)]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run every experiment of the paper's section 5 through the process set (lockstep),
    /// record and draw each, and write `DIR/REPRODUCTION.md` (paper beside ours).
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "reproduction")]
        out: PathBuf,
        /// Shortened runs (for CI; the figures are a check, not the results).
        #[arg(long)]
        quick: bool,
    },
    /// Replay a recording.
    Replay {
        /// The MCAP file.
        file: PathBuf,
        /// Re-simulate the recorded config in lockstep and compare every drive and notch
        /// set bit for bit; exit non-zero at the first difference.
        #[arg(
            long,
            required_unless_present = "republish",
            conflicts_with = "republish"
        )]
        verify: bool,
        /// Publish the recorded sensor stream onto the services with its original timing,
        /// to a live controller + detector (hardware-in-the-loop playback).
        #[arg(long)]
        republish: bool,
        /// Playback speed for --republish.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// With --republish: summary JSON.
        #[arg(long)]
        summary_json: Option<PathBuf>,
    },
    /// Describe the plant of a config: model, rate, true resonances.
    Plant(RunArgs),
    /// Gain and phase margins and the closed-loop acceleration bandwidth of the loop,
    /// without notches and with the set the detector converges to: from the linearised loop
    /// and measured through the real process set (lockstep); a Bode plot as PNG.
    Margins {
        #[command(flatten)]
        run: RunArgs,
        /// Print the report as JSON (keys `without_notches`, `with_notches`, each with
        /// `gain_margin_db`, `phase_margin_deg`, `bandwidth_hz`, …) instead of text.
        #[arg(long)]
        json: bool,
        /// The linearised loop only (no measurement run).
        #[arg(long)]
        no_measure: bool,
        /// The Bode plot.
        #[arg(long, default_value = "margins.png")]
        png: PathBuf,
    },
    /// Iterative replication of a time-history reference (time-waveform replication, as
    /// MTS RPC and Moog replication do): run, estimate the command → acceleration response,
    /// correct the command, repeat; every command written as a file `run` accepts.
    Iterate {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        iterate: shaketable::iterate::cli::IterateArgs,
    },
    /// Record a target's run from this host over Zenoh (`run --zenoh-listen` on the
    /// target): the same MCAP file a local recorder writes; waits for the run, ends with it.
    Record(shaketable::remote::RecordArgs),
    /// Serve a target's runs live to Foxglove from this host (over Zenoh).
    Monitor(shaketable::remote::MonitorArgs),
    /// Trip a target's run to safe state (`remote_stop`) over Zenoh.
    Stop(shaketable::remote::StopArgs),
    /// Configuration helpers.
    Config {
        /// Print the default configuration, every key with its default value.
        #[arg(long)]
        print_default: bool,
        /// With --print-default: print this preset instead (paper-eq35, hydraulic).
        #[arg(long)]
        preset: Option<String>,
        /// Check a configuration file and report the first bad key.
        #[arg(long)]
        check: Option<PathBuf>,
    },
}

fn load(args: &RunArgs) -> anyhow::Result<RunConfig> {
    let mut cfg = match (&args.config, &args.preset) {
        (Some(p), _) => RunConfig::load(p)?,
        (None, Some(name)) => RunConfig::preset(name)?,
        (None, None) => RunConfig::default(),
    };
    if let Some(r) = args.rate {
        cfg.rate_hz = r;
    }
    if let Some(d) = args.duration {
        cfg.duration_s = d;
    }
    if let Some(c) = args.cycles {
        cfg.duration_s = c as f64 / cfg.rate_hz;
    }
    if args.no_notches {
        cfg.controller.notches_enabled = false;
    }
    Ok(cfg)
}

fn simulate(args: &RunArgs) -> anyhow::Result<()> {
    let cfg = load(args)?;
    let mut sim = Simulation::new(&cfg)?;
    let cycles = args.cycles.unwrap_or_else(|| cfg.cycles());
    tracing::info!(cycles, rate_hz = cfg.rate_hz, "reference simulation");
    let t0 = std::time::Instant::now();
    sim.run(cycles, |_| {});
    let loop_s = t0.elapsed().as_secs_f64();
    let summary = shaketable::summary::Summary {
        loop_s,
        ..sim.summary()
    };
    println!("{}", summary.render());
    write_summary(&summary, args.summary_json.as_deref())
}

fn launch(args: &ProcessArgs) -> anyhow::Result<u8> {
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.max_miss_ratio),
        "--max-miss-ratio {}: must be in [0, 1]",
        args.max_miss_ratio
    );
    let mut cfg = load(&args.run)?;
    if let Some(m) = args.mode {
        cfg.pipeline.mode = m;
    }
    if args.no_record {
        cfg.pipeline.record = false;
    }
    if args.out.is_some() {
        cfg.pipeline.record = true;
    }
    if let Some(a) = &args.foxglove {
        cfg.monitor.foxglove = Some(a.clone());
    }
    if let Some(e) = &args.zenoh_listen {
        cfg.monitor.zenoh_listen = Some(e.clone());
    }
    cfg.monitor.wait_remote_recorder |= args.wait_remote_recorder;
    cfg.pipeline.monitored |= cfg.monitor.foxglove.is_some() || cfg.monitor.zenoh_listen.is_some();
    let mut launch = shaketable::launcher::Launch::new(args.run_id.clone())?;
    if cfg.pipeline.record {
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("shaketable-{}.mcap", launch.run_id)));
        launch.out = Some(out);
    }
    let summary = shaketable::launcher::run(&cfg, &launch)?;
    println!("{}", summary.render());
    if let Some(out) = &launch.out {
        println!("recording   {}", out.display());
    }
    write_summary(&summary, args.run.summary_json.as_deref())?;
    let misses = summary.deadline_misses as f64 / summary.cycles.max(1) as f64;
    Ok(if summary.trip.is_some() {
        exit::TRIP
    } else if misses > args.max_miss_ratio {
        eprintln!(
            "deadline misses {} of {} cycles ({:.2} %) > --max-miss-ratio {}",
            summary.deadline_misses,
            summary.cycles,
            misses * 100.0,
            args.max_miss_ratio
        );
        exit::MISSES
    } else {
        exit::CLEAN
    })
}

fn throughput(args: &RunArgs) -> anyhow::Result<()> {
    let mut cfg = load(args)?;
    cfg.pipeline.mode = runtime::Mode::Lockstep;
    let mut sim = Simulation::new(&cfg)?;
    let t0 = std::time::Instant::now();
    sim.run(cfg.cycles(), |_| {});
    let sim_rate = cfg.cycles() as f64 / t0.elapsed().as_secs_f64();
    let sim_digest = sim.summary().drive_digest;
    println!("cycles {} at {} Hz, lockstep", cfg.cycles(), cfg.rate_hz);
    println!(
        "{:<34} {:>12.0} cycles/s  1.000",
        "sim (one process, libraries)", sim_rate
    );
    for record in [false, true] {
        cfg.pipeline.record = record;
        let mut launch = shaketable::launcher::Launch::new(None)?;
        let file = std::env::temp_dir().join(format!("shaketable-{}.mcap", launch.run_id));
        launch.out = record.then(|| file.clone());
        let s = shaketable::launcher::run(&cfg, &launch)?;
        let _ = std::fs::remove_file(&file);
        let rate = s.cycles as f64 / s.loop_s.max(1e-9);
        let name = if record {
            "processes + recorder"
        } else {
            "processes, --no-record"
        };
        let same = if s.drive_digest == sim_digest {
            "digest = sim"
        } else {
            "DIGEST DIFFERS"
        };
        println!(
            "{name:<34} {rate:>12.0} cycles/s  {:.3}  {same}",
            rate / sim_rate
        );
    }
    Ok(())
}

fn republish(
    file: &std::path::Path,
    speed: f64,
    json: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let r = shaketable::replay::load(file)?;
    let text = r
        .meta("config")
        .context("the recording has no config metadata")?;
    let mut cfg = RunConfig::parse(text).context("the recorded config")?;
    cfg.pipeline.mode = runtime::Mode::Realtime;
    cfg.pipeline.record = false;
    let mut launch = shaketable::launcher::Launch::new(None)?;
    launch.plant_args = vec![
        "--replay".into(),
        file.display().to_string(),
        "--speed".into(),
        speed.to_string(),
    ];
    let summary = shaketable::launcher::run(&cfg, &launch)?;
    println!("{}", summary.render());
    write_summary(&summary, json)
}

fn write_summary(
    summary: &shaketable::summary::Summary,
    path: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(summary)?;
        std::fs::write(path, json).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn describe_plant(args: &RunArgs) -> anyhow::Result<()> {
    let cfg = load(args)?;
    let plant =
        plant_sim::Plant::new(&cfg.plant, cfg.rate_hz).context("invalid plant configuration")?;
    println!("plant model   : {:?}", cfg.plant.model);
    println!(
        "loop rate     : {} Hz (period {:.1} us)",
        cfg.rate_hz,
        plant.period_s() * 1e6
    );
    println!(
        "resonances    : natural frequency, damping, response peaks of displacement / velocity / acceleration per drive"
    );
    let peaks: Vec<Vec<f64>> = (0..3).map(|n| plant.resonance_peaks_hz(n)).collect();
    for (i, r) in plant.resonances().as_slice().iter().enumerate() {
        println!(
            "  {:8.3} Hz   zeta {:.4}   peaks {:8.3} / {:8.3} / {:8.3} Hz",
            r.f_hz, r.zeta, peaks[0][i], peaks[1][i], peaks[2][i]
        );
    }
    println!("drift events  : {}", cfg.plant.schedule.len());
    Ok(())
}

fn main() -> std::process::ExitCode {
    runtime::child::init_logging();
    let code = match Cli::parse().command {
        Command::Run(args) => launch(&args),
        // A run that tripped ends the iteration: exit as `run` does on a trip.
        Command::Iterate { run, iterate } => load(&run).and_then(|cfg| {
            let r = shaketable::iterate::cli::main(cfg, &iterate, run.summary_json.as_deref())?;
            Ok(if r.tripped() { exit::TRIP } else { exit::CLEAN })
        }),
        other => real_main(other).map(|()| exit::CLEAN),
    };
    match code {
        Ok(c) => std::process::ExitCode::from(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            let died = e.downcast_ref::<shaketable::supervise::Died>().is_some();
            std::process::ExitCode::from(if died { exit::DIED } else { exit::ERROR })
        }
    }
}

fn real_main(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run(args) => launch(&args).map(|_| ()),
        Command::Sim(args) => simulate(&args),
        Command::Margins {
            run,
            json,
            no_measure,
            png,
        } => {
            let cfg = load(&run)?;
            let (report, curves) = shaketable::margins::report(&cfg, !no_measure)?;
            shaketable::margins::plot::png(&report, &curves, &png)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.render());
                println!("bode plot   {}", png.display());
            }
            if let Some(path) = &run.summary_json {
                std::fs::write(path, serde_json::to_string_pretty(&report)?)?;
            }
            Ok(())
        }
        // `main` runs it (its exit code says whether a run tripped).
        Command::Iterate { .. } => anyhow::bail!("internal: iterate is run by main"),
        Command::Throughput(args) => throughput(&args),
        Command::Plant(args) => describe_plant(&args),
        Command::Latency {
            run,
            wait,
            out,
            round_trips,
            monitor_pairs,
        } => {
            let mut cfg = load(&run)?;
            if let Some(w) = wait {
                cfg.pipeline.controller.wait = w;
                cfg.pipeline.plant.wait = w;
            }
            if let Some(n) = monitor_pairs {
                let cost = shaketable::latency::monitored::compare(&cfg, n)?;
                print!("{}", cost.table());
                std::fs::create_dir_all(&out)?;
                let path = out.join("monitor-cost.json");
                std::fs::write(&path, serde_json::to_string_pretty(&cost)?)?;
                println!("written: {}", path.display());
                return Ok(());
            }
            let report = shaketable::latency::measure(&cfg, &out, round_trips)?;
            print!("{}", report.table());
            println!(
                "written: {}/latency.json, *.hgrm, latency.png",
                out.display()
            );
            Ok(())
        }
        Command::Record(args) => shaketable::remote::record(&args).map(|_| ()),
        Command::Monitor(args) => shaketable::remote::monitor(&args),
        Command::Stop(args) => shaketable::remote::stop(&args),
        Command::PingPeer { kind, id, n } => shaketable::latency::baseline::peer(kind, &id, n),
        Command::Report { file, out, quiet } => {
            let w = shaketable::report::run(&file, &out, quiet)?;
            println!(
                "wrote {} figures and {}",
                w.figures.len(),
                w.index.display()
            );
            Ok(())
        }
        Command::Reproduce { out, quick } => {
            let r = shaketable::reproduce::run(&out, quick)?;
            println!(
                "{} rows from {} runs: {}",
                r.rows.len(),
                r.experiments.len(),
                out.join("REPRODUCTION.md").display()
            );
            Ok(())
        }
        Command::Info { file } => {
            print!("{}", shaketable::replay::info(&file)?);
            Ok(())
        }
        Command::Replay {
            file,
            republish: true,
            speed,
            summary_json,
            ..
        } => republish(&file, speed, summary_json.as_deref()),
        Command::Replay { file, .. } => {
            let bar = indicatif::ProgressBar::new(0);
            let n = shaketable::replay::verify(&file, |i, n| {
                bar.set_length(n);
                bar.set_position(i);
            })?;
            bar.finish_and_clear();
            println!(
                "{}: {n} cycles, every drive and notch set equal bit for bit",
                file.display()
            );
            Ok(())
        }
        Command::WakeJitter {
            rate,
            cycles,
            fifo,
            cpu,
            json,
        } => {
            let setup = shaketable::jitter::Setup {
                rate_hz: rate,
                cycles,
                fifo,
                cpu,
            };
            shaketable::jitter::run(setup, json.as_deref())
        }
        Command::Graph {
            format,
            lockstep,
            no_record,
            monitor,
        } => {
            let g = runtime::topology::Graph {
                mode: if lockstep {
                    runtime::Mode::Lockstep
                } else {
                    runtime::Mode::Realtime
                },
                record: !no_record,
                monitor,
            };
            print!(
                "{}",
                match format {
                    GraphFormat::Text => g.text(),
                    GraphFormat::Mermaid => g.mermaid(),
                    GraphFormat::Dot => g.dot(),
                }
            );
            Ok(())
        }
        Command::Config {
            print_default,
            preset,
            check,
        } => {
            if print_default {
                let cfg = match preset {
                    Some(p) => RunConfig::preset(&p)?,
                    None => RunConfig::default(),
                };
                print!("{}", cfg.to_toml());
            }
            if let Some(path) = check {
                let cfg = RunConfig::load(&path)?;
                Simulation::new(&cfg)?;
                println!("{}: ok", path.display());
            }
            Ok(())
        }
    }
}

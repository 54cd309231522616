//! One skeleton for every process: read the configuration, apply the real-time setup, open
//! the node and the ports the [`topology`](crate::topology) gives the role, wait at the
//! start-up barrier derived from it, run the cycles, stop, write the report.
//!
//! A process is a plain type implementing [`Process`]; its binary is wiring:
//!
//! ```ignore
//! fn main() -> std::process::ExitCode {
//!     let args = Args::parse();
//!     runtime::process::main::<PlantProcess>(&args.child, args.plant)
//! }
//! ```

use protocol::services::Role;
use serde::Serialize;

use crate::child::{self, ChildArgs};
use crate::config::{self, Common, Mode, PipelineConfig, ProcessConfig};
use crate::ports::{Bus, Listener};
use crate::rt::{self, RtReport};
use crate::topology::Graph;
use crate::wait::{self, Waiter, Waitset};

/// What every process knows about its run.
#[derive(Debug, Clone)]
pub struct RunContext {
    /// The whole run configuration (TOML).
    pub text: String,
    /// The top-level keys.
    pub common: Common,
    /// `[pipeline]`.
    pub pipeline: PipelineConfig,
    /// The run's graph.
    pub graph: Graph,
    /// The run id.
    pub run_id: String,
}

impl RunContext {
    /// The mode.
    pub fn mode(&self) -> Mode {
        self.pipeline.mode
    }

    /// The table `key` of the run configuration (absent: its default).
    pub fn section<T: serde::de::DeserializeOwned + Default>(
        &self,
        key: &str,
    ) -> anyhow::Result<T> {
        config::section(&self.text, key)
    }
}

/// Whether the cycle loop goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Run the next cycle.
    Continue,
    /// The run is over (its last cycle, a stop message, a stop request).
    Done,
}

/// One process of the graph.
pub trait Process: Sized {
    /// Its role (its binary's name, its node, its ports).
    const ROLE: Role;
    /// Its own command-line arguments beyond [`ChildArgs`].
    type Args;
    /// What it writes at exit for the launcher.
    type Report: Serialize;
    /// With the `park` wait strategy: how many rings wake it from a sleep in `run`. A reader
    /// that takes every sample and is on no one's critical path wakes once per batch.
    fn park_batch(_run: &RunContext) -> u32 {
        1
    }

    /// Builds the algorithm from the configuration and opens its ports on `bus`.
    fn open(run: &RunContext, args: Self::Args, bus: &Bus) -> anyhow::Result<Self>;

    /// A start-up condition beyond the derived barrier (every peer connected); polled
    /// every millisecond until it holds.
    fn ready(&mut self) -> anyhow::Result<bool> {
        Ok(true)
    }

    /// Runs once after the barrier, before the first cycle.
    fn start(&mut self, _waiter: &Waiter) -> anyhow::Result<()> {
        Ok(())
    }

    /// One cycle.
    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow>;

    /// Runs once after the last cycle, whatever ended the loop (also after an error).
    fn stop(&mut self) -> anyhow::Result<()> {
        Ok(())
    }

    /// The report, with the real-time setup the process got.
    fn report(self, rt: RtReport) -> Self::Report;
}

/// Runs process `P` with `args` and maps the result to the exit code.
pub fn main<P: Process>(child: &ChildArgs, args: P::Args) -> std::process::ExitCode {
    child::exit(P::ROLE.as_str(), run::<P>(child, args))
}

/// The skeleton: config, real-time setup, node, ports, barrier, cycles, stop, report.
pub fn run<P: Process>(child: &ChildArgs, args: P::Args) -> anyhow::Result<()> {
    let text = child::start(child)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let run = RunContext {
        common: config::common(&text)?,
        graph: Graph::of(&pipeline),
        pipeline,
        text,
        run_id: child.run_id.clone(),
    };
    let me: &ProcessConfig = run.pipeline.process(P::ROLE);
    let strategy = me.wait_for(run.mode());
    let bus = Bus::new(&run.run_id, P::ROLE, run.graph, &run.pipeline)?;
    let mut process = P::open(&run, args, &bus)?;
    let rt = rt::apply(P::ROLE.as_str(), me, run.mode());
    let wake = bus.wake(P::ROLE)?;
    let listener: Listener = crate::ports::listener(&wake)?;
    let waitset: Waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let mut waiter = Waiter::new(strategy, &waitset, &listener);
    if let Some(bell) = bus.doorbell(P::ROLE) {
        let (spin_ns, yield_ns) = (
            (me.park_spin_us * 1e3) as u64,
            (me.park_yield_us * 1e3) as u64,
        );
        waiter = waiter.with_park(wait::Park::new(
            bell,
            P::park_batch(&run),
            spin_ns,
            yield_ns,
        ));
    }

    let what = format!("{}: its peers", P::ROLE.as_str());
    wait::connect(run.pipeline.connect_timeout_s, &what, || {
        Ok(bus.peers_connected()? && process.ready()?)
    })?;
    bus.unlink_doorbells();
    tracing::debug!(role = P::ROLE.as_str(), "connected");
    let mut outcome = process.start(&waiter);
    while outcome.is_ok() {
        match process.cycle(&waiter) {
            Ok(Flow::Continue) => {}
            Ok(Flow::Done) => break,
            Err(e) => outcome = Err(e),
        }
    }
    let stopped = process.stop();
    outcome?;
    stopped?;
    let report = process.report(rt);
    if let Some(path) = &child.report {
        crate::report::write(path, &report)?;
    }
    tracing::info!(role = P::ROLE.as_str(), "done");
    Ok(())
}

//! `shaketable graph`: the process graph, as text, Mermaid or DOT.

/// How `shaketable graph` prints.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// One line per edge.
    Text,
    /// A Mermaid flowchart (the README's picture).
    Mermaid,
    /// Graphviz DOT.
    Dot,
}

/// `shaketable graph`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// text, mermaid or dot.
    #[arg(long, value_enum, default_value = "text")]
    pub format: Format,
    /// The graph of a lockstep run (the controller also waits on the detector's status;
    /// the recorder paces the plant).
    #[arg(long)]
    pub lockstep: bool,
    /// The graph of a run without the recorder.
    #[arg(long)]
    pub no_record: bool,
    /// The graph of a run with the monitor (`run --foxglove` / `--zenoh-listen`).
    #[arg(long)]
    pub monitor: bool,
}

/// Prints the graph.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let g = runtime::topology::Graph {
        mode: if args.lockstep {
            runtime::Mode::Lockstep
        } else {
            runtime::Mode::Realtime
        },
        record: !args.no_record,
        monitor: args.monitor,
    };
    print!(
        "{}",
        match args.format {
            Format::Text => g.text(),
            Format::Mermaid => g.mermaid(),
            Format::Dot => g.dot(),
        }
    );
    Ok(())
}

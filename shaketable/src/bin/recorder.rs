//! `recorder`: every off-loop topic of a run into one MCAP file (started by `shaketable run`).

use clap::Parser;
use runtime::child::ChildArgs;
use shaketable_recorder_process::{RecorderArgs, RecorderProcess};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable recorder process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
    #[command(flatten)]
    recorder: RecorderArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    runtime::process::main::<RecorderProcess>(&args.child, args.recorder)
}

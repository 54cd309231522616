//! `detector`: the resonance detector process (started by `shaketable run`).

use clap::Parser;
use runtime::child::ChildArgs;
use shaketable_detector_process::DetectorProcess;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable detector process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    runtime::process::main::<DetectorProcess>(&args.child, ())
}

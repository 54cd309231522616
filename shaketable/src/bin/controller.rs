//! `controller`: the TVC controller process with the notch cascade (started by
//! `shaketable run`).

use clap::Parser;
use runtime::child::ChildArgs;
use shaketable_controller_process::ControllerProcess;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable controller process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    runtime::process::main::<ControllerProcess>(&args.child, ())
}

//! `monitor`: the live view and the remote gateway of a run, off the loop (started by
//! `shaketable run --foxglove` / `--zenoh-listen`).

use clap::Parser;
use runtime::child::ChildArgs;
use shaketable_monitor::process::{MonitorArgs, MonitorProcess};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable monitor process (started by `shaketable run --foxglove / --zenoh-listen`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
    #[command(flatten)]
    monitor: MonitorArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    runtime::process::main::<MonitorProcess>(&args.child, args.monitor)
}

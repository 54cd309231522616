//! `plant-sim`: the plant emulator process and the loop's clock (started by `shaketable run`),
//! or, with `--link`, the far end of a hardware-in-the-loop link serving runs.

use clap::Parser;
use plant_sim_process::{PlantArgs, PlantProcess};
use runtime::child::ChildArgs;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable plant emulator process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
    #[command(flatten)]
    plant: PlantArgs,
}

fn main() -> std::process::ExitCode {
    if std::env::args().any(|a| a == "--link" || a.starts_with("--link=")) {
        let args = shaketable_bench::far_end::Args::parse();
        return runtime::child::exit("plant-sim", shaketable_bench::far_end::main(&args));
    }
    let args = Args::parse();
    runtime::process::main::<PlantProcess>(&args.child, args.plant)
}

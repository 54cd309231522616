//! `plant-sim`: the plant emulator process and the loop's clock (started by `shaketable run`).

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
    let args = Args::parse();
    runtime::process::main::<PlantProcess>(&args.child, args.plant)
}

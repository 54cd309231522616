//! `recorder`: subscribes to every service of the run and accounts for every message
//! (counts, sequence gaps). Never slows the loop: its subscribers drop their oldest sample
//! when full, and the gaps say so. (MCAP output lands with issue #5.)

use clap::Parser;
use protocol::services::{Role, Topic};
use protocol::{DetectorStatus, Drive, ExcitationCommand, NotchCommand, Sensor, flags};
use runtime::child::{self, ChildArgs};
use runtime::ports::{self, Bus};
use runtime::report::RecorderReport;
use runtime::wait::{self, Waited, Waiter};
use runtime::{PipelineConfig, config, rt};
use shaketable_recorder::StreamCount;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable recorder process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    child::exit("recorder", run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let text = child::start(&args.child)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let me = pipeline.process(Role::Recorder);
    let strategy = me.wait_for(pipeline.mode);
    let rt = rt::apply("recorder", me, pipeline.mode);
    let bus = Bus::new(&args.child.run_id, Role::Recorder)?;
    let sensor = ports::subscriber(&bus.topic::<Sensor>(Topic::Sensor)?, 4096)?;
    let drive = ports::subscriber(&bus.topic::<Drive>(Topic::Drive)?, 4096)?;
    let status = ports::subscriber(&bus.topic::<DetectorStatus>(Topic::Status)?, 4096)?;
    let notch = ports::subscriber(&bus.topic::<NotchCommand>(Topic::Notch)?, 16)?;
    let excitation = ports::subscriber(&bus.topic::<ExcitationCommand>(Topic::Excitation)?, 16)?;
    let wake = bus.wake(Role::Recorder)?;
    let listener = ports::listener(&wake)?;
    let waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let waiter = Waiter::new(strategy, &waitset, &listener);

    // sensor, drive, status, notch, excitation
    let mut counts = [StreamCount::default(); 5];
    let mut done = false;
    while !done {
        let got = waiter.until(None, || {
            let mut any = false;
            while let Some(s) = ports::next(&sensor)? {
                any = true;
                if s.flags & flags::STOP != 0 {
                    done = true;
                } else {
                    counts[0].push(s.cycle);
                }
            }
            while let Some(d) = ports::next(&drive)? {
                any = true;
                if d.flags & flags::STOP == 0 {
                    counts[1].push(d.cycle);
                }
            }
            while ports::next(&status)?.is_some() {
                any = true;
                // Published every cycle only in lockstep: count, no gaps.
                counts[2].messages += 1;
            }
            while ports::next(&notch)?.is_some() {
                any = true;
                counts[3].messages += 1;
            }
            while ports::next(&excitation)?.is_some() {
                any = true;
                counts[4].messages += 1;
            }
            Ok((any || done).then_some(()))
        })?;
        if got == Waited::Stop {
            break;
        }
    }
    let names = [
        Topic::Sensor,
        Topic::Drive,
        Topic::Status,
        Topic::Notch,
        Topic::Excitation,
    ]
    .map(|t| t.as_str().to_owned());
    let report = RecorderReport {
        messages: names
            .iter()
            .cloned()
            .zip(counts.iter().map(|c| c.messages))
            .collect(),
        gaps: names
            .iter()
            .cloned()
            .zip(counts.iter().map(|c| c.gaps))
            .collect(),
        rt,
    };
    tracing::info!(?report.messages, ?report.gaps, "recorder: done");
    if let Some(path) = &args.child.report {
        runtime::report::write(path, &report)?;
    }
    Ok(())
}

//! `recorder`: subscribes to every service of the run and writes one MCAP file.
//!
//! Receiving (this thread) and writing (its own thread, zstd inline), both pinned to the
//! recorder's CPU — by default the plant's CPU 0, which leaves CPU 1 to the spinning
//! controller alone (unpinned, the receive thread also ran on CPU 1: 1 482–1 738 misses in
//! 10⁵ cycles against 731–993 pinned) — are joined by a bounded crossbeam channel. In real time nothing waits on the
//! recorder: a full iceoryx2 buffer drops its oldest sample and a full channel drops the
//! message, and both are counted as gaps (in the file and the report). In lockstep the
//! plant waits for the recorder's progress, so the recording is complete.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Parser;
use crossbeam::channel::{Receiver, TrySendError, bounded};
use protocol::services::{Role, Topic};
use protocol::{
    DetectorStatus, Drive, ExcitationCommand, NotchCommand, PlantTruth, RecorderStatus, Sensor,
    flags,
};
use runtime::child::{self, ChildArgs};
use runtime::clock::monotonic_ns;
use runtime::ports::{self, Bus};
use runtime::report::RecorderReport;
use runtime::wait::{self, Waited, Waiter};
use runtime::{Mode, PipelineConfig, config, rt};
use shaketable_recorder::StreamCount;
use shaketable_recorder::writer::{RecordingWriter, topic_index};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable recorder process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
    /// The MCAP file to write.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    child::exit("recorder", run(&args))
}

/// One message on its way to the writer thread.
enum Item {
    Sensor(Sensor),
    Drive(Drive),
    Notch(NotchCommand),
    Excitation(Box<ExcitationCommand>),
    Status(DetectorStatus),
    Truth(PlantTruth),
    End(BTreeMap<String, String>),
}

fn run(args: &Args) -> anyhow::Result<()> {
    let text = child::start(&args.child)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let me = pipeline.process(Role::Recorder);
    let strategy = me.wait_for(pipeline.mode);
    let lockstep = pipeline.mode == Mode::Lockstep;
    let bus = Bus::new(&args.child.run_id, Role::Recorder)?;
    let sensor = ports::subscriber(&bus.topic::<Sensor>(Topic::Sensor)?, 4096)?;
    let drive = ports::subscriber(&bus.topic::<Drive>(Topic::Drive)?, 4096)?;
    let status = ports::subscriber(&bus.topic::<DetectorStatus>(Topic::Status)?, 4096)?;
    let notch = ports::subscriber(&bus.topic::<NotchCommand>(Topic::Notch)?, 16)?;
    let excitation = ports::subscriber(&bus.topic::<ExcitationCommand>(Topic::Excitation)?, 16)?;
    let truth = ports::subscriber(&bus.topic::<PlantTruth>(Topic::Truth)?, 64)?;
    let progress = ports::publisher(&bus.topic::<RecorderStatus>(Topic::Recorder)?)?;
    let wake = bus.wake(Role::Recorder)?;
    let listener = ports::listener(&wake)?;
    let waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let waiter = Waiter::new(strategy, &waitset, &listener);

    let mut metadata = BTreeMap::new();
    metadata.insert("config".to_owned(), text.clone());
    metadata.insert(
        "protocol_version".to_owned(),
        protocol::PROTOCOL_VERSION.to_string(),
    );
    metadata.insert(
        "shaketable_version".to_owned(),
        env!("CARGO_PKG_VERSION").to_owned(),
    );
    metadata.insert("crates".to_owned(), "iceoryx2 0.10, mcap 0.26".to_owned());
    metadata.insert("run_id".to_owned(), args.child.run_id.clone());
    metadata.insert(
        "mode".to_owned(),
        format!("{:?}", pipeline.mode).to_lowercase(),
    );
    let (tx, rx) = bounded::<Item>(1 << 16);
    let writer = match &args.out {
        Some(path) => {
            let w = RecordingWriter::create(path, &metadata)?;
            let mode = pipeline.mode;
            let setup = me.clone();
            Some(std::thread::spawn(move || {
                let got = rt::apply("recorder-writer", &setup, mode);
                write_loop(w, rx).map(|n| (n, got))
            }))
        }
        None => {
            drop(rx);
            None
        }
    };
    let rt = rt::apply("recorder", me, pipeline.mode);

    let mut counts = [StreamCount::default(); Topic::ALL.len()];
    let mut dropped = 0u64;
    let mut done = false;
    // After the plant's stop: until the controller's stop drive too (or 100 ms).
    let mut stop_seen_ns: Option<u64> = None;
    let mut drive_stopped = false;
    let mut published_at = 0u64;
    let forward = |item: Item, dropped: &mut u64| -> anyhow::Result<()> {
        if writer.is_none() {
            return Ok(());
        }
        if lockstep {
            tx.send(item)
                .map_err(|_| anyhow::anyhow!("the writer thread stopped"))?;
        } else if let Err(TrySendError::Full(_)) = tx.try_send(item) {
            *dropped += 1;
        }
        Ok(())
    };
    while !done {
        let got = waiter.until(None, || {
            let mut any = false;
            while let Some(s) = ports::next(&sensor)? {
                any = true;
                if s.flags & flags::STOP != 0 {
                    stop_seen_ns.get_or_insert_with(monotonic_ns);
                } else {
                    counts[topic_index(Topic::Sensor)].push(s.cycle);
                }
                forward(Item::Sensor(s), &mut dropped)?;
            }
            while let Some(d) = ports::next(&drive)? {
                any = true;
                if d.flags & flags::STOP == 0 {
                    counts[topic_index(Topic::Drive)].push(d.cycle);
                } else {
                    drive_stopped = true;
                }
                forward(Item::Drive(d), &mut dropped)?;
            }
            while let Some(s) = ports::next(&status)? {
                any = true;
                counts[topic_index(Topic::Status)].messages += 1;
                forward(Item::Status(s), &mut dropped)?;
            }
            while let Some(c) = ports::next(&notch)? {
                any = true;
                counts[topic_index(Topic::Notch)].messages += 1;
                forward(Item::Notch(c), &mut dropped)?;
            }
            while let Some(t) = ports::next(&truth)? {
                any = true;
                counts[topic_index(Topic::Truth)].messages += 1;
                forward(Item::Truth(t), &mut dropped)?;
            }
            while let Some(c) = ports::next(&excitation)? {
                any = true;
                counts[topic_index(Topic::Excitation)].messages += 1;
                forward(Item::Excitation(Box::new(c)), &mut dropped)?;
            }
            if let Some(t) = stop_seen_ns {
                done = drive_stopped || monotonic_ns() > t + 100_000_000;
            }
            Ok((any || done || stop_seen_ns.is_some()).then_some(()))
        })?;
        let sensors = counts[topic_index(Topic::Sensor)].messages;
        if sensors >= published_at + 256 || done {
            published_at = sensors;
            let gaps = dropped + counts.iter().map(|c| c.gaps).sum::<u64>();
            let st = RecorderStatus {
                next_cycle: sensors,
                publish_ns: monotonic_ns(),
                gaps,
            };
            ports::send(&progress, st)?;
        }
        if got == Waited::Stop {
            break;
        }
    }
    let names: Vec<String> = Topic::ALL.iter().map(|t| t.as_str().to_owned()).collect();
    let mut closing = BTreeMap::new();
    for (n, c) in names.iter().zip(&counts) {
        closing.insert(format!("{n}.messages"), c.messages.to_string());
        closing.insert(format!("{n}.gaps"), c.gaps.to_string());
    }
    closing.insert("dropped_full_queue".to_owned(), dropped.to_string());
    let _ = tx.send(Item::End(closing));
    drop(tx);
    let mut report = RecorderReport {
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
        dropped,
        rt,
        ..RecorderReport::default()
    };
    if let Some(h) = writer {
        let (written, got) = h
            .join()
            .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
        report.written = written;
        report.writer_rt = got;
    }
    tracing::info!(?report.messages, ?report.gaps, "recorder: done");
    if let Some(path) = &args.child.report {
        runtime::report::write(path, &report)?;
    }
    Ok(())
}

/// The writer thread: every item into the file, a flush at least once a second.
fn write_loop(mut w: RecordingWriter, rx: Receiver<Item>) -> anyhow::Result<u64> {
    let mut closing = BTreeMap::new();
    loop {
        let item = match rx.recv_timeout(std::time::Duration::from_millis(200)) {
            Ok(i) => Some(i),
            Err(crossbeam::channel::RecvTimeoutError::Timeout) => None,
            Err(crossbeam::channel::RecvTimeoutError::Disconnected) => break,
        };
        match item {
            Some(Item::Sensor(s)) => w.write(Topic::Sensor, s.publish_ns, &s)?,
            Some(Item::Drive(d)) => w.write(Topic::Drive, d.publish_ns, &d)?,
            Some(Item::Notch(c)) => w.write(Topic::Notch, c.publish_ns, &c)?,
            Some(Item::Excitation(c)) => w.write(Topic::Excitation, c.publish_ns, &*c)?,
            Some(Item::Status(s)) => w.write(Topic::Status, s.publish_ns, &s)?,
            Some(Item::Truth(t)) => w.write(Topic::Truth, t.publish_ns, &t)?,
            Some(Item::End(c)) => {
                closing = c;
                break;
            }
            None => {}
        }
        w.flush_if_due(monotonic_ns())?;
    }
    let n = w.messages().iter().sum();
    w.finish("recorder", &closing)?;
    Ok(n)
}

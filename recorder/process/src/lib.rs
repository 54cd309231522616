//! The recorder process: every off-loop topic of the run into one MCAP file.
//!
//! The loop's cycles come from the plant's tap (one [`CycleRecord`] per cycle, after the
//! drive is in) and are written as the `/sensor` and `/drive` channels, so the file is the
//! same whatever carried them. In real time, receiving (this thread) and writing (its own
//! thread, zstd inline), both pinned to the recorder's CPU — by default the plant's CPU 0,
//! which leaves CPU 1 to the spinning controller alone — are joined by a bounded crossbeam
//! channel, and nothing waits on the recorder: a full iceoryx2 buffer drops its oldest
//! sample and a full channel drops the message, both counted as gaps (in the file and the
//! report). In lockstep the plant waits for the recorder's progress, so the recording is
//! complete, and this thread writes the file itself ([`sink`]).

use std::collections::BTreeMap;
use std::path::PathBuf;

use protocol::services::{Role, Topic};
use protocol::{
    CycleRecord, DetectorStatus, Event, ExcitationCommand, NotchCommand, PlantTruth,
    RecorderStatus, contents, flags,
};
use recorder::StreamCount;
use recorder::sink::Item;
use recorder::writer::topic_index;
pub use report::RecorderReport;
use runtime::clock::monotonic_ns;
use runtime::ports::{Bus, In, Out};
use runtime::process::{Flow, Process, RunContext};

pub mod report;
mod sink;
use runtime::rt::RtReport;
use runtime::wait::{Waited, Waiter};
use sink::Sink;

/// The recorder's own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct RecorderArgs {
    /// The MCAP file to write.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// After the plant's stop, the detector's last messages are awaited this long at most.
const DETECTOR_DRAIN_NS: u64 = 1_000_000_000;
/// After a stop request, the plant's stop (the end of its ramp to zero) is awaited this long.
const STOP_DRAIN_NS: u64 = 2_000_000_000;

/// The recorder process.
#[derive(Debug)]
pub struct RecorderProcess {
    tap: In<CycleRecord>,
    status: In<DetectorStatus>,
    notch: In<NotchCommand>,
    excitation: In<ExcitationCommand>,
    truth: In<PlantTruth>,
    events: In<Event>,
    /// Progress for the plant's back-pressure (lockstep only).
    progress: Option<Out<RecorderStatus>>,
    sink: Sink,
    counts: [StreamCount; Topic::RECORDED.len()],
    dropped: u64,
    /// The most drive-holding tap records the plant reported sending.
    drives_tapped: u64,
    stop_seen_ns: Option<u64>,
    detector_stopped: bool,
    stop_requested_ns: Option<u64>,
    published_at: u64,
}

impl Process for RecorderProcess {
    const ROLE: Role = Role::Recorder;
    type Args = RecorderArgs;
    type Report = RecorderReport;
    /// It takes every sample and paces nothing but the lockstep lead (1024 cycles, with its
    /// progress every 256): woken every 64 messages, it drains them in one go.
    fn park_batch(_run: &RunContext) -> u32 {
        64
    }

    fn open(run: &RunContext, args: RecorderArgs, bus: &Bus) -> anyhow::Result<Self> {
        let sink = Sink::open(args.out.as_deref(), run)?;
        Ok(Self {
            tap: bus.subscriber()?,
            status: bus.subscriber()?,
            notch: bus.subscriber()?,
            excitation: bus.subscriber()?,
            truth: bus.subscriber()?,
            events: bus.subscriber()?,
            progress: match bus.graph().topic(Topic::Recorder) {
                Some(_) => Some(bus.publisher()?),
                None => None,
            },
            sink,
            counts: [StreamCount::default(); Topic::RECORDED.len()],
            dropped: 0,
            drives_tapped: 0,
            stop_seen_ns: None,
            detector_stopped: false,
            stop_requested_ns: None,
            published_at: 0,
        })
    }

    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        let got = waiter.until(None, || {
            let any = self.drain()?;
            Ok::<_, anyhow::Error>(
                (any || self.done() || self.stop_seen_ns.is_some()).then_some(()),
            )
        })?;
        self.sink.idle()?;
        let sensors = self.counts[topic_index(Topic::Sensor)].messages;
        let done = self.done();
        if let Some(progress) = &self.progress
            && (sensors >= self.published_at + 256 || done)
        {
            self.published_at = sensors;
            let gaps = self.dropped + self.gaps().iter().sum::<u64>();
            progress.send(RecorderStatus {
                next_cycle: sensors,
                publish_ns: monotonic_ns(),
                gaps,
            })?;
        }
        if got == Waited::Stop && !done {
            // A stop request: the plant is ramping the valve to zero and will send its stop;
            // record that ramp, for at most STOP_DRAIN_NS.
            let t = *self.stop_requested_ns.get_or_insert_with(monotonic_ns);
            if monotonic_ns() > t + STOP_DRAIN_NS {
                return Ok(Flow::Done);
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        Ok(if done { Flow::Done } else { Flow::Continue })
    }

    fn report(mut self, rt: RtReport) -> RecorderReport {
        let names: Vec<String> = Topic::RECORDED
            .iter()
            .map(|t| t.as_str().to_owned())
            .collect();
        let mut closing = BTreeMap::new();
        let gaps = self.gaps();
        for ((n, c), g) in names.iter().zip(&self.counts).zip(gaps) {
            closing.insert(format!("{n}.messages"), c.messages.to_string());
            closing.insert(format!("{n}.gaps"), g.to_string());
        }
        let absent = self.counts[topic_index(Topic::Drive)].gaps;
        closing.insert("drive.absent_cycles".to_owned(), absent.to_string());
        closing.insert("dropped_full_queue".to_owned(), self.dropped.to_string());
        let written = std::mem::replace(&mut self.sink, Sink::Off).finish(closing);
        let mut report = RecorderReport {
            messages: names
                .iter()
                .cloned()
                .zip(self.counts.iter().map(|c| c.messages))
                .collect(),
            gaps: names.iter().cloned().zip(gaps).collect(),
            absent_drive_cycles: absent,
            dropped: self.dropped,
            rt,
            ..RecorderReport::default()
        };
        match written {
            Ok(w) => {
                report.written = w.messages;
                report.writer_rt = w.writer_rt;
            }
            Err(e) => tracing::error!("recorder: {e:#}"),
        }
        tracing::info!(?report.messages, ?report.gaps, "recorder: done");
        report
    }
}

impl RecorderProcess {
    /// The run is over: the plant's stop is in, and the detector's (or it is overdue).
    fn done(&self) -> bool {
        self.stop_seen_ns
            .is_some_and(|t| self.detector_stopped || monotonic_ns() > t + DETECTOR_DRAIN_NS)
    }

    /// Messages lost per topic (in [`Topic::RECORDED`] order): cycles missing from the tap's
    /// sensor stream, drives the plant tapped that never arrived. A cycle whose drive never
    /// came to the plant (a loop miss) is not a loss: it is counted as an absent cycle.
    fn gaps(&self) -> [u64; Topic::RECORDED.len()] {
        let mut g = [0; Topic::RECORDED.len()];
        g[topic_index(Topic::Sensor)] = self.counts[topic_index(Topic::Sensor)].gaps;
        let drives = self.counts[topic_index(Topic::Drive)].messages;
        g[topic_index(Topic::Drive)] = self.drives_tapped.saturating_sub(drives);
        g
    }

    /// Everything waiting in the subscribers to the writer; whether there was anything.
    fn drain(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        while let Some(r) = self.tap.next()? {
            any = true;
            self.drives_tapped = self.drives_tapped.max(r.drives_tapped);
            if r.contents & contents::SENSOR != 0 {
                if r.flags & flags::STOP != 0 {
                    self.stop_seen_ns.get_or_insert_with(monotonic_ns);
                } else {
                    self.counts[topic_index(Topic::Sensor)].push(r.cycle);
                }
                self.forward(Item::Sensor(r.sensor))?;
            }
            if r.contents & contents::DRIVE != 0 {
                self.counts[topic_index(Topic::Drive)].push(r.drive.cycle);
                self.forward(Item::Drive(r.drive))?;
            }
        }
        while let Some(s) = self.status.next()? {
            any = true;
            self.detector_stopped |= s.flags & flags::STOP != 0;
            self.counts[topic_index(Topic::Status)].messages += 1;
            self.forward(Item::Status(s))?;
        }
        while let Some(c) = self.notch.next()? {
            any = true;
            self.counts[topic_index(Topic::Notch)].messages += 1;
            self.forward(Item::Notch(c))?;
        }
        while let Some(t) = self.truth.next()? {
            any = true;
            self.counts[topic_index(Topic::Truth)].messages += 1;
            self.forward(Item::Truth(t))?;
        }
        while let Some(e) = self.events.next()? {
            any = true;
            tracing::info!(cycle = e.cycle, signal = %e.signal(), value = e.value, "recorder: event recorded");
            self.counts[topic_index(Topic::Events)].messages += 1;
            self.forward(Item::Event(e))?;
        }
        while let Some(c) = self.excitation.next()? {
            any = true;
            self.counts[topic_index(Topic::Excitation)].messages += 1;
            self.forward(Item::Excitation(Box::new(c)))?;
        }
        Ok(any)
    }

    /// To the sink: written here in lockstep (nothing is lost), dropped and counted in
    /// real time when the writer thread's queue is full (nothing waits).
    fn forward(&mut self, item: Item) -> anyhow::Result<()> {
        if !self.sink.forward(item)? {
            self.dropped += 1;
        }
        Ok(())
    }
}

/// The recording's `shaketable` metadata ([`recorder::metadata`]) of this run (the monitor's
/// remote recorder writes the same).
pub fn metadata(run: &RunContext) -> BTreeMap<String, String> {
    recorder::metadata::metadata(recorder::metadata::RunIdentity {
        config: &run.text,
        run_id: &run.run_id,
        mode: run.mode().as_str(),
        crates: runtime::CRATES,
    })
}

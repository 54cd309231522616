//! Where the recorder's messages go: in real time a writer thread behind a bounded channel
//! (nothing waits on the file, a full channel drops and counts), in lockstep the receiving
//! thread itself.
//!
//! In lockstep the plant waits for the recorder's progress anyway, and handing each message
//! to a second thread on the same core cost more than writing it (a channel wake-up per
//! message, the writer's spin in `recv`): writing inline raised a lockstep run with the
//! recorder from ~46 000 to the figure in the README (#28).

use std::collections::BTreeMap;
use std::path::Path;
use std::thread::JoinHandle;

use crossbeam::channel::{Sender, TrySendError, bounded};
use recorder::sink::{Item, write_loop};
use recorder::writer::RecordingWriter;
use runtime::clock::monotonic_ns;
use runtime::process::RunContext;
use runtime::rt::{self, RtReport};

type Writer = JoinHandle<anyhow::Result<(u64, RtReport)>>;

/// The recording's destination.
#[derive(Debug)]
pub(crate) enum Sink {
    /// No file: the messages are counted, not written.
    Off,
    /// Real time: the writer thread (zstd inline, pinned like the recorder).
    Thread { tx: Sender<Item>, writer: Writer },
    /// Lockstep: written by the receiving thread.
    Inline(Box<RecordingWriter>),
}

/// What the sink wrote, at the end.
#[derive(Debug, Default)]
pub(crate) struct Written {
    /// Messages in the file.
    pub messages: u64,
    /// The writer thread's real-time setup (default when there is none).
    pub writer_rt: RtReport,
}

impl Sink {
    /// Creates `path` (with the run's metadata) and the sink for the run's mode.
    pub fn open(path: Option<&Path>, run: &RunContext) -> anyhow::Result<Self> {
        let Some(path) = path else {
            return Ok(Self::Off);
        };
        let w = RecordingWriter::create(path, &crate::metadata(run))?;
        if run.mode() == runtime::Mode::Lockstep {
            return Ok(Self::Inline(Box::new(w)));
        }
        let (tx, rx) = bounded::<Item>(1 << 16);
        let (mode, setup) = (
            run.mode(),
            run.pipeline
                .process(protocol::services::Role::Recorder)
                .clone(),
        );
        let writer = std::thread::spawn(move || {
            let got = rt::apply("recorder-writer", &setup, mode);
            Ok((write_loop(w, rx, monotonic_ns)?, got))
        });
        Ok(Self::Thread { tx, writer })
    }

    /// Hands `item` on; false if a full queue dropped it (real time only: inline writing
    /// and lockstep lose nothing).
    pub fn forward(&mut self, item: Item) -> anyhow::Result<bool> {
        match self {
            Self::Off => Ok(true),
            Self::Inline(w) => {
                w.write_item(&item)?;
                Ok(true)
            }
            Self::Thread { tx, .. } => match tx.try_send(item) {
                Ok(()) => Ok(true),
                Err(TrySendError::Full(_)) => Ok(false),
                Err(TrySendError::Disconnected(_)) => {
                    anyhow::bail!("the writer thread stopped")
                }
            },
        }
    }

    /// Between batches: an inline writer ends its chunk once a second, so a recording cut
    /// short still holds what came before.
    pub fn idle(&mut self) -> anyhow::Result<()> {
        if let Self::Inline(w) = self {
            w.flush_if_due(monotonic_ns())?;
        }
        Ok(())
    }

    /// Writes the closing metadata and finishes the file.
    pub fn finish(self, closing: BTreeMap<String, String>) -> anyhow::Result<Written> {
        match self {
            Self::Off => Ok(Written::default()),
            Self::Inline(w) => {
                let messages = w.messages().iter().sum();
                w.finish("recorder", &closing)?;
                Ok(Written {
                    messages,
                    writer_rt: RtReport::default(),
                })
            }
            Self::Thread { tx, writer } => {
                let _ = tx.send(Item::End(closing));
                drop(tx);
                match writer.join() {
                    Ok(Ok((messages, writer_rt))) => Ok(Written {
                        messages,
                        writer_rt,
                    }),
                    Ok(Err(e)) => Err(e.context("the writer failed")),
                    Err(_) => anyhow::bail!("the writer thread panicked"),
                }
            }
        }
    }
}

//! The writer thread's side of the recorder: the messages on their way to the file, and the
//! loop that writes them with a flush at least once a second.

use std::collections::BTreeMap;

use crossbeam::channel::{Receiver, RecvTimeoutError};
use protocol::{DetectorStatus, Drive, Event, ExcitationCommand, NotchCommand, PlantTruth, Sensor};

use crate::schema::from_cdr;
use crate::writer::{RecordingWriter, WriteError};
use protocol::services::Topic;

/// One message on its way to the writer thread.
#[derive(Debug)]
pub enum Item {
    /// A sensor sample.
    Sensor(Sensor),
    /// A drive.
    Drive(Drive),
    /// A notch command.
    Notch(NotchCommand),
    /// An excitation command (boxed: 1.6 kB).
    Excitation(Box<ExcitationCommand>),
    /// A detector status.
    Status(DetectorStatus),
    /// The plant's truth.
    Truth(PlantTruth),
    /// A trip or a degraded mode.
    Event(Event),
    /// The end: the closing metadata (counts and gaps).
    End(BTreeMap<String, String>),
}

impl Item {
    /// The item of a CDR body on `topic`'s channel (what a remote recorder receives); none
    /// for a body of the wrong size or header, or a topic that is not recorded.
    pub fn from_cdr(topic: Topic, body: &[u8]) -> Option<Item> {
        Some(match topic {
            Topic::Sensor => Item::Sensor(from_cdr(body)?),
            Topic::Drive => Item::Drive(from_cdr(body)?),
            Topic::Notch => Item::Notch(from_cdr(body)?),
            Topic::Excitation => Item::Excitation(Box::new(from_cdr(body)?)),
            Topic::Status => Item::Status(from_cdr(body)?),
            Topic::Truth => Item::Truth(from_cdr(body)?),
            Topic::Events => Item::Event(from_cdr(body)?),
            Topic::Recorder | Topic::Tap | Topic::Operator => return None,
        })
    }

    /// The message's publish time (its log time in the file), ns; 0 for [`Item::End`].
    pub fn publish_ns(&self) -> u64 {
        match self {
            Item::Sensor(s) => s.publish_ns,
            Item::Drive(d) => d.publish_ns,
            Item::Notch(c) => c.publish_ns,
            Item::Excitation(c) => c.publish_ns,
            Item::Status(s) => s.publish_ns,
            Item::Truth(t) => t.publish_ns,
            Item::Event(e) => e.publish_ns,
            Item::End(_) => 0,
        }
    }
}

/// Writes every item into `w` until [`Item::End`] or the channel closes, flushing at least
/// once a second (`now_ns` is the clock); finishes the file. Returns the messages written.
pub fn write_loop(
    mut w: RecordingWriter,
    rx: Receiver<Item>,
    now_ns: impl Fn() -> u64,
) -> Result<u64, WriteError> {
    let mut closing = BTreeMap::new();
    loop {
        let item = match rx.recv_timeout(std::time::Duration::from_millis(200)) {
            Ok(i) => Some(i),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        match item {
            Some(Item::End(c)) => {
                closing = c;
                break;
            }
            Some(item) => w.write_item(&item)?,
            None => {}
        }
        w.flush_if_due(now_ns())?;
    }
    let n = w.messages().iter().sum();
    w.finish("recorder", &closing)?;
    Ok(n)
}

impl RecordingWriter {
    /// Writes one item's message ([`Item::End`] writes nothing: see [`Self::finish`]).
    pub fn write_item(&mut self, item: &Item) -> Result<(), WriteError> {
        match item {
            Item::Sensor(s) => self.write(s.publish_ns, s),
            Item::Drive(d) => self.write(d.publish_ns, d),
            Item::Notch(c) => self.write(c.publish_ns, c),
            Item::Excitation(c) => self.write(c.publish_ns, &**c),
            Item::Status(s) => self.write(s.publish_ns, s),
            Item::Truth(t) => self.write(t.publish_ns, t),
            Item::Event(e) => self.write(e.publish_ns, e),
            Item::End(_) => Ok(()),
        }
    }
}

//! Reading a recording back: every readable message, in file order, and the metadata.
//! A truncated or corrupted file yields what it holds up to the damage, with the error.

use std::collections::BTreeMap;

use protocol::services::Topic;
use protocol::{DetectorStatus, Drive, ExcitationCommand, NotchCommand, Sensor};

use crate::schema::from_cdr;
use crate::writer::channel_name;

/// What is wrong with a file as a whole (anything past its start is reported in
/// [`Recording::damage`] instead).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Empty.
    #[error("the file is empty")]
    Empty,
    /// Does not start with the MCAP magic.
    #[error("not an MCAP file (no MCAP magic at the start)")]
    NotMcap,
}

/// The contents of a recording.
#[derive(Debug, Default, Clone)]
pub struct Recording {
    /// Metadata records by name (`shaketable`: config, versions; `recorder`: counts, gaps).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Sensor messages.
    pub sensors: Vec<Sensor>,
    /// Drive messages.
    pub drives: Vec<Drive>,
    /// Notch commands.
    pub notches: Vec<NotchCommand>,
    /// Excitation commands (boxed: 1.6 kB each).
    pub excitations: Vec<Box<ExcitationCommand>>,
    /// Detector status messages.
    pub statuses: Vec<DetectorStatus>,
    /// The plant's ground truth over time.
    pub truth: Vec<protocol::PlantTruth>,
    /// Trips and degraded modes.
    pub events: Vec<protocol::Event>,
    /// Messages on a known channel whose body was not the expected type (wrong schema).
    pub undecodable: u64,
    /// Messages on channels this reader does not know.
    pub foreign: u64,
    /// First and last log time, ns.
    pub log_range_ns: Option<(u64, u64)>,
    /// The file ended with its footer (finished cleanly).
    pub complete: bool,
    /// Where reading stopped early, and why (truncation, CRC, corruption).
    pub damage: Option<String>,
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl Recording {
    /// The value of `key` in the `shaketable` metadata.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .get("shaketable")?
            .get(key)
            .map(|s| s.as_str())
    }
}

/// Reads `bytes` (a whole file, or the prefix of one).
pub fn read(bytes: &[u8]) -> Result<Recording, ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    if !bytes.starts_with(MAGIC) {
        return Err(ReadError::NotMcap);
    }
    let mut r = Recording::default();
    let mut topics: BTreeMap<u16, Option<Topic>> = BTreeMap::new();
    for rec in Records::new(bytes) {
        let rec = match rec {
            Ok(x) => x,
            Err(e) => {
                r.damage = Some(e.to_string());
                break;
            }
        };
        use mcap::records::Record;
        match rec {
            Record::Channel(c) => {
                let t = Topic::RECORDED
                    .into_iter()
                    .find(|t| channel_name(*t) == c.topic);
                topics.insert(c.id, t);
            }
            Record::Message { header, data } => {
                let Some(Some(topic)) = topics.get(&header.channel_id) else {
                    r.foreign += 1;
                    continue;
                };
                let ok = match topic {
                    Topic::Sensor => from_cdr(&data).map(|m| r.sensors.push(m)).is_some(),
                    Topic::Drive => from_cdr(&data).map(|m| r.drives.push(m)).is_some(),
                    Topic::Notch => from_cdr(&data).map(|m| r.notches.push(m)).is_some(),
                    Topic::Status => from_cdr(&data).map(|m| r.statuses.push(m)).is_some(),
                    Topic::Excitation => from_cdr::<ExcitationCommand>(&data)
                        .map(|m| r.excitations.push(Box::new(m)))
                        .is_some(),
                    Topic::Recorder => from_cdr::<protocol::RecorderStatus>(&data).is_some(),
                    Topic::Truth => from_cdr(&data).map(|m| r.truth.push(m)).is_some(),
                    Topic::Tap => from_cdr::<protocol::CycleRecord>(&data).is_some(),
                    Topic::Events => from_cdr(&data).map(|m| r.events.push(m)).is_some(),
                };
                if !ok {
                    r.undecodable += 1;
                }
                let t = header.log_time;
                r.log_range_ns = Some(match r.log_range_ns {
                    None => (t, t),
                    Some((a, b)) => (a.min(t), b.max(t)),
                });
            }
            Record::Metadata(m) => {
                r.metadata.insert(m.name, m.metadata);
            }
            Record::Footer(_) => r.complete = true,
            _ => {}
        }
    }
    Ok(r)
}

/// Largest record (or decompressed chunk) accepted, bytes: a corrupted length field must
/// not make the reader allocate exabytes (found by the corruption test: mcap's reader
/// without a limit aborts on allocation failure).
const RECORD_LIMIT: usize = 64 << 20;

/// Every record of a file in order, chunks flattened, CRCs checked, lengths bounded.
struct Records<'a> {
    buf: &'a [u8],
    reader: mcap::sans_io::LinearReader,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8]) -> Self {
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT.min(buf.len().max(1 << 20) * 64));
        Self {
            buf,
            reader: mcap::sans_io::LinearReader::new_with_options(options),
        }
    }
}

impl Iterator for Records<'_> {
    type Item = mcap::McapResult<mcap::records::Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        use mcap::sans_io::LinearReadEvent;
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let len = need.min(self.buf.len());
                    self.reader.insert(len).copy_from_slice(&self.buf[..len]);
                    self.reader.notify_read(len);
                    self.buf = &self.buf[len..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::read::parse_record(opcode, data).map(|r| r.into_owned()));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

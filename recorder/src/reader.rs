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
    /// The source could not be read.
    #[error("read error: {0}")]
    Io(String),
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

/// One decoded message of a recording.
#[derive(Debug, Clone)]
pub enum Message {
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
    /// The plant's ground truth.
    Truth(protocol::PlantTruth),
    /// A trip or degraded mode.
    Event(protocol::Event),
    /// A message of a known channel this reader does not keep (recorder status, tap).
    Other,
}

/// What a [`Stream`] yields, in file order.
// Each item is consumed as it is yielded; boxing the message would cost an allocation per
// message to save a copy of 256 bytes.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Item {
    /// A metadata record: name and entries.
    Metadata(String, BTreeMap<String, String>),
    /// A message with its log time, ns.
    Message(u64, Message),
    /// A message on a known channel whose body is not the expected type (wrong schema),
    /// with its log time, ns.
    Undecodable(u64),
    /// A message on a channel this reader does not know.
    Foreign,
    /// The footer: the file was finished cleanly.
    Footer,
}

/// A recording read record by record from any byte source, in bounded memory (one record
/// or decompressed chunk at a time): for files too large to hold. A truncated or corrupted
/// source ends the stream early with [`Stream::damage`] set.
pub struct Stream<R> {
    src: R,
    reader: mcap::sans_io::LinearReader,
    topics: BTreeMap<u16, Option<Topic>>,
    bytes_read: u64,
    damage: Option<String>,
    started: bool,
    done: bool,
}

impl<R> std::fmt::Debug for Stream<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stream")
            .field("bytes_read", &self.bytes_read)
            .field("damage", &self.damage)
            .finish_non_exhaustive()
    }
}

impl<R: std::io::Read> Stream<R> {
    /// A stream over `src`; `len_hint` (the file's size, if known) bounds the largest record
    /// accepted further.
    pub fn new(src: R, len_hint: Option<u64>) -> Self {
        let limit = match len_hint {
            Some(n) => RECORD_LIMIT.min((n as usize).max(1 << 20).saturating_mul(64)),
            None => RECORD_LIMIT,
        };
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(limit);
        Self {
            src,
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            topics: BTreeMap::new(),
            bytes_read: 0,
            damage: None,
            started: false,
            done: false,
        }
    }

    /// Bytes consumed from the source so far (for a progress bar).
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// Where reading stopped early, and why (truncation, CRC, corruption, I/O).
    pub fn damage(&self) -> Option<&str> {
        self.damage.as_deref()
    }

    /// Checks the magic at the start (the first call only).
    fn start(&mut self) -> Result<(), ReadError> {
        self.started = true;
        let mut head = [0u8; MAGIC.len()];
        let mut n = 0;
        while n < head.len() {
            match self.src.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(ReadError::Io(e.to_string())),
            }
        }
        if n == 0 {
            return Err(ReadError::Empty);
        }
        if head[..n] != MAGIC[..n] || n < MAGIC.len() {
            return Err(ReadError::NotMcap);
        }
        self.bytes_read = n as u64;
        let buf = self.reader.insert(n);
        buf.copy_from_slice(&head[..n]);
        self.reader.notify_read(n);
        Ok(())
    }

    /// Checks that the source is an MCAP file; call before iterating (iterating an
    /// unchecked stream checks it, and an error ends the stream as damage).
    pub fn check(&mut self) -> Result<(), ReadError> {
        if self.started {
            return Ok(());
        }
        self.start()
    }

    fn next_record(&mut self) -> Option<Result<mcap::records::Record<'static>, String>> {
        use mcap::sans_io::LinearReadEvent;
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let buf = self.reader.insert(need);
                    let n = loop {
                        match self.src.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Some(Err(format!("read error: {e}"))),
                        }
                    };
                    self.reader.notify_read(n);
                    self.bytes_read += n as u64;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(
                        mcap::read::parse_record(opcode, data)
                            .map(|r| r.into_owned())
                            .map_err(|e| e.to_string()),
                    );
                }
                Err(e) => return Some(Err(e.to_string())),
            }
        }
        None
    }

    fn decode(&mut self, channel_id: u16, data: &[u8]) -> Item {
        let Some(Some(topic)) = self.topics.get(&channel_id) else {
            return Item::Foreign;
        };
        let m = match topic {
            Topic::Sensor => from_cdr(data).map(Message::Sensor),
            Topic::Drive => from_cdr(data).map(Message::Drive),
            Topic::Notch => from_cdr(data).map(Message::Notch),
            Topic::Status => from_cdr(data).map(Message::Status),
            Topic::Excitation => {
                from_cdr::<ExcitationCommand>(data).map(|m| Message::Excitation(Box::new(m)))
            }
            Topic::Recorder => from_cdr::<protocol::RecorderStatus>(data).map(|_| Message::Other),
            Topic::Truth => from_cdr(data).map(Message::Truth),
            Topic::Tap => from_cdr::<protocol::CycleRecord>(data).map(|_| Message::Other),
            Topic::Events => from_cdr(data).map(Message::Event),
            Topic::Operator => from_cdr::<protocol::OperatorCommand>(data).map(|_| Message::Other),
        };
        match m {
            Some(m) => Item::Message(0, m),
            None => Item::Undecodable(0),
        }
    }
}

impl<R: std::io::Read> Iterator for Stream<R> {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        if self.done {
            return None;
        }
        if !self.started
            && let Err(e) = self.start()
        {
            self.damage = Some(e.to_string());
            self.done = true;
            return None;
        }
        use mcap::records::Record;
        loop {
            let rec = match self.next_record() {
                None => {
                    self.done = true;
                    return None;
                }
                Some(Err(e)) => {
                    self.damage = Some(e);
                    self.done = true;
                    return None;
                }
                Some(Ok(r)) => r,
            };
            match rec {
                Record::Channel(c) => {
                    let t = Topic::RECORDED
                        .into_iter()
                        .find(|t| channel_name(*t) == c.topic);
                    self.topics.insert(c.id, t);
                }
                Record::Message { header, data } => {
                    return Some(match self.decode(header.channel_id, &data) {
                        Item::Message(_, m) => Item::Message(header.log_time, m),
                        Item::Undecodable(_) => Item::Undecodable(header.log_time),
                        other => other,
                    });
                }
                Record::Metadata(m) => return Some(Item::Metadata(m.name, m.metadata)),
                Record::Footer(_) => return Some(Item::Footer),
                _ => {}
            }
        }
    }
}

/// Reads `bytes` (a whole file, or the prefix of one).
pub fn read(bytes: &[u8]) -> Result<Recording, ReadError> {
    let mut stream = Stream::new(bytes, Some(bytes.len() as u64));
    stream.check()?;
    let mut r = Recording::default();
    for item in stream.by_ref() {
        let t = match item {
            Item::Message(t, m) => {
                match m {
                    Message::Sensor(m) => r.sensors.push(m),
                    Message::Drive(m) => r.drives.push(m),
                    Message::Notch(m) => r.notches.push(m),
                    Message::Status(m) => r.statuses.push(m),
                    Message::Excitation(m) => r.excitations.push(m),
                    Message::Truth(m) => r.truth.push(m),
                    Message::Event(m) => r.events.push(m),
                    Message::Other => {}
                }
                t
            }
            Item::Undecodable(t) => {
                r.undecodable += 1;
                t
            }
            Item::Foreign => {
                r.foreign += 1;
                continue;
            }
            Item::Metadata(name, m) => {
                r.metadata.insert(name, m);
                continue;
            }
            Item::Footer => {
                r.complete = true;
                continue;
            }
        };
        r.log_range_ns = Some(match r.log_range_ns {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
    }
    r.damage = stream.damage().map(str::to_owned);
    Ok(r)
}

/// Largest record (or decompressed chunk) accepted, bytes: a corrupted length field must
/// not make the reader allocate exabytes (found by the corruption test: mcap's reader
/// without a limit aborts on allocation failure).
const RECORD_LIMIT: usize = 64 << 20;

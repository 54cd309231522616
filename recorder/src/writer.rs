//! The MCAP file of one run: zstd chunks, one channel per topic, flushed at least once a
//! second (a chunk ends at every flush, so a killed recorder loses at most that).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use protocol::Message;
use protocol::services::Topic;

use crate::schema::{cdr, schema};

/// Flush interval, ns.
pub const FLUSH_NS: u64 = 1_000_000_000;
/// Uncompressed bytes after which a chunk ends even before its flush.
pub const CHUNK_BYTES: u64 = 16 << 20;
/// The zstd level of the chunks.
pub const ZSTD_LEVEL: u32 = 1;

/// What can go wrong writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be created.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("MCAP write failed: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// An open recording.
pub struct RecordingWriter {
    w: mcap::Writer<BufWriter<File>>,
    channels: [u16; Topic::RECORDED.len()],
    sequence: [u32; Topic::RECORDED.len()],
    messages: [u64; Topic::RECORDED.len()],
    buf: Vec<u8>,
    last_flush_ns: u64,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("messages", &self.messages)
            .finish()
    }
}

/// Position of `topic` in [`Topic::RECORDED`] (the tap, never recorded as itself, maps to 0).
pub fn topic_index(topic: Topic) -> usize {
    Topic::RECORDED
        .iter()
        .position(|t| *t == topic)
        .unwrap_or(0)
}

/// The MCAP topic name of a pipeline topic.
pub fn channel_name(topic: Topic) -> String {
    format!("/{}", topic.as_str())
}

impl RecordingWriter {
    /// Creates `path` with every channel and the run's metadata (record name `shaketable`).
    pub fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|source| WriteError::Create {
            path: path.display().to_string(),
            source,
        })?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("ros2")
            .library(concat!("shaketable-recorder ", env!("CARGO_PKG_VERSION")))
            // Larger than a second of the loop (10 kHz: ~2.9 MB of /sensor and /drive): the
            // once-a-second flush ends every chunk, so the file has one chunk, and the writer
            // one chunk index entry in memory (~0.3 KiB, until `finish` writes the summary),
            // per second of recording. Seeking writes chunks in place: no buffer of this size.
            .chunk_size(Some(CHUNK_BYTES))
            // Compress in the writer thread itself (pinned by the recorder): no zstd worker
            // threads that could land on the loop's cores.
            .compression_threads(0)
            // zstd level 1 (the fastest), not the default 3: ~1.4x the file, half the
            // compressor's time, which a lockstep recording is bound by (#28).
            .compression_level(ZSTD_LEVEL)
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let mut channels = [0; Topic::RECORDED.len()];
        for (i, t) in Topic::RECORDED.iter().enumerate() {
            let (name, text) = schema(*t);
            let sid = w.add_schema(name, "ros2msg", text.as_bytes())?;
            channels[i] = w.add_channel(sid, &channel_name(*t), "cdr", &BTreeMap::new())?;
        }
        w.write_metadata(&mcap::records::Metadata {
            name: "shaketable".into(),
            metadata: metadata.clone(),
        })?;
        Ok(Self {
            w,
            channels,
            sequence: [0; Topic::RECORDED.len()],
            messages: [0; Topic::RECORDED.len()],
            buf: Vec::with_capacity(2048),
            last_flush_ns: 0,
        })
    }

    /// Writes one message (log time = its publish time).
    pub fn write<T: Message>(&mut self, publish_ns: u64, msg: &T) -> Result<(), WriteError> {
        let i = topic_index(T::TOPIC);
        cdr(msg, &mut self.buf);
        self.sequence[i] = self.sequence[i].wrapping_add(1);
        self.messages[i] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[i],
            sequence: self.sequence[i],
            log_time: publish_ns,
            publish_time: publish_ns,
        };
        self.w.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }

    /// Ends the chunk and flushes to the file if the last flush is `FLUSH_NS` ago.
    pub fn flush_if_due(&mut self, now_ns: u64) -> Result<(), WriteError> {
        if now_ns.saturating_sub(self.last_flush_ns) >= FLUSH_NS {
            self.w.flush()?;
            self.last_flush_ns = now_ns;
        }
        Ok(())
    }

    /// Messages written per topic (in [`Topic::RECORDED`] order).
    pub fn messages(&self) -> [u64; Topic::RECORDED.len()] {
        self.messages
    }

    /// Writes a closing metadata record `name` and finishes the file (summary and index).
    pub fn finish(
        mut self,
        name: &str,
        closing: &BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        self.w.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata: closing.clone(),
        })?;
        self.w.finish()?;
        Ok(())
    }
}

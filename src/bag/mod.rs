//! ROS bag (format 2.0) reader: image topics as a stream of gray frames.
//!
//! The V4RL wide-baseline sequences and most public drone datasets are ROS1
//! bags. This module reads them without ROS and without C libraries: the
//! records, the index, `none`/`bz2`/`lz4` chunks and the two image message
//! types, one chunk in memory at a time. It is also the format reference
//! the code follows; ROS's own description is
//! <http://wiki.ros.org/Bags/Format/2.0>.
//!
//! # Usage
//! ```
//! use vpr::bag::{Bag, FrameOptions};
//! # fn main() -> vpr::Result<()> {
//! let bag = Bag::open("fixtures/bags/none_mono8.bag")?;
//! let info = bag.info()?;
//! assert_eq!(info.topics[0].topic, "/cam0/image_raw");
//! let mut frames = bag.frames("/cam0/image_raw", &FrameOptions::default())?;
//! for frame in frames.by_ref() {
//!     let frame = frame?;
//!     assert!(frame.image.width() > 0);
//! }
//! assert!(frames.warnings().is_empty());
//! # Ok(())
//! # }
//! ```
//!
//! # File layout
//! ```text
//! #ROSBAG V2.0\n                       13 bytes of magic
//! bag header record                    padded with spaces to 4096 bytes
//! chunk record, index data records…    repeated: one chunk, then one index
//!                                      data record per connection in it
//! connection records…                  the index section, at index_pos:
//! chunk info records…                  one per connection, one per chunk
//! ```
//!
//! # Records
//! Every record is `header_len: u32, header, data_len: u32, data`
//! (little-endian throughout). The header is a sequence of fields
//! `field_len: u32, name=value`; the `op` field (one byte) names the kind.
//!
//! | op | record | header fields | data |
//! |---|---|---|---|
//! | 0x03 | bag header | `index_pos: u64`, `conn_count: u32`, `chunk_count: u32` | spaces |
//! | 0x05 | chunk | `compression: string` (`none`, `bz2`, `lz4`), `size: u32` (uncompressed) | connection and message records, compressed |
//! | 0x07 | connection | `conn: u32`, `topic: string` | a second header: `topic`, `type`, `md5sum`, `message_definition`, optional `callerid`, `latching` |
//! | 0x02 | message data | `conn: u32`, `time: time` (receipt time) | the serialized message |
//! | 0x04 | index data | `ver: u32` (= 1), `conn: u32`, `count: u32` | `count` × (`time`, `offset: u32` into the uncompressed chunk) |
//! | 0x06 | chunk info | `ver: u32` (= 1), `chunk_pos: u64`, `start_time`, `end_time: time`, `count: u32` | `count` × (`conn: u32`, `count: u32`) |
//!
//! A `time` is `sec: u32, nsec: u32` (8 bytes); this module carries times as
//! nanoseconds in a `u64`.
//!
//! # Reading
//! - **Through the index** (a bag closed properly, `index_pos ≠ 0`): the
//!   connection and chunk info records at `index_pos` give every topic, its
//!   type and, per chunk, its time span and per-connection counts.
//!   [`Bag::info`] needs nothing else. A frame stream visits the chunks that
//!   hold the topic, in order of start time; the index data records after
//!   each chunk give the messages' times and offsets.
//! - **By sequential scan** (no index: `index_pos = 0`, a recording that
//!   was not closed, or an index past the end of a truncated file): records
//!   are read from the first one after the bag header; connection records
//!   inside the chunks give the topics as they appear. The scan stops at the
//!   first record the file ends inside of and reports its byte offset as a
//!   warning: every intact chunk before it is delivered.
//!
//! Within one chunk, a topic's messages are delivered in order of receipt
//! time (stable for equal times); chunks are delivered in order of start
//! time (index) or file order (scan), which recorders make the same. Chunks
//! whose time spans overlap would not be merged message by message.
//!
//! # Memory
//! One compressed and one decompressed chunk, whatever the bag size, plus
//! the index (a few dozen bytes per chunk). Lengths read from the file are
//! checked before anything is allocated: record headers above 64 KiB and
//! chunks above 512 MiB are errors.
//!
//! # Chunk compression and image messages
//! See [`chunk`] (`none`, `bz2`, `lz4` including `roslz4` frames) and
//! [`message`] (`sensor_msgs/Image` encodings, gray conversion rules,
//! `sensor_msgs/CompressedImage`).
//!
//! # Errors and warnings
//! Wrong magic, format 1.2, an unknown topic (the message lists the image
//! topics there are), a non-image topic, an unsupported encoding, a corrupt
//! chunk (its byte offset) and absurd lengths are [`crate::Error::Format`]
//! errors naming the bag. A truncated file or an unreadable index is a
//! warning ([`Bag::warnings`], [`Frames::warnings`]) and what is intact is
//! read.

#[doc(hidden)]
pub mod chunk;
#[doc(hidden)]
pub mod extract;
mod frames;
mod lz4frame;
#[doc(hidden)]
pub mod message;
mod record;
mod source;

#[doc(hidden)]
pub use chunk::Compression;
pub use extract::{extract, ExtractSummary};
#[doc(hidden)]
pub use frames::Frames;
pub use frames::{Frame, FrameOptions};
#[doc(hidden)]
pub use message::ImageType;
#[doc(hidden)]
pub use record::{MAX_CHUNK_SIZE, MAX_HEADER_LEN};
pub use source::BagSource;

use crate::error::{Error, Result};
use record::{file_record, read_data, Fields, FileRecord, Op, ReadError};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// Magic of format 2.0.
const MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";
/// Offset of the bag header record.
const BAG_HEADER_POS: u64 = MAGIC.len() as u64;

/// One connection: a topic published with one message type.
#[doc(hidden)]
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// The `conn` id.
    pub id: u32,
    /// Topic name, e.g. `/cam0/image_raw`.
    pub topic: String,
    /// Message type, e.g. `sensor_msgs/Image`.
    pub msg_type: String,
}

/// One chunk as the index describes it.
#[derive(Clone, Debug)]
pub(crate) struct ChunkInfo {
    pos: u64,
    start_ns: u64,
    end_ns: u64,
    /// (conn, message count).
    counts: Vec<(u32, u32)>,
}

#[derive(Clone, Debug)]
pub(crate) struct Index {
    connections: Vec<Connection>,
    chunks: Vec<ChunkInfo>,
}

/// A topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Message type.
    pub msg_type: String,
    /// Number of messages.
    pub messages: u64,
}

/// What `vpr bag info` shows: topics, counts, time range, compression.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagInfo {
    /// File size in bytes.
    pub size_bytes: u64,
    /// Whether the bag has a readable index (else it was scanned).
    pub indexed: bool,
    /// Number of chunks.
    pub chunks: u64,
    /// Chunks per compression, in [`Compression`] order.
    pub compression: Vec<(Compression, u64)>,
    /// Number of messages, all topics.
    pub messages: u64,
    /// Earliest and latest message receipt time (ns); `None` for an empty bag.
    pub time_range_ns: Option<(u64, u64)>,
    /// Topics in name order.
    pub topics: Vec<TopicInfo>,
}

/// An open bag: its header and, when present, its index.
#[derive(Debug)]
pub struct Bag {
    path: PathBuf,
    len: u64,
    index: Option<Index>,
    warnings: Vec<String>,
}

/// Raw file access shared by the index reader, the scanner and the streams.
pub(crate) struct BagFile {
    path: PathBuf,
    r: BufReader<File>,
    len: u64,
}

impl BagFile {
    fn open(path: &Path) -> Result<BagFile> {
        let f = File::open(path).map_err(|e| Error::io(path, e))?;
        let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
        Ok(BagFile {
            path: path.to_path_buf(),
            r: BufReader::with_capacity(1 << 16, f),
            len,
        })
    }

    fn err(&self, msg: impl Into<String>) -> Error {
        Error::format(&self.path, msg)
    }

    fn record(&mut self, pos: u64) -> std::result::Result<FileRecord, ReadError> {
        file_record(&mut self.r, pos, self.len)
    }

    /// The record at `pos`, which must be of kind `op`, and its fields' bytes.
    fn expect(&mut self, pos: u64, op: Op) -> std::result::Result<FileRecord, ReadError> {
        let rec = self.record(pos)?;
        let got = Fields::parse(&rec.header)
            .and_then(|f| f.op())
            .map_err(|m| ReadError::Bad(format!("byte {pos}: {m}")))?;
        if got != op {
            return Err(ReadError::Bad(format!(
                "byte {pos}: expected a {op:?} record, found {got:?}"
            )));
        }
        Ok(rec)
    }

    fn data(&mut self, rec: &FileRecord, buf: &mut Vec<u8>) -> std::result::Result<(), ReadError> {
        read_data(&mut self.r, rec, buf)
    }

    /// Reads the chunk record `rec` and decompresses it into `out`, using
    /// `scratch` for the compressed bytes.
    fn chunk(
        &mut self,
        rec: &FileRecord,
        scratch: &mut Vec<u8>,
        out: &mut Vec<u8>,
    ) -> std::result::Result<Compression, ReadError> {
        let bad = |m: String| ReadError::Bad(format!("chunk at byte {}: {m}", rec.pos));
        let f = Fields::parse(&rec.header).map_err(bad)?;
        let compression = f
            .string("compression")
            .and_then(|c| Compression::from_name(&c))
            .map_err(bad)?;
        let size = f.u32("size").map_err(bad)?;
        if size > record::MAX_CHUNK_SIZE {
            return Err(bad(format!("uncompressed size {size} is absurd")));
        }
        if compression == Compression::None {
            self.data(rec, out)?;
            if out.len() != size as usize {
                return Err(bad(format!("{} bytes, its header says {size}", out.len())));
            }
        } else {
            self.data(rec, scratch)?;
            chunk::decompress(compression, scratch, size, out).map_err(bad)?;
        }
        Ok(compression)
    }
}

/// Parses a connection record (header and data) into a [`Connection`].
fn parse_connection(header: &[u8], data: &[u8]) -> std::result::Result<Connection, String> {
    let h = Fields::parse(header)?;
    let d = Fields::parse(data)?;
    Ok(Connection {
        id: h.u32("conn")?,
        topic: h.string("topic")?,
        msg_type: d.string("type")?,
    })
}

impl Bag {
    /// Opens a bag: checks the magic, reads the bag header and the index.
    /// A missing or unreadable index is not an error: the bag will be read
    /// by sequential scan, and [`Bag::warnings`] says why.
    pub fn open(path: impl AsRef<Path>) -> Result<Bag> {
        let mut f = BagFile::open(path.as_ref())?;
        let mut magic = Vec::with_capacity(16);
        (&mut f.r)
            .take(16)
            .read_to_end(&mut magic)
            .map_err(|e| Error::io(&f.path, e))?;
        if !magic.starts_with(MAGIC) {
            let line = magic.split(|&b| b == b'\n').next().unwrap_or(&[]);
            let line = String::from_utf8_lossy(line);
            return Err(
                match line
                    .strip_prefix("#ROSRECORD V")
                    .or(line.strip_prefix("#ROSBAG V"))
                {
                    Some(v) => f.err(format!("ROS bag format {v} is not supported (only 2.0)")),
                    None => f.err("not a ROS bag (no '#ROSBAG V2.0' magic)"),
                },
            );
        }
        let rec = f
            .expect(BAG_HEADER_POS, Op::BagHeader)
            .map_err(|e| f.err(format!("bag header: {}", e.message())))?;
        let h = Fields::parse(&rec.header).map_err(|m| f.err(format!("bag header: {m}")))?;
        let index_pos = h
            .u64("index_pos")
            .map_err(|m| f.err(format!("bag header: {m}")))?;
        let conn_count = h
            .u32("conn_count")
            .map_err(|m| f.err(format!("bag header: {m}")))?;
        let chunk_count = h
            .u32("chunk_count")
            .map_err(|m| f.err(format!("bag header: {m}")))?;
        let mut warnings = Vec::new();
        let index = if index_pos == 0 {
            warnings.push(format!(
                "{}: no index (the recording was not closed); reading by sequential scan",
                f.path.display()
            ));
            None
        } else if index_pos >= f.len || index_pos < rec.end() {
            warnings.push(format!(
                "{}: index position {index_pos} is outside the file ({} bytes): truncated; reading by sequential scan",
                f.path.display(),
                f.len
            ));
            None
        } else {
            match read_index(&mut f, index_pos, conn_count, chunk_count) {
                Ok(index) => Some(index),
                Err(e) => {
                    warnings.push(format!(
                        "{}: index unreadable ({}); reading by sequential scan",
                        f.path.display(),
                        e.message()
                    ));
                    None
                }
            }
        };
        Ok(Bag {
            path: f.path,
            len: f.len,
            index,
            warnings,
        })
    }

    /// The bag's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the bag has a readable index.
    pub fn indexed(&self) -> bool {
        self.index.is_some()
    }

    /// What opening the bag found wrong but could work around.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Topics, counts, time range and compression. From the index when there
    /// is one (reading only chunk headers); otherwise by a full scan, whose
    /// truncation warning, if any, is returned with the partial counts.
    pub fn info(&self) -> Result<BagInfo> {
        self.info_with_warnings().map(|(info, _)| info)
    }

    /// [`Bag::info`] and the warnings of the scan it may have needed.
    pub fn info_with_warnings(&self) -> Result<(BagInfo, Vec<String>)> {
        let mut f = BagFile::open(&self.path)?;
        let mut compression: BTreeMap<Compression, u64> = BTreeMap::new();
        let mut per_conn: BTreeMap<u32, u64> = BTreeMap::new();
        let mut range: Option<(u64, u64)> = None;
        let mut widen = |t0: u64, t1: u64| {
            range = Some(range.map_or((t0, t1), |(a, b)| (a.min(t0), b.max(t1))));
        };
        let (connections, chunks, warnings) = match &self.index {
            Some(index) => {
                for c in &index.chunks {
                    let rec = f.expect(c.pos, Op::Chunk).map_err(|e| f.err(e.message()))?;
                    let fields = Fields::parse(&rec.header).map_err(|m| f.err(m))?;
                    let comp = fields
                        .string("compression")
                        .and_then(|n| Compression::from_name(&n))
                        .map_err(|m| f.err(format!("chunk at byte {}: {m}", c.pos)))?;
                    *compression.entry(comp).or_default() += 1;
                    for &(conn, n) in &c.counts {
                        *per_conn.entry(conn).or_default() += n as u64;
                    }
                    if c.counts.iter().any(|&(_, n)| n > 0) {
                        widen(c.start_ns, c.end_ns);
                    }
                }
                (
                    index.connections.clone(),
                    index.chunks.len() as u64,
                    Vec::new(),
                )
            }
            None => {
                let mut scan = frames::Scanner::new(f, &self.path);
                let mut chunks = 0;
                while let Some(chunk) = scan.next_chunk()? {
                    chunks += 1;
                    *compression.entry(chunk.compression).or_default() += 1;
                    for &(conn, time, _) in &chunk.messages {
                        *per_conn.entry(conn).or_default() += 1;
                        widen(time, time);
                    }
                }
                (scan.connections().to_vec(), chunks, scan.take_warnings())
            }
        };
        let mut topics: BTreeMap<(String, String), u64> = BTreeMap::new();
        for c in &connections {
            *topics
                .entry((c.topic.clone(), c.msg_type.clone()))
                .or_default() += per_conn.get(&c.id).copied().unwrap_or(0);
        }
        let topics: Vec<TopicInfo> = topics
            .into_iter()
            .map(|((topic, msg_type), messages)| TopicInfo {
                topic,
                msg_type,
                messages,
            })
            .collect();
        let info = BagInfo {
            size_bytes: self.len,
            indexed: self.index.is_some(),
            chunks,
            compression: compression.into_iter().collect(),
            messages: per_conn.values().sum(),
            time_range_ns: range,
            topics,
        };
        Ok((info, warnings))
    }

    /// Streams the frames of an image topic as gray images, one chunk in
    /// memory at a time. An unknown topic is an error listing the image
    /// topics; so is a topic that is not `sensor_msgs/Image` or
    /// `sensor_msgs/CompressedImage`. (Without an index, the topics are only
    /// known once scanned: the unknown-topic error then ends the stream.)
    pub fn frames(&self, topic: &str, options: &FrameOptions) -> Result<Frames> {
        let f = BagFile::open(&self.path)?;
        if f.len != self.len {
            return Err(f.err("the bag changed size since it was opened"));
        }
        Frames::new(f, self.index.as_ref(), topic, options)
    }
}

/// Connections at `index_pos`, then chunk infos.
fn read_index(
    f: &mut BagFile,
    index_pos: u64,
    conn_count: u32,
    chunk_count: u32,
) -> std::result::Result<Index, ReadError> {
    let mut pos = index_pos;
    let mut data = Vec::new();
    let mut connections = Vec::new();
    for _ in 0..conn_count {
        let rec = f.expect(pos, Op::Connection)?;
        f.data(&rec, &mut data)?;
        let c = parse_connection(&rec.header, &data)
            .map_err(|m| ReadError::Bad(format!("connection at byte {pos}: {m}")))?;
        connections.push(c);
        pos = rec.end();
    }
    let mut chunks = Vec::new();
    for _ in 0..chunk_count {
        let rec = f.expect(pos, Op::ChunkInfo)?;
        f.data(&rec, &mut data)?;
        let bad = |m: String| ReadError::Bad(format!("chunk info at byte {pos}: {m}"));
        let h = Fields::parse(&rec.header).map_err(bad)?;
        let ver = h.u32("ver").map_err(bad)?;
        if ver != 1 {
            return Err(bad(format!("version {ver}, expected 1")));
        }
        let chunk_pos = h.u64("chunk_pos").map_err(bad)?;
        let count = h.u32("count").map_err(bad)? as usize;
        if data.len() != count.saturating_mul(8) {
            return Err(bad(format!(
                "{} data bytes for {count} connections",
                data.len()
            )));
        }
        chunks.push(ChunkInfo {
            pos: chunk_pos,
            start_ns: h.time("start_time").map_err(bad)?,
            end_ns: h.time("end_time").map_err(bad)?,
            counts: data
                .chunks_exact(8)
                .map(|e| {
                    (
                        record::le_u32(e).unwrap_or(0),
                        record::le_u32(&e[4..]).unwrap_or(0),
                    )
                })
                .collect(),
        });
        pos = rec.end();
    }
    chunks.sort_by_key(|c| (c.start_ns, c.pos));
    Ok(Index {
        connections,
        chunks,
    })
}

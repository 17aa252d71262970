//! The frame stream: chunk by chunk, through the index or by sequential scan.

use super::message::{self, ImageType};
use super::record::{slice_record, Fields, Op, ReadError};
use super::{parse_connection, BagFile, ChunkInfo, Compression, Connection, Index, BAG_HEADER_POS};
use crate::error::{Error, Result};
use crate::image::{GrayImage, Loader};
use std::path::{Path, PathBuf};

/// Which messages of a topic become frames.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameOptions {
    /// Keep every `every`-th message (1 keeps all; ≥ 1, default 1).
    pub every: usize,
    /// Skip messages received before this many seconds after the bag's
    /// first message (`None`: from the start).
    pub start_sec: Option<f64>,
    /// Skip messages received after this many seconds after the bag's first
    /// message (`None`: to the end).
    pub end_sec: Option<f64>,
    /// How compressed frames are decoded (the pixel limit); raw frames,
    /// whose pixels are already in memory, are bounded by their message.
    pub loader: Loader,
}

impl Default for FrameOptions {
    fn default() -> Self {
        FrameOptions {
            every: 1,
            start_sec: None,
            end_sec: None,
            loader: Loader::default(),
        }
    }
}

/// One delivered frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// 0, 1, 2, … in delivery order.
    pub index: usize,
    /// Receipt time recorded in the bag (ns since the epoch).
    pub time_ns: u64,
    /// The message's `header.stamp` (ns since the epoch): the capture time.
    pub stamp_ns: u64,
    /// The frame in gray.
    pub image: GrayImage,
}

/// Where a selected message is: its chunk, its offset in the decompressed
/// chunk, its receipt time and message type.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Location {
    pub(crate) chunk_pos: u64,
    pub(crate) offset: usize,
    pub(crate) time_ns: u64,
    pub(crate) kind: ImageType,
}

/// A chunk found by the scanner: (conn, time, offset) of its messages.
pub(crate) struct ScannedChunk {
    pub(crate) pos: u64,
    pub(crate) compression: Compression,
    pub(crate) messages: Vec<(u32, u64, usize)>,
}

/// Sequential scan over the top-level records, one chunk at a time.
pub(crate) struct Scanner {
    f: BagFile,
    pos: u64,
    chunks: usize,
    connections: Vec<Connection>,
    scratch: Vec<u8>,
    buf: Vec<u8>,
    warnings: Vec<String>,
    truncated: bool,
    done: bool,
}

impl Scanner {
    pub(crate) fn new(f: BagFile, _path: &Path) -> Scanner {
        Scanner {
            f,
            pos: 0,
            chunks: 0,
            connections: Vec::new(),
            scratch: Vec::new(),
            buf: Vec::new(),
            warnings: Vec::new(),
            truncated: false,
            done: false,
        }
    }

    pub(crate) fn connections(&self) -> &[Connection] {
        &self.connections
    }

    pub(crate) fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn add_connection(&mut self, c: Connection) {
        if !self.connections.iter().any(|k| k.id == c.id) {
            self.connections.push(c);
        }
    }

    /// The next chunk (decompressed into the scanner's buffer), or `None`
    /// at the end of the file or at a truncation (then with a warning).
    pub(crate) fn next_chunk(&mut self) -> Result<Option<ScannedChunk>> {
        if self.done {
            return Ok(None);
        }
        if self.pos == 0 {
            let rec = self
                .f
                .expect(BAG_HEADER_POS, Op::BagHeader)
                .map_err(|e| self.f.err(e.message()))?;
            self.pos = rec.end();
        }
        let mut data = Vec::new();
        while self.pos < self.f.len {
            let pos = self.pos;
            let rec = match self.f.record(pos) {
                Ok(r) => r,
                Err(ReadError::Truncated(m)) => {
                    self.warnings.push(format!(
                        "{}: truncated: {m}; the {} intact chunks before byte {pos} were read",
                        self.f.path.display(),
                        self.chunks
                    ));
                    self.truncated = true;
                    self.done = true;
                    return Ok(None);
                }
                Err(ReadError::Bad(m)) => return Err(self.f.err(m)),
            };
            self.pos = rec.end();
            let op = Fields::parse(&rec.header)
                .and_then(|f| f.op())
                .map_err(|m| self.f.err(format!("byte {pos}: {m}")))?;
            match op {
                Op::Chunk => {
                    let compression = self
                        .f
                        .chunk(&rec, &mut self.scratch, &mut self.buf)
                        .map_err(|e| self.f.err(e.message()))?;
                    self.chunks += 1;
                    let (conns, messages) = scan_chunk(&self.buf)
                        .map_err(|m| self.f.err(format!("chunk at byte {pos}: {m}")))?;
                    for c in conns {
                        self.add_connection(c);
                    }
                    return Ok(Some(ScannedChunk {
                        pos,
                        compression,
                        messages,
                    }));
                }
                Op::Connection => {
                    self.f
                        .data(&rec, &mut data)
                        .map_err(|e| self.f.err(e.message()))?;
                    let c = parse_connection(&rec.header, &data)
                        .map_err(|m| self.f.err(format!("connection at byte {pos}: {m}")))?;
                    self.add_connection(c);
                }
                _ => {}
            }
        }
        self.done = true;
        Ok(None)
    }
}

/// The connections and the (conn, time, offset) of the messages of a
/// decompressed chunk, in record order.
#[allow(clippy::type_complexity)]
fn scan_chunk(
    buf: &[u8],
) -> std::result::Result<(Vec<Connection>, Vec<(u32, u64, usize)>), String> {
    let (mut conns, mut msgs, mut pos) = (Vec::new(), Vec::new(), 0);
    while pos < buf.len() {
        let rec = slice_record(buf, pos).map_err(|m| format!("offset {pos}: {m}"))?;
        let f = Fields::parse(rec.header).map_err(|m| format!("offset {pos}: {m}"))?;
        match f.op().map_err(|m| format!("offset {pos}: {m}"))? {
            Op::Connection => conns.push(parse_connection(rec.header, rec.data)?),
            Op::MessageData => msgs.push((f.u32("conn")?, f.time("time")?, pos)),
            _ => {}
        }
        pos = rec.end;
    }
    Ok((conns, msgs))
}

/// The message record at `offset` of a chunk (connection records there are
/// skipped, as `rosbag` may point an index entry at one): conn and bytes.
pub(crate) fn message_at(
    buf: &[u8],
    mut offset: usize,
) -> std::result::Result<(u32, &[u8]), String> {
    loop {
        let rec = slice_record(buf, offset).map_err(|m| format!("offset {offset}: {m}"))?;
        let f = Fields::parse(rec.header).map_err(|m| format!("offset {offset}: {m}"))?;
        match f.op()? {
            Op::Connection => offset = rec.end,
            Op::MessageData => return Ok((f.u32("conn")?, rec.data)),
            op => return Err(format!("offset {offset}: a {op:?} record, not a message")),
        }
    }
}

enum Mode {
    Indexed {
        f: BagFile,
        chunks: Vec<ChunkInfo>,
        next: usize,
        scratch: Vec<u8>,
    },
    Scan(Box<Scanner>),
}

/// The frames of one image topic, in time order, one chunk in memory at a
/// time (see the [module docs](super)). Ends at the first error.
pub struct Frames {
    path: PathBuf,
    topic: String,
    mode: Mode,
    buf: Vec<u8>,
    /// Selected connections and their image type.
    conns: Vec<(u32, ImageType)>,
    /// Messages of the current chunk: (time, offset, conn).
    entries: Vec<(u64, usize, u32)>,
    cursor: usize,
    chunk_pos: u64,
    every: usize,
    start_sec: Option<f64>,
    end_sec: Option<f64>,
    loader: Loader,
    base_ns: Option<u64>,
    in_window: u64,
    delivered: usize,
    warnings: Vec<String>,
    truncated: bool,
    done: bool,
}

/// The image topics among `conns`, for the unknown-topic message.
fn image_topics(conns: &[Connection]) -> String {
    let mut t: Vec<&str> = conns
        .iter()
        .filter(|c| ImageType::of(&c.msg_type).is_some())
        .map(|c| c.topic.as_str())
        .collect();
    t.sort_unstable();
    t.dedup();
    if t.is_empty() {
        "none".into()
    } else {
        t.join(", ")
    }
}

fn select(conns: &[Connection], topic: &str) -> std::result::Result<Vec<(u32, ImageType)>, String> {
    conns
        .iter()
        .filter(|c| c.topic == topic)
        .map(|c| {
            ImageType::of(&c.msg_type).map(|k| (c.id, k)).ok_or_else(|| {
                format!(
                    "topic {topic} carries {}, not sensor_msgs/Image or sensor_msgs/CompressedImage",
                    c.msg_type
                )
            })
        })
        .collect()
}

impl Frames {
    pub(crate) fn new(
        f: BagFile,
        index: Option<&Index>,
        topic: &str,
        options: &FrameOptions,
    ) -> Result<Frames> {
        if options.every == 0 {
            return Err(Error::invalid("every must be at least 1"));
        }
        for (name, v) in [("start", options.start_sec), ("end", options.end_sec)] {
            if v.is_some_and(|s| !(s.is_finite() && s >= 0.0)) {
                return Err(Error::invalid(format!(
                    "{name} must be a non-negative number of seconds"
                )));
            }
        }
        let path = f.path.clone();
        let (mode, conns, base_ns) = match index {
            Some(index) => {
                let conns =
                    select(&index.connections, topic).map_err(|m| Error::format(&path, m))?;
                if conns.is_empty() {
                    return Err(Error::format(
                        &path,
                        format!(
                            "no topic {topic}; image topics: {}",
                            image_topics(&index.connections)
                        ),
                    ));
                }
                let base = index
                    .chunks
                    .iter()
                    .filter(|c| c.counts.iter().any(|&(_, n)| n > 0))
                    .map(|c| c.start_ns)
                    .min();
                let chunks = index
                    .chunks
                    .iter()
                    .filter(|c| {
                        c.counts
                            .iter()
                            .any(|&(id, n)| n > 0 && conns.iter().any(|k| k.0 == id))
                    })
                    .cloned()
                    .collect();
                let mode = Mode::Indexed {
                    f,
                    chunks,
                    next: 0,
                    scratch: Vec::new(),
                };
                (mode, conns, base)
            }
            None => (
                Mode::Scan(Box::new(Scanner::new(f, &path))),
                Vec::new(),
                None,
            ),
        };
        Ok(Frames {
            path,
            topic: topic.to_string(),
            mode,
            buf: Vec::new(),
            conns,
            entries: Vec::new(),
            cursor: 0,
            chunk_pos: 0,
            every: options.every,
            start_sec: options.start_sec,
            end_sec: options.end_sec,
            loader: options.loader,
            base_ns,
            in_window: 0,
            delivered: 0,
            warnings: Vec::new(),
            truncated: false,
            done: false,
        })
    }

    /// What was recovered from (a truncation, an unreadable index entry).
    /// Complete once the stream has ended.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Whether the stream ended at a truncation of the file rather than at
    /// its end (known once the stream has ended).
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    fn bound(&self, sec: Option<f64>) -> Option<u64> {
        let base = self.base_ns?;
        sec.map(|s| base.saturating_add((s * 1e9) as u64))
    }

    /// Loads the next chunk holding the topic; `false` at the end.
    fn next_chunk(&mut self) -> Result<bool> {
        self.entries.clear();
        self.cursor = 0;
        let (start, end) = (self.bound(self.start_sec), self.bound(self.end_sec));
        match &mut self.mode {
            Mode::Indexed {
                f,
                chunks,
                next,
                scratch,
            } => {
                while *next < chunks.len() {
                    let c = &chunks[*next];
                    *next += 1;
                    if end.is_some_and(|e| c.start_ns > e) {
                        return Ok(false);
                    }
                    if start.is_some_and(|s| c.end_ns < s) {
                        continue;
                    }
                    let rec = match f.expect(c.pos, Op::Chunk) {
                        Ok(r) => r,
                        Err(ReadError::Truncated(m)) => {
                            self.warnings
                                .push(format!("{}: truncated: {m}", f.path.display()));
                            self.truncated = true;
                            return Ok(false);
                        }
                        Err(ReadError::Bad(m)) => return Err(f.err(m)),
                    };
                    f.chunk(&rec, scratch, &mut self.buf)
                        .map_err(|e| f.err(e.message()))?;
                    let wanted = |id: u32| self.conns.iter().any(|k| k.0 == id);
                    match read_index_data(f, rec.end(), c.counts.len(), scratch) {
                        Ok(entries) => self
                            .entries
                            .extend(entries.into_iter().filter(|e| wanted(e.2))),
                        Err(m) => {
                            self.warnings.push(format!(
                                "{}: index data after the chunk at byte {}: {m}; chunk scanned instead",
                                f.path.display(),
                                c.pos
                            ));
                            let (_, msgs) = scan_chunk(&self.buf)
                                .map_err(|m| f.err(format!("chunk at byte {}: {m}", c.pos)))?;
                            self.entries.extend(
                                msgs.into_iter()
                                    .filter(|m| wanted(m.0))
                                    .map(|(c, t, o)| (t, o, c)),
                            );
                        }
                    }
                    self.chunk_pos = c.pos;
                    self.entries.sort_unstable_by_key(|e| (e.0, e.1));
                    return Ok(true);
                }
                Ok(false)
            }
            Mode::Scan(scan) => {
                let Some(chunk) = scan.next_chunk()? else {
                    self.warnings.extend(scan.take_warnings());
                    self.truncated |= scan.truncated;
                    return Ok(false);
                };
                std::mem::swap(&mut self.buf, &mut scan.buf);
                self.conns = select(scan.connections(), &self.topic)
                    .map_err(|m| Error::format(&self.path, m))?;
                if self.base_ns.is_none() {
                    self.base_ns = chunk.messages.iter().map(|m| m.1).min();
                }
                let conns = &self.conns;
                self.entries.extend(
                    chunk
                        .messages
                        .into_iter()
                        .filter(|m| conns.iter().any(|k| k.0 == m.0))
                        .map(|(c, t, o)| (t, o, c)),
                );
                self.chunk_pos = chunk.pos;
                self.entries.sort_unstable_by_key(|e| (e.0, e.1));
                Ok(true)
            }
        }
    }

    /// The next selected message: its location (its chunk is in `self.buf`).
    pub(crate) fn next_location(&mut self) -> Result<Option<Location>> {
        loop {
            if self.cursor < self.entries.len() {
                let (time, offset, conn) = self.entries[self.cursor];
                self.cursor += 1;
                if self.bound(self.start_sec).is_some_and(|s| time < s)
                    || self.bound(self.end_sec).is_some_and(|e| time > e)
                {
                    continue;
                }
                self.in_window += 1;
                if !(self.in_window - 1).is_multiple_of(self.every as u64) {
                    continue;
                }
                let kind = self.conns.iter().find(|k| k.0 == conn).map(|k| k.1);
                return Ok(kind.map(|kind| Location {
                    chunk_pos: self.chunk_pos,
                    offset,
                    time_ns: time,
                    kind,
                }));
            }
            if !self.next_chunk()? {
                if let Mode::Scan(scan) = &self.mode {
                    if self.conns.is_empty() {
                        // A topic missing from a truncated bag may be in
                        // its lost part: say so.
                        let cut = if self.truncated {
                            format!(" ({})", self.warnings.join("; "))
                        } else {
                            String::new()
                        };
                        return Err(Error::format(
                            &self.path,
                            format!(
                                "no topic {}; image topics: {}{cut}",
                                self.topic,
                                image_topics(scan.connections())
                            ),
                        ));
                    }
                }
                return Ok(None);
            }
        }
    }

    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let Some(loc) = self.next_location()? else {
            return Ok(None);
        };
        let (stamp_ns, image) =
            decode_at(&self.buf, loc, &self.loader).map_err(|m| Error::format(&self.path, m))?;
        let frame = Frame {
            index: self.delivered,
            time_ns: loc.time_ns,
            stamp_ns,
            image,
        };
        self.delivered += 1;
        Ok(Some(frame))
    }
}

/// Decodes the message at `loc` of the decompressed chunk `buf`.
pub(crate) fn decode_at(
    buf: &[u8],
    loc: Location,
    loader: &Loader,
) -> std::result::Result<(u64, GrayImage), String> {
    let at = || {
        format!(
            "message at byte {} of the chunk at byte {}",
            loc.offset, loc.chunk_pos
        )
    };
    let (_, msg) = message_at(buf, loc.offset).map_err(|m| format!("{}: {m}", at()))?;
    message::decode(loc.kind, msg, loader).map_err(|m| format!("{}: {m}", at()))
}

/// The index data records after a chunk (`count` of them at `pos`):
/// (time, offset, conn) of every message in the chunk.
fn read_index_data(
    f: &mut BagFile,
    mut pos: u64,
    count: usize,
    data: &mut Vec<u8>,
) -> std::result::Result<Vec<(u64, usize, u32)>, String> {
    let mut out = Vec::new();
    for _ in 0..count {
        let rec = f.expect(pos, Op::IndexData).map_err(|e| e.message())?;
        f.data(&rec, data).map_err(|e| e.message())?;
        let h = Fields::parse(&rec.header)?;
        let ver = h.u32("ver")?;
        if ver != 1 {
            return Err(format!("version {ver}, expected 1"));
        }
        let conn = h.u32("conn")?;
        let n = h.u32("count")? as usize;
        if data.len() != n.saturating_mul(12) {
            return Err(format!("{} bytes for {n} entries", data.len()));
        }
        out.extend(data.chunks_exact(12).map(|e| {
            (
                super::record::time_ns(e),
                super::record::le_u32(&e[8..]).unwrap_or(0) as usize,
                conn,
            )
        }));
        pos = rec.end();
    }
    Ok(out)
}

impl Iterator for Frames {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        if self.done {
            return None;
        }
        match self.next_frame() {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

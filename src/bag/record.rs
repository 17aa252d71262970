//! Record framing: `header_len, header, data_len, data`, the header's
//! `name=value` fields, and the typed records built from them.
//!
//! Every length read from the file is checked against what is left of the
//! file (or of the chunk) and against [`MAX_HEADER_LEN`] before anything is
//! allocated, so a corrupt or hostile length costs an error, not memory.

use std::io::{Read, Seek, SeekFrom};

/// Largest record header accepted (bytes). Real headers are tens of bytes;
/// connection headers are below 100 bytes (the message definition is in the
/// record's data, not its header).
pub const MAX_HEADER_LEN: u32 = 1 << 16;

/// Largest chunk accepted, compressed or not (bytes). `rosbag record`
/// closes a chunk at 768 KiB, `rosbags` at 1 MiB; a chunk larger than one
/// message can be this big only if a single message is.
pub const MAX_CHUNK_SIZE: u32 = 512 << 20;

/// Record kinds: the `op` header field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Op {
    /// 0x02: one serialized message (`conn`, `time`).
    MessageData,
    /// 0x03: the bag header (`index_pos`, `conn_count`, `chunk_count`).
    BagHeader,
    /// 0x04: the (time, offset) of each message of one connection in the preceding chunk.
    IndexData,
    /// 0x05: a block of connection and message records (`compression`, `size`).
    Chunk,
    /// 0x06: where a chunk is, its time span and per-connection counts.
    ChunkInfo,
    /// 0x07: a topic and its message type (`conn`, `topic`; data: a second header).
    Connection,
}

impl Op {
    fn from_byte(b: u8) -> Option<Op> {
        Some(match b {
            0x02 => Op::MessageData,
            0x03 => Op::BagHeader,
            0x04 => Op::IndexData,
            0x05 => Op::Chunk,
            0x06 => Op::ChunkInfo,
            0x07 => Op::Connection,
            _ => return None,
        })
    }
}

/// The fields of a record header: `field_len: u32`, then `name=value`
/// (`field_len` bytes), repeated. Values are binary (little-endian integers)
/// or text.
#[derive(Debug)]
pub(crate) struct Fields<'a> {
    fields: Vec<(&'a [u8], &'a [u8])>,
}

impl<'a> Fields<'a> {
    /// Splits a header into fields; `Err` says what is malformed.
    pub(crate) fn parse(mut raw: &'a [u8]) -> Result<Fields<'a>, String> {
        let mut fields = Vec::new();
        while !raw.is_empty() {
            let len = le_u32(raw).ok_or("header field length cut short")? as usize;
            let body = raw
                .get(4..4 + len)
                .ok_or_else(|| format!("header field of {len} bytes overruns its header"))?;
            let eq = body
                .iter()
                .position(|&b| b == b'=')
                .ok_or("header field without '='")?;
            fields.push((&body[..eq], &body[eq + 1..]));
            raw = &raw[4 + len..];
        }
        Ok(Fields { fields })
    }

    fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.fields
            .iter()
            .find(|(n, _)| *n == name.as_bytes())
            .map(|(_, v)| *v)
    }

    fn required(&self, name: &str, len: Option<usize>) -> Result<&'a [u8], String> {
        let v = self
            .get(name)
            .ok_or_else(|| format!("header has no '{name}' field"))?;
        match len {
            Some(n) if v.len() != n => Err(format!(
                "header field '{name}' has {} bytes, expected {n}",
                v.len()
            )),
            _ => Ok(v),
        }
    }

    /// The `op` field.
    pub(crate) fn op(&self) -> Result<Op, String> {
        let b = self.required("op", Some(1))?[0];
        Op::from_byte(b).ok_or_else(|| format!("unknown record op 0x{b:02x}"))
    }

    pub(crate) fn u32(&self, name: &str) -> Result<u32, String> {
        Ok(le_u32(self.required(name, Some(4))?).unwrap_or(0))
    }

    pub(crate) fn u64(&self, name: &str) -> Result<u64, String> {
        Ok(le_u64(self.required(name, Some(8))?).unwrap_or(0))
    }

    /// A `time` field (`sec: u32, nsec: u32`) in nanoseconds.
    pub(crate) fn time(&self, name: &str) -> Result<u64, String> {
        Ok(time_ns(self.required(name, Some(8))?))
    }

    pub(crate) fn string(&self, name: &str) -> Result<String, String> {
        let v = self.required(name, None)?;
        String::from_utf8(v.to_vec()).map_err(|_| format!("header field '{name}' is not UTF-8"))
    }
}

pub(crate) fn le_u32(b: &[u8]) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(..4)?.try_into().ok()?))
}

pub(crate) fn le_u64(b: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(..8)?.try_into().ok()?))
}

/// A ROS `time` (`sec: u32, nsec: u32`, 8 bytes) in nanoseconds since the epoch.
pub(crate) fn time_ns(b: &[u8]) -> u64 {
    let sec = le_u32(b).unwrap_or(0) as u64;
    let nsec = le_u32(&b[4.min(b.len())..]).unwrap_or(0) as u64;
    sec * 1_000_000_000 + nsec
}

/// One record of a byte slice (a decompressed chunk): header and data.
#[derive(Debug)]
pub(crate) struct SliceRecord<'a> {
    pub(crate) header: &'a [u8],
    pub(crate) data: &'a [u8],
    /// Offset just after the record.
    pub(crate) end: usize,
}

/// The record starting at `pos` of `buf`; `Err` says what is wrong.
pub(crate) fn slice_record(buf: &[u8], pos: usize) -> Result<SliceRecord<'_>, String> {
    let rest = buf.get(pos..).unwrap_or(&[]);
    let hlen = le_u32(rest).ok_or("record header length cut short")? as usize;
    if hlen > MAX_HEADER_LEN as usize {
        return Err(format!("record header length {hlen} is absurd"));
    }
    let header = rest
        .get(4..4 + hlen)
        .ok_or_else(|| format!("record header of {hlen} bytes overruns the chunk"))?;
    let dlen = le_u32(&rest[4 + hlen..]).ok_or("record data length cut short")?;
    // In u64: on 32-bit targets `8 + hlen + dlen` could wrap a usize.
    if 8 + hlen as u64 + dlen as u64 > rest.len() as u64 {
        return Err(format!("record data of {dlen} bytes overruns the chunk"));
    }
    let end = 8 + hlen + dlen as usize;
    Ok(SliceRecord {
        header,
        data: &rest[8 + hlen..end],
        end: pos + end,
    })
}

/// Why reading a top-level record failed.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// The file ends inside the record: truncation, not corruption.
    Truncated(String),
    /// The record is malformed, or the file could not be read.
    Bad(String),
}

impl ReadError {
    pub(crate) fn message(self) -> String {
        match self {
            ReadError::Truncated(m) | ReadError::Bad(m) => m,
        }
    }
}

/// A top-level record of the bag file: its header is read, its data is
/// still in the file (at `data_pos`, `data_len` bytes).
#[derive(Debug)]
pub(crate) struct FileRecord {
    pub(crate) pos: u64,
    pub(crate) header: Vec<u8>,
    pub(crate) data_pos: u64,
    pub(crate) data_len: u32,
}

impl FileRecord {
    pub(crate) fn end(&self) -> u64 {
        self.data_pos + self.data_len as u64
    }
}

/// Reads the header of the record at `pos` (the file is `len` bytes) and
/// leaves the reader at the start of its data.
pub(crate) fn file_record<R: Read + Seek>(
    r: &mut R,
    pos: u64,
    len: u64,
) -> Result<FileRecord, ReadError> {
    let io = |e: std::io::Error| ReadError::Bad(format!("byte {pos}: {e}"));
    let cut = |what: &str| {
        ReadError::Truncated(format!(
            "the file ends inside the {what} of the record at byte {pos}"
        ))
    };
    r.seek(SeekFrom::Start(pos)).map_err(io)?;
    if len.saturating_sub(pos) < 4 {
        return Err(cut("header length"));
    }
    let mut n = [0u8; 4];
    r.read_exact(&mut n).map_err(io)?;
    let hlen = u32::from_le_bytes(n);
    if hlen > MAX_HEADER_LEN {
        return Err(ReadError::Bad(format!(
            "byte {pos}: record header length {hlen} is absurd (limit {MAX_HEADER_LEN})"
        )));
    }
    if len - pos - 4 < hlen as u64 + 4 {
        return Err(cut("header"));
    }
    let mut header = vec![0u8; hlen as usize];
    r.read_exact(&mut header).map_err(io)?;
    r.read_exact(&mut n).map_err(io)?;
    let data_len = u32::from_le_bytes(n);
    let data_pos = pos + 8 + hlen as u64;
    if data_len > MAX_CHUNK_SIZE {
        return Err(ReadError::Bad(format!(
            "byte {pos}: record data length {data_len} is absurd (limit {MAX_CHUNK_SIZE})"
        )));
    }
    if data_pos + data_len as u64 > len {
        return Err(cut("data"));
    }
    Ok(FileRecord {
        pos,
        header,
        data_pos,
        data_len,
    })
}

/// Reads `rec`'s data into `buf` (replacing its contents); the reader must
/// be at `rec.data_pos`.
pub(crate) fn read_data<R: Read>(
    r: &mut R,
    rec: &FileRecord,
    buf: &mut Vec<u8>,
) -> Result<(), ReadError> {
    // Resizing a reused buffer in place: `clear` then `resize` would write
    // the whole chunk with zeros before reading over it.
    let n = rec.data_len as usize;
    if buf.len() < n {
        buf.resize(n, 0);
    }
    buf.truncate(n);
    r.read_exact(buf)
        .map_err(|e| ReadError::Bad(format!("byte {}: {e}", rec.data_pos)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(name: &str, value: &[u8]) -> Vec<u8> {
        let mut f = ((name.len() + 1 + value.len()) as u32)
            .to_le_bytes()
            .to_vec();
        f.extend_from_slice(name.as_bytes());
        f.push(b'=');
        f.extend_from_slice(value);
        f
    }

    #[test]
    fn fields_parse_and_type_check() {
        let mut h = field("op", &[0x07]);
        h.extend(field("conn", &3u32.to_le_bytes()));
        h.extend(field("topic", b"/cam0/image_raw"));
        let f = Fields::parse(&h).unwrap();
        assert_eq!(f.op().unwrap(), Op::Connection);
        assert_eq!(f.u32("conn").unwrap(), 3);
        assert_eq!(f.string("topic").unwrap(), "/cam0/image_raw");
        assert!(f.u64("conn").unwrap_err().contains("expected 8"));
        assert!(f.u32("size").unwrap_err().contains("no 'size'"));
    }

    #[test]
    fn overrunning_field_is_an_error() {
        let mut h = field("op", &[0x02]);
        h[0] = 200;
        assert!(Fields::parse(&h).unwrap_err().contains("overruns"));
    }

    #[test]
    fn absurd_lengths_are_refused_before_allocation() {
        let buf = u32::MAX.to_le_bytes();
        assert!(slice_record(&buf, 0).unwrap_err().contains("absurd"));
        let mut c = std::io::Cursor::new(buf.to_vec());
        let e = file_record(&mut c, 0, 4).err().unwrap();
        assert!(matches!(e, ReadError::Bad(m) if m.contains("absurd")));
    }

    #[test]
    fn time_is_sec_then_nsec() {
        let mut b = 2u32.to_le_bytes().to_vec();
        b.extend(5u32.to_le_bytes());
        assert_eq!(time_ns(&b), 2_000_000_005);
    }
}

//! Mutations. Generic ones work on any bytes (bit flips, interesting
//! bytes, insertions, deletions, duplications, truncation, splicing);
//! structure-aware ones use what a target knows of its format: the offsets
//! and widths of its integer fields (set to extremes) and, for text
//! formats, a dictionary of tokens and the numbers in the text.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// An integer field of a seed file: where it is and how it is encoded.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// Byte offset in the file.
    pub offset: usize,
    /// Width in bytes: 1, 2, 4 or 8.
    pub width: usize,
    /// Big-endian (PNG, JPEG) rather than little-endian (map, bag).
    pub big_endian: bool,
}

/// A valid input and what is known of its structure.
#[derive(Clone, Debug, Default)]
pub struct Seed {
    /// The bytes.
    pub bytes: Vec<u8>,
    /// Its integer fields (may be empty).
    pub fields: Vec<Field>,
}

/// Values a length or count field is set to.
fn extreme(rng: &mut ChaCha8Rng, width: usize, old: u64, file_len: usize) -> u64 {
    let max = if width == 8 {
        u64::MAX
    } else {
        (1u64 << (8 * width)) - 1
    };
    let v = match rng.gen_range(0..12) {
        0 => 0,
        1 => 1,
        2 => max,
        3 => max - 1,
        4 => max >> 1,
        5 => (max >> 1) + 1,
        6 => old.wrapping_add(1),
        7 => old.wrapping_sub(1),
        8 => file_len as u64,
        9 => old.wrapping_mul(2),
        10 => 1 << rng.gen_range(0..8 * width as u32),
        _ => rng.gen::<u64>(),
    };
    v & max
}

fn write_field(bytes: &mut [u8], f: Field, v: u64) {
    let le = v.to_le_bytes();
    for i in 0..f.width {
        let b = if f.big_endian {
            le[f.width - 1 - i]
        } else {
            le[i]
        };
        if let Some(slot) = bytes.get_mut(f.offset + i) {
            *slot = b;
        }
    }
}

fn read_field(bytes: &[u8], f: Field) -> u64 {
    let mut v = 0u64;
    for i in 0..f.width {
        let b = *bytes.get(f.offset + i).unwrap_or(&0) as u64;
        v |= if f.big_endian {
            b << (8 * (f.width - 1 - i))
        } else {
            b << (8 * i)
        };
    }
    v
}

const INTERESTING: [u8; 10] = [0, 1, 0x7f, 0x80, 0xff, b'0', b'9', b'-', b'"', b'\n'];

/// Applies one generic or field mutation to `bytes`.
pub fn mutate_once(rng: &mut ChaCha8Rng, bytes: &mut Vec<u8>, fields: &[Field], dict: &[&[u8]]) {
    let len = bytes.len();
    let pos = |rng: &mut ChaCha8Rng, len: usize| if len == 0 { 0 } else { rng.gen_range(0..len) };
    match rng.gen_range(0..12) {
        0 | 1 if len > 0 => {
            let i = pos(rng, len);
            bytes[i] ^= 1 << rng.gen_range(0..8);
        }
        2 if len > 0 => {
            let i = pos(rng, len);
            bytes[i] = INTERESTING[rng.gen_range(0..INTERESTING.len())];
        }
        3 => {
            let i = pos(rng, len + 1);
            let n = 1 << rng.gen_range(0..5);
            let ins: Vec<u8> = (0..n).map(|_| rng.gen()).collect();
            bytes.splice(i..i, ins);
        }
        4 if len > 0 => {
            let i = pos(rng, len);
            let n = (1usize << rng.gen_range(0..8)).min(len - i);
            bytes.drain(i..i + n);
        }
        5 if len > 0 => {
            bytes.truncate(pos(rng, len));
        }
        6 if len > 0 => {
            let a = pos(rng, len);
            let n = (1usize << rng.gen_range(0..9)).min(len - a);
            let chunk = bytes[a..a + n].to_vec();
            let b = pos(rng, len + 1);
            bytes.splice(b..b, chunk);
        }
        7 | 8 if !fields.is_empty() => {
            let f = fields[rng.gen_range(0..fields.len())];
            if f.offset + f.width <= len {
                let old = read_field(bytes, f);
                write_field(bytes, f, extreme(rng, f.width, old, len));
            }
        }
        9 | 10 if !dict.is_empty() => {
            let token = dict[rng.gen_range(0..dict.len())];
            let i = pos(rng, len + 1);
            if rng.gen_bool(0.5) || i == len {
                bytes.splice(i..i, token.iter().copied());
            } else {
                let n = token.len().min(len - i);
                bytes.splice(i..i + n, token.iter().copied());
            }
        }
        11 => replace_number(rng, bytes),
        _ if len > 0 => {
            let i = pos(rng, len);
            bytes[i] = rng.gen();
        }
        _ => bytes.push(rng.gen()),
    }
}

/// Replaces one run of ASCII digits by an extreme number (text formats).
fn replace_number(rng: &mut ChaCha8Rng, bytes: &mut Vec<u8>) {
    let starts: Vec<usize> = (0..bytes.len())
        .filter(|&i| bytes[i].is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_digit()))
        .collect();
    if starts.is_empty() {
        return;
    }
    let s = starts[rng.gen_range(0..starts.len())];
    let e = (s..bytes.len())
        .find(|&i| !bytes[i].is_ascii_digit())
        .unwrap_or(bytes.len());
    const NUMBERS: [&str; 14] = [
        "0",
        "1",
        "-1",
        "4294967295",
        "4294967296",
        "18446744073709551615",
        "18446744073709551616",
        "9223372036854775807",
        "99999999999999999999999999999999",
        "1e308",
        "1e999",
        "-0",
        "0.5",
        "NaN",
    ];
    let n = NUMBERS[rng.gen_range(0..NUMBERS.len())];
    bytes.splice(s..e, n.bytes());
}

/// A prefix of `a` followed by a suffix of `b`, cut at random points.
pub fn splice(rng: &mut ChaCha8Rng, a: &[u8], b: &[u8]) -> Vec<u8> {
    let i = rng.gen_range(0..=a.len());
    let j = rng.gen_range(0..=b.len());
    let mut out = a[..i].to_vec();
    out.extend_from_slice(&b[j..]);
    out
}

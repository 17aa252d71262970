//! A minimal ROS bag (format 2.0) writer, shared by the bag tests and the
//! fuzz harness's seeds: one chunk of mono8 or PNG frames on
//! `/cam0/image_raw`, stored uncompressed or bz2, its index data and, when
//! `indexed`, the connection and chunk info index. The reader's fixtures
//! come from rosbags, an independent writer; this one only makes frames
//! large enough to carry features, and variants the fixtures lack.

use std::io::Write;
use vpr::image::GrayImage;

fn field(name: &str, value: &[u8]) -> Vec<u8> {
    let mut f = ((name.len() + 1 + value.len()) as u32)
        .to_le_bytes()
        .to_vec();
    f.extend_from_slice(name.as_bytes());
    f.push(b'=');
    f.extend_from_slice(value);
    f
}

fn record(header: &[Vec<u8>], data: &[u8]) -> Vec<u8> {
    let h = header.concat();
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend_from_slice(data);
    r
}

fn time(ns: u64) -> Vec<u8> {
    let mut t = ((ns / 1_000_000_000) as u32).to_le_bytes().to_vec();
    t.extend(((ns % 1_000_000_000) as u32).to_le_bytes());
    t
}

fn image(seq: u32, ns: u64, img: &GrayImage, png: bool) -> Vec<u8> {
    let mut m = seq.to_le_bytes().to_vec();
    m.extend(time(ns));
    m.extend(0u32.to_le_bytes());
    if png {
        let mut enc = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut enc),
            img.data(),
            img.width() as u32,
            img.height() as u32,
            image::ExtendedColorType::L8,
        )
        .expect("PNG of a gray image");
        m.extend(3u32.to_le_bytes());
        m.extend(b"png");
        m.extend((enc.len() as u32).to_le_bytes());
        m.extend(enc);
        return m;
    }
    m.extend((img.height() as u32).to_le_bytes());
    m.extend((img.width() as u32).to_le_bytes());
    m.extend(5u32.to_le_bytes());
    m.extend(b"mono8");
    m.push(0);
    m.extend((img.width() as u32).to_le_bytes());
    m.extend((img.data().len() as u32).to_le_bytes());
    m.extend_from_slice(img.data());
    m
}

fn bag_header(index_pos: u64, conns: u32, chunks: u32) -> Vec<u8> {
    let fields = [
        field("op", &[3]),
        field("index_pos", &index_pos.to_le_bytes()),
        field("conn_count", &conns.to_le_bytes()),
        field("chunk_count", &chunks.to_le_bytes()),
    ];
    let pad = 4096 - 8 - fields.iter().map(Vec::len).sum::<usize>();
    record(&fields, &vec![b' '; pad])
}

/// The bag's bytes: `frames` 50 ms apart.
pub fn bag(frames: &[GrayImage], compression: &str, indexed: bool, png: bool) -> Vec<u8> {
    let topic = b"/cam0/image_raw";
    let conn = [
        field("op", &[7]),
        field("conn", &0u32.to_le_bytes()),
        field("topic", topic),
    ];
    let kind: &[u8] = if png {
        b"sensor_msgs/CompressedImage"
    } else {
        b"sensor_msgs/Image"
    };
    let conn_data = [
        field("topic", topic),
        field("type", kind),
        field("md5sum", b"060021388200f6f0f447d0fcd9c64743"),
        field("message_definition", b""),
    ]
    .concat();
    let mut chunk = record(&conn, &conn_data);
    let mut entries = Vec::new();
    let t0 = 1_700_000_000_000_000_000u64;
    for (i, f) in frames.iter().enumerate() {
        let t = t0 + i as u64 * 50_000_000;
        entries.extend(time(t));
        entries.extend((chunk.len() as u32).to_le_bytes());
        let h = [
            field("op", &[2]),
            field("conn", &0u32.to_le_bytes()),
            field("time", &time(t)),
        ];
        chunk.extend(record(&h, &image(i as u32, t, f, png)));
    }
    let stored = if compression == "bz2" {
        let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
        enc.write_all(&chunk).expect("in memory");
        enc.finish().expect("in memory")
    } else {
        chunk.clone()
    };
    let mut bag = b"#ROSBAG V2.0\n".to_vec();
    bag.extend(bag_header(0, 1, 1));
    let chunk_pos = bag.len() as u64;
    let h = [
        field("op", &[5]),
        field("compression", compression.as_bytes()),
        field("size", &(chunk.len() as u32).to_le_bytes()),
    ];
    bag.extend(record(&h, &stored));
    let n = frames.len() as u32;
    let h = [
        field("op", &[4]),
        field("ver", &1u32.to_le_bytes()),
        field("conn", &0u32.to_le_bytes()),
        field("count", &n.to_le_bytes()),
    ];
    bag.extend(record(&h, &entries));
    if !indexed {
        return bag;
    }
    let index_pos = bag.len() as u64;
    bag.extend(record(&conn, &conn_data));
    let end = t0 + (n.max(1) as u64 - 1) * 50_000_000;
    let h = [
        field("op", &[6]),
        field("ver", &1u32.to_le_bytes()),
        field("chunk_pos", &chunk_pos.to_le_bytes()),
        field("start_time", &time(t0)),
        field("end_time", &time(end)),
        field("count", &1u32.to_le_bytes()),
    ];
    let counts = [0u32.to_le_bytes(), n.to_le_bytes()].concat();
    bag.extend(record(&h, &counts));
    let header = bag_header(index_pos, 1, 1);
    bag[13..13 + header.len()].copy_from_slice(&header);
    bag
}

//! CRC-32s of OpenCV 4.10's own intermediate images, shared by the stage
//! tests that compare them (`tests/sift_stages.rs`) and the test that
//! `vpr stages` pictures those very buffers (`tests/stages.rs`). How they
//! were computed: the module doc of `tests/sift_stages.rs`.
#![allow(dead_code)]

/// SIFT on `box.png`: the six Gaussian images of octave 0 (the doubled,
/// blurred base image first).
pub const SIFT_BOX_OCTAVE0: [u32; 6] = [
    0x11ecbc67, 0x6220d73b, 0xf1edcbca, 0x8c5a4327, 0xf1c4e3dd, 0xc39b24e3,
];

/// SIFT on `box.png`: the first image of octave 1 (the `INTER_NEAREST`
/// halving of octave 0's image 3).
pub const SIFT_BOX_OCTAVE1_FIRST: u32 = 0xc6b6_7341;

/// The CRC-32 of a float buffer's little-endian bytes (as `zlib.crc32` of
/// numpy's `tobytes()`).
pub fn crc_f32(data: &[f32]) -> u32 {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    crc32fast::hash(&bytes)
}

//! The verification part of a map: each reference's strongest keypoints and
//! their descriptors, kept for geometric verification ([`crate::geometry`],
//! [`crate::localise`]).
//!
//! # What is kept
//! At most `cap` keypoints per reference (`vpr map --verify-keypoints N`),
//! the ones of highest detector response (ties: the detector's order, a
//! stable sort), in decreasing response; for each, its position `(x, y)` in
//! pixels (`f32`) and its descriptor row. The cap bounds the part: for ORB
//! (32 bytes) a keypoint costs 40 bytes, for SIFT (128 floats) 520.
//!
//! # File layout (format 6 on; after the search)
//! `u64` tag: 0 = no verification data, 1 = present; then the cap, the
//! descriptor kind (`u64` 0 binary, 1 float), the row width, the number of
//! keypoints of each reference, the positions (`f32`, 2 a keypoint) and the
//! descriptors (`u8` or `f32` rows), reference by reference. Files of
//! format ≤ 5 have no such part. The part is inside the payload, so the
//! file's CRC-32 covers it; every count is checked against what is left of
//! the payload before anything is allocated from it (the container's
//! `Reader`), so a hostile file cannot make us allocate more than its size.

use super::file::{Reader, Writer};
use crate::error::{Error, Result};
use crate::features::{Descriptors, Features};
use crate::geometry::DescriptorView;

/// First file format with the verification part.
pub(super) const FIRST_FILE_VERSION: u32 = 6;
/// Default cap of keypoints kept per reference (`--verify-keypoints`).
pub const DEFAULT_VERIFY_KEYPOINTS: usize = 200;

/// Widest descriptor row accepted from a file (SIFT has 128 values; this
/// bounds `count × cols` products on 32-bit targets).
const MAX_COLS: usize = 4096;

#[derive(Clone, Debug, PartialEq)]
enum Rows {
    Binary(Vec<u8>),
    Float(Vec<f32>),
}

/// Each reference's strongest keypoints and their descriptors.
#[derive(Clone, Debug, PartialEq)]
pub struct VerificationData {
    cap: usize,
    cols: usize,
    /// `offsets[i]..offsets[i + 1]`: the keypoints of reference `i`.
    offsets: Vec<usize>,
    points: Vec<[f32; 2]>,
    rows: Rows,
}

/// The at most `cap` keypoints of highest response of `f`: their positions
/// and descriptor rows (see the module docs).
pub(crate) fn strongest(f: &Features, cap: usize) -> (Vec<[f32; 2]>, Descriptors) {
    let n = f.descriptors.rows().min(f.keypoints.len());
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| f.keypoints[b].response.total_cmp(&f.keypoints[a].response));
    order.truncate(cap);
    let points = order
        .iter()
        .map(|&i| [f.keypoints[i].x, f.keypoints[i].y])
        .collect();
    let descriptors = match &f.descriptors {
        Descriptors::Binary { cols, data } => Descriptors::Binary {
            cols: *cols,
            data: order
                .iter()
                .flat_map(|&i| &data[i * cols..(i + 1) * cols])
                .copied()
                .collect(),
        },
        Descriptors::Float { cols, data } => Descriptors::Float {
            cols: *cols,
            data: order
                .iter()
                .flat_map(|&i| &data[i * cols..(i + 1) * cols])
                .copied()
                .collect(),
        },
    };
    (points, descriptors)
}

impl VerificationData {
    /// Empty data for references described like `like`, keeping at most
    /// `cap` keypoints each.
    pub(crate) fn new(cap: usize, like: &Descriptors) -> VerificationData {
        let (cols, rows) = match like {
            Descriptors::Binary { cols, .. } => (*cols, Rows::Binary(Vec::new())),
            Descriptors::Float { cols, .. } => (*cols, Rows::Float(Vec::new())),
        };
        VerificationData {
            cap,
            cols,
            offsets: vec![0],
            points: Vec::new(),
            rows,
        }
    }

    /// Appends the next reference's strongest keypoints (from
    /// [`strongest`]). Fails if its descriptors are of another kind or width.
    pub(crate) fn push(&mut self, points: &[[f32; 2]], d: &Descriptors) -> Result<()> {
        let fits = d.rows() == 0 || d.cols() == self.cols;
        match (&mut self.rows, d) {
            (Rows::Binary(v), Descriptors::Binary { data, .. }) if fits => {
                v.extend_from_slice(data)
            }
            (Rows::Float(v), Descriptors::Float { data, .. }) if fits => v.extend_from_slice(data),
            _ => {
                return Err(Error::invalid(format!(
                    "a reference's descriptors ({} values) differ in kind or width from the \
                     map's ({})",
                    d.cols(),
                    self.cols
                )))
            }
        }
        self.points.extend_from_slice(points);
        self.offsets.push(self.points.len());
        Ok(())
    }

    /// The cap of keypoints per reference the map was built with.
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// Number of references covered.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// `true` when no reference is covered.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The kept keypoint positions of reference `i`, strongest first.
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn points(&self, i: usize) -> &[[f32; 2]] {
        &self.points[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The descriptors of [`VerificationData::points`]`(i)`, row by row.
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn descriptors(&self, i: usize) -> DescriptorView<'_> {
        let (a, b) = (self.offsets[i] * self.cols, self.offsets[i + 1] * self.cols);
        match &self.rows {
            Rows::Binary(v) => DescriptorView::Binary {
                cols: self.cols,
                data: &v[a..b],
            },
            Rows::Float(v) => DescriptorView::Float {
                cols: self.cols,
                data: &v[a..b],
            },
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        8 * self.offsets.len()
            + 8 * self.points.len()
            + match &self.rows {
                Rows::Binary(v) => v.len(),
                Rows::Float(v) => 4 * v.len(),
            }
    }
}

/// Writes the part (tag 0 without data).
pub(super) fn write(w: &mut Writer, data: Option<&VerificationData>) {
    let Some(d) = data else {
        w.u64(0);
        return;
    };
    w.u64(1);
    w.usize(d.cap);
    w.u64(match d.rows {
        Rows::Binary(_) => 0,
        Rows::Float(_) => 1,
    });
    w.usize(d.cols);
    let counts: Vec<usize> = d.offsets.windows(2).map(|w| w[1] - w[0]).collect();
    w.usizes(&counts);
    let flat: Vec<f32> = d.points.iter().flatten().copied().collect();
    w.f32s(&flat);
    match &d.rows {
        Rows::Binary(v) => w.u8s(v),
        Rows::Float(v) => w.f32s(v),
    }
}

/// Reads the part of a map of `references` references, checked (see the
/// module docs).
pub(super) fn read(r: &mut Reader, references: usize) -> Result<Option<VerificationData>> {
    match r.u64("verification tag")? {
        0 => return Ok(None),
        1 => {}
        t => return Err(r.error(format!("unknown verification tag {t}"))),
    }
    let cap = r.usize("verification keypoint cap")?;
    let kind = r.u64("verification descriptor kind")?;
    let cols = r.usize("verification descriptor width")?;
    if cols == 0 || cols > MAX_COLS {
        return Err(r.error(format!(
            "verification descriptors of {cols} values (1 to {MAX_COLS} accepted)"
        )));
    }
    let counts = r.usizes("verification keypoints per reference")?;
    if counts.len() != references {
        return Err(r.error(format!(
            "verification data for {} references; the map has {references}",
            counts.len()
        )));
    }
    let mut offsets = Vec::with_capacity(counts.len() + 1);
    offsets.push(0usize);
    for &c in &counts {
        if c > cap {
            return Err(r.error(format!(
                "a reference keeps {c} verification keypoints, more than the cap {cap}"
            )));
        }
        let next = offsets[offsets.len() - 1]
            .checked_add(c)
            .ok_or_else(|| r.error("verification keypoint counts overflow"))?;
        offsets.push(next);
    }
    let total = offsets[offsets.len() - 1];
    let flat = r.f32s("verification keypoint positions")?;
    if Some(flat.len()) != total.checked_mul(2) || flat.iter().any(|v| !v.is_finite()) {
        return Err(r.error(format!(
            "{} verification positions for {total} keypoints (or not all finite)",
            flat.len()
        )));
    }
    let points = flat.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
    let values = total
        .checked_mul(cols)
        .ok_or_else(|| r.error("verification descriptor size overflows"))?;
    let rows = match kind {
        0 => Rows::Binary(r.u8s("verification descriptors")?),
        1 => {
            let v = r.f32s("verification descriptors")?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(r.error("a verification descriptor value is not finite"));
            }
            Rows::Float(v)
        }
        k => return Err(r.error(format!("unknown verification descriptor kind {k}"))),
    };
    let len = match &rows {
        Rows::Binary(v) => v.len(),
        Rows::Float(v) => v.len(),
    };
    if len != values {
        return Err(r.error(format!(
            "{len} verification descriptor values for {total} keypoints of {cols}"
        )));
    }
    Ok(Some(VerificationData {
        cap,
        cols,
        offsets,
        points,
        rows,
    }))
}

#[cfg(test)]
mod tests {
    use super::super::compact_part::tests::container;
    use super::super::file::Writer;
    use super::*;
    use crate::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
    use crate::map::{train_vocabulary, Map, MapParams};

    fn small_map(verify: usize) -> Map {
        let detector = crate::features::detector("orb:nfeatures=120").unwrap();
        let params = MapParams {
            words: 8,
            ..MapParams::for_detector(&detector.spec()).unwrap()
        };
        let photos = TrainingSource;
        let vocab = train_vocabulary(&params, detector.as_ref(), &photos).unwrap();
        let refs = MemorySource {
            images: (0..5)
                .map(|i| (photos.name(i), photos.load(i).unwrap()))
                .collect(),
        };
        Map::build_verified(&params, vocab, detector.as_ref(), &refs, verify).unwrap()
    }

    #[test]
    fn the_part_round_trips_keeps_the_strongest_and_old_files_load() {
        let dir = tempfile::tempdir().unwrap();
        let map = small_map(30);
        let v = map.verification().unwrap();
        assert_eq!((v.len(), v.cap()), (5, 30));
        assert!((0..5).all(|i| v.points(i).len() == 30 && v.descriptors(i).rows() == 30));
        let p = dir.path().join("m.vprmap");
        map.save(&p).unwrap();
        assert_eq!(Map::load(&p).unwrap(), map);
        // The strongest: the kept responses are the top of the image's.
        let detector = map.detector().unwrap();
        let f = detector
            .detect_and_compute(&TrainingSource.load(2).unwrap())
            .unwrap();
        let (points, _) = strongest(&f, 30);
        assert_eq!(points, v.points(2));
        let mut r: Vec<f32> = f.keypoints.iter().map(|k| k.response).collect();
        r.sort_by(|a, b| b.total_cmp(a));
        let kept: Vec<f32> = points
            .iter()
            .map(|p| {
                f.keypoints
                    .iter()
                    .find(|k| [k.x, k.y] == *p)
                    .unwrap()
                    .response
            })
            .collect();
        assert_eq!(kept, r[..30]);
        // A format-5 file: the same payload without the part.
        let plain = small_map(0);
        plain.save(&p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let payload = &bytes[20..bytes.len() - 4 - 8];
        container(&p, 5, payload);
        let old = Map::load(&p).unwrap();
        assert_eq!(old, plain);
        assert!(old.verification().is_none());
    }

    #[test]
    fn hostile_counts_are_errors_not_allocations() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.vprmap");
        let good = small_map(0);
        good.save(&p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let base = bytes[20..bytes.len() - 4 - 8].to_vec();
        type Case<'a> = (&'a str, Box<dyn Fn(&mut Writer)>);
        let cases: Vec<Case> = vec![
            ("tag", Box::new(|w| w.u64(7))),
            (
                "width",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(10);
                    w.u64(0);
                    w.usize(usize::MAX);
                }),
            ),
            (
                "counts",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(10);
                    w.u64(0);
                    w.usize(32);
                    w.u64(u64::MAX);
                }),
            ),
            (
                "over the cap",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(10);
                    w.u64(0);
                    w.usize(32);
                    w.usizes(&[11, 0, 0, 0, 0]);
                }),
            ),
            (
                "overflow",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(usize::MAX);
                    w.u64(0);
                    w.usize(32);
                    w.usizes(&[usize::MAX, 2, 0, 0, 0]);
                }),
            ),
            (
                "positions",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(10);
                    w.u64(0);
                    w.usize(32);
                    w.usizes(&[1, 0, 0, 0, 0]);
                    w.f32s(&[1.0]);
                }),
            ),
            (
                "descriptors",
                Box::new(|w| {
                    w.u64(1);
                    w.usize(10);
                    w.u64(0);
                    w.usize(32);
                    w.usizes(&[1, 0, 0, 0, 0]);
                    w.f32s(&[1.0, 2.0]);
                    w.u8s(&[0; 31]);
                }),
            ),
        ];
        for (what, part) in cases {
            let mut w = Writer {
                bytes: base.clone(),
            };
            part(&mut w);
            container(&p, 6, &w.bytes);
            let e = Map::load(&p)
                .err()
                .unwrap_or_else(|| panic!("{what} accepted"));
            assert!(e.to_string().contains("h.vprmap"), "{what}: {e}");
        }
    }
}

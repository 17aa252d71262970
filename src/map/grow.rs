//! A map that grows: references appended in flight, without retraining.
//!
//! [`Map::add`] extracts and encodes the new images with the map's own
//! dictionary (and PCA, for a compact map: the projection is kept, not
//! retrained), appends their names, flags, rows and verification keypoints,
//! and updates the index: a compact map of codes is appended to in place;
//! otherwise the search is rebuilt from the stored rows by the same rule as
//! [`Map::build`] ([`Search::auto`](crate::index::Search::auto) /
//! [`auto_sparse`](crate::index::Search::auto_sparse)), since a ball tree's
//! partition depends on every point. So a full map grown by additions is
//! *equal* to the map built at once from the same images with the same
//! dictionary — same rows, same search, same rankings (tested below). The
//! rebuild costs O(references) per call, not per image: add frames in
//! batches.

use super::{encode_references, keep_row, keep_verification, Extracting, Map, Rows, BUILD_BATCH};
use crate::error::{Error, Result};
use crate::features::Detector;
use crate::source::ImageSource;

impl Map {
    /// Appends the images of `images` as new references (see the module
    /// docs). Fails, leaving the map unchanged, if `detector` is not the
    /// map's or an image cannot be loaded or encoded.
    pub fn add(&mut self, detector: &dyn Detector, images: &dyn ImageSource) -> Result<()> {
        if detector.spec() != self.params.detector {
            return Err(Error::invalid(format!(
                "the map was built with `{}`; the detector given is `{}`",
                self.params.detector,
                detector.spec()
            )));
        }
        if images.is_empty() {
            return Ok(());
        }
        let cap = self.verification.as_ref().map_or(0, |v| v.cap());
        let vp = self.params.vlad();
        let all: Vec<usize> = (0..images.len()).collect();
        let source = Extracting { detector, images };
        let mut encoded = Vec::with_capacity(all.len());
        for batch in all.chunks(BUILD_BATCH) {
            encoded.extend(encode_references(
                &source,
                &self.vocab,
                &vp,
                batch,
                "adding",
                cap,
            )?);
        }
        let out_dim = self.index_dim();
        let mut codes = self.codes.clone();
        let full = self.projection.is_none() && codes.is_none();
        let mut rows = Rows::new(out_dim, full.then(|| self.vocab.dim()));
        if codes.is_none() {
            for &i in &self.searchable {
                rows.push(&self.vlad(i));
            }
        }
        let mut verification = self.verification.clone();
        let mut empty = self.empty.clone();
        let mut searchable = self.searchable.clone();
        for (v, kept) in encoded {
            keep_row(
                self.projection.as_ref(),
                codes.as_mut(),
                &mut rows,
                &v.values,
                v.empty,
            );
            if !v.empty {
                searchable.push(empty.len());
            }
            empty.push(v.empty);
            keep_verification(&mut verification, cap, kept)?;
        }
        if codes.is_none() {
            self.search = rows.into_search(out_dim, self.params.leaf_size)?;
        }
        self.names.extend((0..images.len()).map(|i| images.name(i)));
        self.empty = empty;
        self.searchable = searchable;
        self.codes = codes;
        self.verification = verification;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
    use crate::map::{train_vocabulary, Map, MapParams};

    #[test]
    fn a_grown_map_equals_the_map_built_at_once() {
        let detector = crate::features::detector("orb:nfeatures=150").unwrap();
        let params = MapParams {
            words: 8,
            ..MapParams::for_detector(&detector.spec()).unwrap()
        };
        let photos = TrainingSource;
        let vocab = train_vocabulary(&params, detector.as_ref(), &photos).unwrap();
        let images: Vec<_> = (0..photos.len())
            .map(|i| (photos.name(i), photos.load(i).unwrap()))
            .collect();
        let part = |r: std::ops::Range<usize>| MemorySource {
            images: images[r].to_vec(),
        };
        let n = images.len();
        for verify in [0, 50] {
            let whole = Map::build_verified(
                &params,
                vocab.clone(),
                detector.as_ref(),
                &part(0..n),
                verify,
            )
            .unwrap();
            let mut grown = Map::build_verified(
                &params,
                vocab.clone(),
                detector.as_ref(),
                &part(0..4),
                verify,
            )
            .unwrap();
            grown.add(detector.as_ref(), &part(4..9)).unwrap();
            grown.add(detector.as_ref(), &part(9..n)).unwrap();
            assert_eq!(grown, whole);
            for (_, image) in images.iter().step_by(3) {
                let a = grown.query(detector.as_ref(), image, n).unwrap();
                let b = whole.query(detector.as_ref(), image, n).unwrap();
                assert_eq!(a.ranked, b.ranked);
            }
        }
        let other = crate::features::detector("orb:nfeatures=100").unwrap();
        let mut map = Map::build(&params, vocab, detector.as_ref(), &part(0..3)).unwrap();
        let before = map.clone();
        assert!(map.add(other.as_ref(), &part(3..5)).is_err());
        assert_eq!(map, before);
    }
}

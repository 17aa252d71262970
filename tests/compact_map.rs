//! Compact maps built from images: the same on any thread count, saved and
//! loaded unchanged, and their queries ranked exactly as brute force over
//! what they store (projected `f32` rows, or decoded f16/int8 codes).

use vpr::compact::CompactParams;
use vpr::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
use vpr::map::{train_vocabulary, Map, MapParams};
use vpr::vocab::Vocabulary;

fn refs() -> MemorySource {
    let photos = TrainingSource;
    MemorySource {
        images: (0..10)
            .map(|i| (photos.name(i), photos.load(i).unwrap()))
            .collect(),
    }
}

fn params(spec: &str) -> MapParams {
    let detector = vpr::features::detector("orb:nfeatures=300").unwrap();
    MapParams {
        words: 16,
        compact: CompactParams::parse(spec).unwrap(),
        ..MapParams::for_detector(&detector.spec()).unwrap()
    }
}

fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The map of `spec` built on `threads` threads from `vocab`. The dictionary
/// is trained once per thread count (training does not depend on the compact
/// option), which keeps the test affordable under emulation.
fn build(spec: &str, threads: usize, vocab: &Vocabulary) -> Map {
    let detector = vpr::features::detector("orb:nfeatures=300").unwrap();
    on_threads(threads, || {
        Map::build(&params(spec), vocab.clone(), detector.as_ref(), &refs()).unwrap()
    })
}

/// Brute force over the stored rows: `map.vlad(i)` or the decoded codes.
fn brute(map: &Map, q: &[f32], k: usize) -> Vec<(usize, f32)> {
    let mut all: Vec<(usize, f64)> = (0..map.len())
        .filter(|&i| !map.empty_flags()[i])
        .map(|i| {
            let row = match map.codes() {
                Some(c) => {
                    let mut b = vec![0.0; c.dim()];
                    c.decode(i, &mut b);
                    b
                }
                None => map.vlad(i).to_vec(),
            };
            let d = row
                .iter()
                .zip(q)
                .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
                .sum();
            (i, d)
        })
        .collect();
    all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    all.into_iter()
        .take(k)
        .map(|(i, d)| (i, d.sqrt() as f32))
        .collect()
}

#[test]
fn compact_maps_are_deterministic_round_trip_and_rank_as_brute_force() {
    let detector = vpr::features::detector("orb:nfeatures=300").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let train = |threads| {
        on_threads(threads, || {
            train_vocabulary(&params("none"), detector.as_ref(), &TrainingSource).unwrap()
        })
    };
    let (vocab1, vocab2) = (train(1), train(2));
    assert_eq!(vocab1, vocab2, "the dictionary differs on 2 threads");
    let full = build("none", 1, &vocab1);
    for spec in [
        "f16",
        "int8",
        "flight",
        "whiten:dims=5",
        "pca:dims=4,store=int8",
    ] {
        let map = build(spec, 1, &vocab1);
        assert_eq!(map, build(spec, 2, &vocab2), "{spec}: differs on 2 threads");
        let derived = full
            .compacted(&CompactParams::parse(spec).unwrap())
            .unwrap();
        assert_eq!(derived, map, "{spec}: compacted() differs from build()");
        let path = dir.path().join("c.vprmap");
        map.save(&path).unwrap();
        assert_eq!(Map::load(&path).unwrap(), map, "{spec}");
        let images = refs();
        for (i, (_, image)) in images.images.iter().enumerate() {
            let f = detector.detect_and_compute(image).unwrap();
            let v =
                vpr::vlad::encode(map.vocabulary(), &f.descriptors, &map.params().vlad()).unwrap();
            let q = match map.projection() {
                Some(p) => p.apply(&v.values),
                None => v.values,
            };
            let loc = map.query(detector.as_ref(), image, 5).unwrap();
            let got: Vec<usize> = loc.ranked.iter().map(|r| r.index).collect();
            let want = brute(&map, &q, 5);
            // The map ranks by f32 distances, the brute force by f64: the
            // same neighbours in the same order, except where two distances
            // are within f32 rounding of each other (then either order).
            assert_eq!(got.len(), want.len());
            for (j, (r, w)) in loc.ranked.iter().zip(&want).enumerate() {
                assert!(
                    (r.distance - w.1).abs() <= 1e-5 * w.1.max(1.0),
                    "{spec} query {i}"
                );
                let tied = want
                    .iter()
                    .any(|o| o.0 != w.0 && (o.1 - w.1).abs() <= 1e-5 * w.1.max(1.0));
                assert!(
                    r.index == w.0 || tied,
                    "{spec} query {i} rank {j}: {got:?} vs {want:?}"
                );
            }
            if !spec.contains("dims") {
                // Every untruncated option keeps enough to find the image itself.
                assert_eq!(got[0], i, "{spec}: reference {i} does not find itself");
            }
        }
    }
}

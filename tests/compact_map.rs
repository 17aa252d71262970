//! Compact maps built from images: the same on any thread count, saved and
//! loaded unchanged, and their queries ranked exactly as brute force over
//! what they store (projected `f32` rows, or decoded f16/int8 codes).

use vpr::compact::CompactParams;
use vpr::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
use vpr::map::{train_vocabulary, Map, MapParams};

fn refs() -> MemorySource {
    let photos = TrainingSource;
    MemorySource {
        images: (0..10)
            .map(|i| (photos.name(i), photos.load(i).unwrap()))
            .collect(),
    }
}

fn build(spec: &str, threads: usize) -> Map {
    let detector = vpr::features::detector("orb:nfeatures=300").unwrap();
    let params = MapParams {
        words: 16,
        compact: CompactParams::parse(spec).unwrap(),
        ..MapParams::for_detector(&detector.spec()).unwrap()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let vocab = train_vocabulary(&params, detector.as_ref(), &TrainingSource).unwrap();
        Map::build(&params, vocab, detector.as_ref(), &refs()).unwrap()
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
    for spec in [
        "f16",
        "int8",
        "flight",
        "whiten:dims=5",
        "pca:dims=4,store=int8",
    ] {
        let map = build(spec, 1);
        assert_eq!(map, build(spec, 2), "{spec}: differs on 2 threads");
        let derived = build("none", 1)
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

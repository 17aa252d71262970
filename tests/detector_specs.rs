//! Detector specs through the parameter tables: the canonical specs stored
//! in map and vocabulary files are byte for byte those of the release before
//! the tables (strings recorded from it), and a parameter struct made in
//! code fails with the same message as the spec that says the same.

use vpr::features::agast::{AgastParams, AgastType};
use vpr::features::akaze::{Akaze, AkazeParams};
use vpr::features::brisk::{Brisk, BriskParams};
use vpr::features::fast::{Fast, FastParams};
use vpr::features::orb::{Orb, OrbParams};
use vpr::features::params::Params;
use vpr::features::registry::{canonical, detector, REGISTRY};
use vpr::features::sift::{Sift, SiftParams};
use vpr::features::surf::{Surf, SurfParams};

/// (spec given, canonical spec written by the release before the tables).
const RECORDED: &[(&str, &str)] = &[
        (
            "orb",
            "orb:nfeatures=500,scale_factor=1.2,nlevels=8,edge_threshold=31,first_level=0,wta_k=2,score_type=harris,patch_size=31,fast_threshold=20",
        ),
        (
            "brisk",
            "brisk:thresh=30,octaves=3,pattern_scale=1",
        ),
        (
            "akaze",
            "akaze:descriptor_type=mldb,descriptor_size=0,descriptor_channels=3,threshold=0.001,n_octaves=4,n_octave_layers=4,diffusivity=pm_g2,max_points=-1",
        ),
        (
            "sift",
            "sift:nfeatures=0,n_octave_layers=3,contrast_threshold=0.04,edge_threshold=10,sigma=1.6",
        ),
        (
            "surf",
            "surf:hessian_threshold=100,n_octaves=4,n_octave_layers=3,extended=false,upright=false",
        ),
        (
            "fast",
            "fast:threshold=10,nonmax_suppression=true,type=9_16",
        ),
        (
            "agast",
            "agast:threshold=10,nonmax_suppression=true,type=oast_9_16",
        ),
        (
            "orb:nfeatures=1000,scale_factor=1.3,score_type=FAST,wta_k=3,first_level=2,patch_size=25,edge_threshold=19,fast_threshold=7,nlevels=5",
            "orb:nfeatures=1000,scale_factor=1.3,nlevels=5,edge_threshold=19,first_level=2,wta_k=3,score_type=fast,patch_size=25,fast_threshold=7",
        ),
        (
            "orb:scale_factor=1.1",
            "orb:nfeatures=500,scale_factor=1.1,nlevels=8,edge_threshold=31,first_level=0,wta_k=2,score_type=harris,patch_size=31,fast_threshold=20",
        ),
        (
            "brisk:thresh=20,octaves=0,pattern_scale=0.75",
            "brisk:thresh=20,octaves=0,pattern_scale=0.75",
        ),
        (
            "akaze:descriptor_size=256,descriptor_channels=2,threshold=0.0005,diffusivity=charbonnier,max_points=300,descriptor_type=mldb_upright,n_octaves=3,n_octave_layers=2",
            "akaze:descriptor_type=mldb_upright,descriptor_size=256,descriptor_channels=2,threshold=0.0005,n_octaves=3,n_octave_layers=2,diffusivity=charbonnier,max_points=300",
        ),
        (
            "akaze:threshold=1e-4",
            "akaze:descriptor_type=mldb,descriptor_size=0,descriptor_channels=3,threshold=0.0001,n_octaves=4,n_octave_layers=4,diffusivity=pm_g2,max_points=-1",
        ),
        (
            "sift:nfeatures=50,contrast_threshold=0.03,sigma=1.2,edge_threshold=12.5,n_octave_layers=4",
            "sift:nfeatures=50,n_octave_layers=4,contrast_threshold=0.03,edge_threshold=12.5,sigma=1.2",
        ),
        (
            "surf:hessian_threshold=400.5,extended=true,upright=true,n_octaves=3,n_octave_layers=2",
            "surf:hessian_threshold=400.5,n_octaves=3,n_octave_layers=2,extended=true,upright=true",
        ),
        (
            "fast:threshold=25,nonmax_suppression=false,type=7_12",
            "fast:threshold=25,nonmax_suppression=false,type=7_12",
        ),
        (
            "agast:threshold=12,type=OAST_9_16,nonmax_suppression=false",
            "agast:threshold=12,nonmax_suppression=false,type=oast_9_16",
        ),
        (
            "agast:type=agast_7_12s",
            "agast:threshold=10,nonmax_suppression=true,type=agast_7_12s",
        ),
];

#[test]
fn canonical_specs_are_unchanged() {
    for (given, recorded) in RECORDED {
        assert_eq!(canonical(given).unwrap(), *recorded, "{given}");
        // And they are fixed points.
        assert_eq!(canonical(recorded).unwrap(), *recorded);
    }
    // Every registry detector's defaults are among the recorded strings.
    for info in REGISTRY {
        assert!(
            RECORDED.iter().any(|(g, _)| *g == info.name),
            "{} has no recorded canonical spec",
            info.name
        );
    }
}

#[test]
fn canonical_specs_come_from_the_structs() {
    assert_eq!(OrbParams::default().canonical(), RECORDED[0].1);
    assert_eq!(BriskParams::default().canonical(), RECORDED[1].1);
    assert_eq!(AkazeParams::default().canonical(), RECORDED[2].1);
    assert_eq!(SiftParams::default().canonical(), RECORDED[3].1);
    assert_eq!(SurfParams::default().canonical(), RECORDED[4].1);
    assert_eq!(FastParams::default().canonical(), RECORDED[5].1);
    assert_eq!(AgastParams::default().canonical(), RECORDED[6].1);
    let orb = OrbParams {
        scale_factor: 1.1,
        ..OrbParams::default()
    };
    assert_eq!(Orb::new(orb).unwrap().params().canonical(), RECORDED[8].1);
}

/// The error of building `spec` through the registry.
fn spec_error(spec: &str) -> String {
    detector(spec).err().expect(spec).to_string()
}

#[test]
fn code_and_spec_fail_with_one_message() {
    let d = OrbParams::default();
    let cases: Vec<(String, &str)> = vec![
        (
            Orb::new(OrbParams { wta_k: 5, ..d })
                .unwrap_err()
                .to_string(),
            "orb:wta_k=5",
        ),
        (
            Orb::new(OrbParams { patch_size: 1, ..d })
                .unwrap_err()
                .to_string(),
            "orb:patch_size=1",
        ),
        (
            Orb::new(OrbParams {
                scale_factor: 1.0,
                ..d
            })
            .unwrap_err()
            .to_string(),
            "orb:scale_factor=1",
        ),
        (
            Orb::new(OrbParams {
                fast_threshold: 256,
                ..d
            })
            .unwrap_err()
            .to_string(),
            "orb:fast_threshold=256",
        ),
        (
            Orb::new(OrbParams {
                first_level: 8,
                ..d
            })
            .unwrap_err()
            .to_string(),
            "orb:first_level=8",
        ),
        (
            Brisk::new(BriskParams {
                octaves: 9,
                ..BriskParams::default()
            })
            .unwrap_err()
            .to_string(),
            "brisk:octaves=9",
        ),
        (
            Brisk::new(BriskParams {
                pattern_scale: 0.0,
                ..BriskParams::default()
            })
            .unwrap_err()
            .to_string(),
            "brisk:pattern_scale=0",
        ),
        (
            Akaze::new(AkazeParams {
                n_octave_layers: 33,
                ..AkazeParams::default()
            })
            .unwrap_err()
            .to_string(),
            "akaze:n_octave_layers=33",
        ),
        (
            Akaze::new(AkazeParams {
                descriptor_channels: 2,
                ..AkazeParams::default()
            })
            .unwrap_err()
            .to_string(),
            "akaze:descriptor_channels=2",
        ),
        (
            Akaze::new(AkazeParams {
                descriptor_size: 200,
                descriptor_channels: 1,
                ..AkazeParams::default()
            })
            .unwrap_err()
            .to_string(),
            "akaze:descriptor_size=200,descriptor_channels=1",
        ),
        (
            Sift::new(SiftParams {
                sigma: 0.0,
                ..SiftParams::default()
            })
            .unwrap_err()
            .to_string(),
            "sift:sigma=0",
        ),
        (
            Sift::new(SiftParams {
                n_octave_layers: 0,
                ..SiftParams::default()
            })
            .unwrap_err()
            .to_string(),
            "sift:n_octave_layers=0",
        ),
        (
            Surf::new(SurfParams {
                n_octaves: 25,
                ..SurfParams::default()
            })
            .unwrap_err()
            .to_string(),
            "surf:n_octaves=25",
        ),
        (
            Surf::new(SurfParams {
                hessian_threshold: -1.0,
                ..SurfParams::default()
            })
            .unwrap_err()
            .to_string(),
            "surf:hessian_threshold=-1",
        ),
        (
            Fast::new(FastParams {
                threshold: 300,
                ..FastParams::default()
            })
            .unwrap_err()
            .to_string(),
            "fast:threshold=300",
        ),
        (
            vpr::features::agast::detect_agast(
                &vpr::image::GrayImage::filled(8, 8, 0),
                &AgastParams {
                    threshold: -1,
                    kind: AgastType::Agast5_8,
                    ..AgastParams::default()
                },
            )
            .unwrap_err()
            .to_string(),
            "agast:threshold=-1,type=agast_5_8",
        ),
    ];
    for (built, spec) in &cases {
        assert_eq!(built, &spec_error(spec), "{spec}");
    }
    // The messages name the detector, the key, the range and OpenCV's name.
    assert_eq!(
        cases[0].0,
        "detector `orb`: `wta_k=5`: expected an integer in 2..=4 (OpenCV's `WTA_K`)"
    );
    assert_eq!(
        cases[2].0,
        "detector `orb`: `scale_factor=1`: expected a number in (1, 16] (OpenCV's `scaleFactor`)"
    );
    assert_eq!(
        cases[4].0,
        "detector `orb`: first_level=8 must be below nlevels=8"
    );
    assert_eq!(
        cases[6].0,
        "detector `brisk`: `pattern_scale=0`: expected a number in (0, 16] (OpenCV's `patternScale`)"
    );
}

#[test]
fn values_of_the_wrong_type_name_the_key_and_range() {
    for (spec, needle) in [
        (
            "orb:nfeatures=many",
            "`nfeatures=many`: expected an integer in 0..=10000000",
        ),
        (
            "orb:score_type=best",
            "`score_type=best`: expected one of harris, fast",
        ),
        (
            "surf:extended=yes",
            "`extended=yes`: expected true or false",
        ),
        (
            "akaze:threshold=1e39",
            "`threshold=1e39`: expected a finite number",
        ),
        (
            "sift:contrast_threshold=nan",
            "expected a number in (0, 1000000]",
        ),
        (
            "agast:type=oast",
            "one of agast_5_8, agast_7_12d, agast_7_12s, oast_9_16",
        ),
    ] {
        let e = spec_error(spec);
        assert!(e.contains(needle), "{spec}: {e}");
        assert!(e.starts_with("detector `"), "{e}");
    }
}

#[test]
fn every_table_round_trips_every_key() {
    for info in REGISTRY {
        let params = (info.params)();
        assert_eq!(
            params.iter().map(|p| p.key).collect::<Vec<_>>(),
            (info.keys)(),
            "{}",
            info.name
        );
        let defaults = canonical(info.name).unwrap();
        for p in &params {
            // Each default, given alone, reproduces the defaults' spec.
            let one = format!("{}:{}={}", info.name, p.key, p.default);
            assert_eq!(canonical(&one).unwrap(), defaults, "{one}");
            assert!(!p.doc.is_empty() && !p.opencv.is_empty());
        }
    }
}

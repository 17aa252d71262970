//! The geometric ground truth of the synthetic flight: footprint overlap on
//! the plane, beside the study's optical-axis convention.
//!
//! # Why a second truth
//! The study's truth ([`super::ground_truth`]) matches a query to the
//! references whose optical axis meets the plane within `match_radius_px`
//! of its own. An oblique query's axis meets the plane far ahead of the
//! camera, while most of what it images well (the near, less foreshortened
//! half of the frame) lies *behind* that point: the references it resembles
//! most are then outside the window, though they show the same ground.
//! This truth asks instead what the two cameras see.
//!
//! # Definition
//! A frame's **footprint** is the quadrilateral of the plane it images: the
//! four corners of its pixel grid, `(0, 0)`, `(w − 1, 0)`, `(w − 1, h − 1)`,
//! `(0, h − 1)`, mapped to strip pixels by the inverse of the plane-induced
//! homography `H⁻¹` (the maths is in the [parent module's docs](super)).
//! Every view ray meets the plane in front of the camera (validation keeps
//! it [`MIN_GRAZING_DEG`](super::MIN_GRAZING_DEG) from grazing), so the
//! footprint is a convex quadrilateral. Reference `r` is correct for query
//! `q` when at least [`FOOTPRINT_OVERLAP`] (one half) of the reference's
//! footprint area lies inside the query's footprint:
//! `area(F_r ∩ F_q) ≥ FOOTPRINT_OVERLAP · area(F_r)`.
//!
//! # Steps
//! 1. The footprints of every reference and query frame
//!    ([`footprint`]).
//! 2. The intersection of two convex polygons by Sutherland–Hodgman
//!    clipping of one by each edge of the other ([`overlap_area`]), and
//!    its area by the shoelace formula.
//! 3. The references whose overlap fraction reaches the threshold, per
//!    query, ascending ([`footprint_truth`]).
//!
//! Plain f64 arithmetic without fused multiply-add, so the truth is the
//! same on every platform.

use super::render::{homography, Camera, Pose};
use crate::dataset::GroundTruth;
use glam::{DVec2, DVec3};

/// The fraction of a reference's footprint that must lie inside the
/// query's view for the reference to be correct (see the module docs).
pub const FOOTPRINT_OVERLAP: f64 = 0.5;

/// The footprint of a frame at `pose`, strip pixels, corners in image order
/// (top-left, top-right, bottom-right, bottom-left).
pub(crate) fn footprint(
    camera: &Camera,
    pose: &Pose,
    distance: f64,
    strip_height: usize,
) -> [DVec2; 4] {
    let h_inv = homography(camera, pose, distance, strip_height).inverse();
    let (w, h) = (camera.width as f64 - 1.0, camera.height as f64 - 1.0);
    [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(u, v)| {
        let p = h_inv * DVec3::new(u, v, 1.0);
        DVec2::new(p.x / p.z, p.y / p.z)
    })
}

/// Signed area (shoelace; positive when counter-clockwise in x-right, y-up
/// axes).
fn signed_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        / 2.0
}

/// Area of a simple polygon.
pub(crate) fn area(poly: &[DVec2]) -> f64 {
    signed_area(poly).abs()
}

/// Area of the intersection of two convex polygons (either orientation).
pub(crate) fn overlap_area(subject: &[DVec2], clip: &[DVec2]) -> f64 {
    // Inside an edge a→b of `clip` = on the side its interior is.
    let orientation = signed_area(clip).signum();
    let side = |a: DVec2, b: DVec2, p: DVec2| orientation * (b - a).perp_dot(p - a);
    let mut poly: Vec<DVec2> = subject.to_vec();
    for i in 0..clip.len() {
        if poly.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let input = std::mem::take(&mut poly);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(a, b, p), side(a, b, q));
            if sp >= 0.0 {
                poly.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                poly.push(p + (q - p) * (sp / (sp - sq)));
            }
        }
    }
    if poly.len() < 3 {
        0.0
    } else {
        area(&poly)
    }
}

/// The geometric ground truth: `matches[q]` = the references at least
/// `min_overlap` of whose footprint lies inside query `q`'s (see the module
/// docs), ascending.
pub(crate) fn footprint_truth(
    camera: &Camera,
    distance: f64,
    strip_height: usize,
    queries: &[Pose],
    references: &[Pose],
    min_overlap: f64,
) -> GroundTruth {
    let print = |p: &Pose| footprint(camera, p, distance, strip_height);
    let refs: Vec<([DVec2; 4], f64)> = references
        .iter()
        .map(|p| {
            let f = print(p);
            (f, area(&f))
        })
        .collect();
    GroundTruth {
        matches: queries
            .iter()
            .map(|q| {
                let fq = print(q);
                refs.iter()
                    .enumerate()
                    .filter(|(_, (fr, a))| overlap_area(fr, &fq) >= min_overlap * a)
                    .map(|(r, _)| r)
                    .collect()
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Point in a convex polygon (either orientation), boundary included.
    fn inside(poly: &[DVec2], p: DVec2) -> bool {
        let n = poly.len();
        let sides: Vec<f64> = (0..n)
            .map(|i| (poly[(i + 1) % n] - poly[i]).perp_dot(p - poly[i]))
            .collect();
        sides.iter().all(|&s| s >= 0.0) || sides.iter().all(|&s| s <= 0.0)
    }

    /// The naive twin: the fraction of a fine grid over `a`'s bounding box
    /// that lies in both polygons, times the box's area.
    fn overlap_naive(a: &[DVec2], b: &[DVec2]) -> f64 {
        let (lo, hi) = a.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let n = 400;
        let d = (hi - lo) / n as f64;
        let mut count = 0usize;
        for i in 0..n {
            for j in 0..n {
                let p = lo + DVec2::new((i as f64 + 0.5) * d.x, (j as f64 + 0.5) * d.y);
                count += usize::from(inside(a, p) && inside(b, p));
            }
        }
        count as f64 * d.x * d.y
    }

    fn random_quad(rng: &mut rand::rngs::StdRng) -> Vec<DVec2> {
        // A convex quadrilateral: four angles around a centre, sorted.
        let c = DVec2::new(rng.gen_range(-5.0..5.0), rng.gen_range(-5.0..5.0));
        let mut angles: Vec<f64> = (0..4)
            .map(|_| rng.gen_range(0.0..std::f64::consts::TAU))
            .collect();
        angles.sort_by(f64::total_cmp);
        let r = rng.gen_range(2.0..8.0);
        let mut q: Vec<DVec2> = angles
            .iter()
            .map(|&t| c + DVec2::new(libm::cos(t), libm::sin(t)) * r)
            .collect();
        if rng.gen_bool(0.5) {
            q.reverse();
        }
        q
    }

    #[test]
    fn overlap_area_equals_the_naive_grid_count() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..40 {
            let (a, b) = (random_quad(&mut rng), random_quad(&mut rng));
            let exact = overlap_area(&a, &b);
            let naive = overlap_naive(&a, &b);
            let tol = 0.02 * area(&a) + 1e-9;
            assert!((exact - naive).abs() <= tol, "{exact} {naive}");
            assert!((exact - overlap_area(&b, &a)).abs() <= 1e-9 * (1.0 + exact));
        }
        let square = [
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(0.0, 2.0),
        ];
        let shifted = square.map(|p| p + DVec2::new(1.0, 1.0));
        assert_eq!(overlap_area(&square, &shifted), 1.0);
        assert_eq!(overlap_area(&square, &square), 4.0);
        let far = square.map(|p| p + DVec2::new(5.0, 0.0));
        assert_eq!(overlap_area(&square, &far), 0.0);
    }

    #[test]
    fn a_fronto_parallel_footprint_is_the_viewed_rectangle() {
        let camera = super::super::V4RL_CAMERA;
        let f = footprint(
            &camera,
            &Pose {
                hit: 1000.0,
                yaw_deg: 0.0,
            },
            360.0,
            480,
        );
        // Magnification f/d = 455/360: 751 px across are 594.2 strip px.
        let width = f[1].x - f[0].x;
        assert!((width - 751.0 * 360.0 / 455.0).abs() < 1e-9, "{width}");
        assert!((f[0].x - f[3].x).abs() < 1e-9 && (f[0].y - f[1].y).abs() < 1e-9);
        // The principal point images the axis hit: column 1000, row r₀.
        let centre = (f[0] + f[2]) / 2.0;
        let expect_x = 1000.0 + (375.5 - 376.5) * 360.0 / 455.0;
        assert!((centre.x - expect_x).abs() < 1e-9, "{centre}");
    }

    #[test]
    fn oblique_views_see_the_ground_behind_their_axis_hit() {
        let camera = super::super::V4RL_CAMERA;
        let refs: Vec<Pose> = (0..60)
            .map(|i| Pose {
                hit: 400.0 + 26.0 * i as f64,
                yaw_deg: 0.0,
            })
            .collect();
        let query = |yaw_deg| Pose {
            hit: 400.0 + 26.0 * 30.5,
            yaw_deg,
        };
        let truth = |yaw| {
            footprint_truth(&camera, 360.0, 480, &[query(yaw)], &refs, FOOTPRINT_OVERLAP).matches[0]
                .clone()
        };
        // At 0° the references whose footprint is half inside: a contiguous
        // run centred on the query (± half a footprint, 594 px / 2 / 26 px).
        let straight = truth(0.0);
        assert!(straight.windows(2).all(|w| w[1] == w[0] + 1));
        let mid = (straight[0] + straight[straight.len() - 1]) as f64 / 2.0;
        assert!((mid - 30.5).abs() <= 0.5, "{straight:?}");
        assert_eq!(straight.len(), 22, "{straight:?}");
        // At 45° the near edge is behind the axis hit: references behind it
        // are correct, down to about 25 steps behind (the near edge at
        // h − d·tan 45° + d·tan 5.4°, plus half a footprint).
        let oblique = truth(45.0);
        assert!(oblique.windows(2).all(|w| w[1] == w[0] + 1));
        assert!(oblique[0] < 30 - 10, "{oblique:?}");
        assert!(oblique.contains(&25), "{oblique:?}");
    }
}

//! Non-maximum suppression within a layer (`BriskScaleSpace::isMax2D`,
//! `brisk.cpp:1231–1347`).
//!
//! A corner survives when its score is ≥ each of its 8 neighbours in the
//! layer's score image. When some neighbours tie, the centre and each tied
//! neighbour are compared by their `[1 2 1]ᵀ[1 2 1]`-smoothed scores, and the
//! centre loses to any tied neighbour whose smoothed score is strictly
//! larger. The score image is read as OpenCV's cache holds it at that
//! moment (see [`super::scale_space`]): unfilled pixels read 0.

use super::scale_space::Layer;

/// The 8 neighbours in the order OpenCV lists the ties.
const TIE_ORDER: [(i32, i32); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// `isMax2D(layer, x, y)`.
pub(crate) fn is_max_2d(layer: &Layer, x: i32, y: i32) -> bool {
    let s = |dx: i32, dy: i32| layer.cached(x + dx, y + dy);
    let center = s(0, 0);
    if TIE_ORDER.iter().any(|&(dx, dy)| center < s(dx, dy)) {
        return false;
    }
    let smoothed = |cx: i32, cy: i32| {
        let v = |dx: i32, dy: i32| layer.cached(cx + dx, cy + dy);
        v(-1, -1)
            + 2 * v(0, -1)
            + v(1, -1)
            + 2 * v(-1, 0)
            + 4 * v(0, 0)
            + 2 * v(1, 0)
            + v(-1, 1)
            + 2 * v(0, 1)
            + v(1, 1)
    };
    let mut smoothed_center = None;
    for &(dx, dy) in &TIE_ORDER {
        if s(dx, dy) == center {
            let c = *smoothed_center.get_or_insert_with(|| smoothed(x, y));
            if smoothed(x + dx, y + dy) > c {
                return false;
            }
        }
    }
    true
}

//! Keypoint filters of OpenCV's `KeyPointsFilter` shared by the detectors
//! (`features2d/src/keypoint.cpp`).

use super::nth_element::{nth_element, partition};
use crate::features::KeyPoint;
use crate::image::fastmath::cv_round;
use crate::image::GrayImage;

/// `KeyPointsFilter::retainBest(keypoints, n)`: keeps every keypoint whose
/// response is at least the `n`-th largest response.
///
/// # Ties and order
/// OpenCV runs `nth_element` (by decreasing response) and then
/// `std::partition` moves every keypoint tied with the `n`-th response into
/// the kept range, so the output may exceed `n`; the kept *set* is fully
/// determined by the responses. The *order* it leaves is libstdc++'s, which
/// [`super::nth_element`] reproduces, so the keypoints come out in OpenCV's
/// order too. `n == 0` clears the list, as in OpenCV.
pub(crate) fn retain_best(keypoints: &mut Vec<KeyPoint>, n: usize) {
    if keypoints.len() <= n {
        return;
    }
    if n == 0 {
        keypoints.clear();
        return;
    }
    let greater = |a: &KeyPoint, b: &KeyPoint| a.response > b.response;
    nth_element(keypoints, n - 1, &greater);
    let threshold = keypoints[n - 1].response;
    let extra = partition(&mut keypoints[n..], |k| k.response >= threshold);
    keypoints.truncate(n + extra);
}

/// `KeyPointsFilter::runByImageBorder(keypoints, (width, height), border)`:
/// drops keypoints whose rounded position is not in
/// `[border, width − border) × [border, height − border)`; an image not
/// larger than `2·border` on either axis keeps none. `border == 0` keeps all.
pub(crate) fn run_by_image_border(
    keypoints: &mut Vec<KeyPoint>,
    width: usize,
    height: usize,
    border: usize,
) {
    if border == 0 {
        return;
    }
    if width <= 2 * border || height <= 2 * border {
        keypoints.clear();
        return;
    }
    let (b, w, h) = (border as i64, width as i64, height as i64);
    keypoints.retain(|k| {
        let (x, y) = (cv_round(k.x) as i64, cv_round(k.y) as i64);
        x >= b && x < w - b && y >= b && y < h - b
    });
}

/// `KeyPointsFilter::runByPixelsMask(keypoints, mask)`: drops, keeping the
/// order of the rest, every keypoint whose mask pixel is 0. The pixel is
/// `mask.at<uchar>((int)(y + 0.5f), (int)(x + 0.5f))`: `f32` sums truncated
/// toward zero, so not `cvRound`.
///
/// OpenCV does not bound-check that read: a column of `width` reads the
/// first pixel of the next row of its continuous buffer, which is what the
/// row-major index below reads too; a pixel outside the whole buffer (never
/// produced by a detector, whose keypoints keep off the border) drops the
/// keypoint where OpenCV would read foreign memory.
pub(crate) fn run_by_pixels_mask(keypoints: &mut Vec<KeyPoint>, mask: &GrayImage) {
    let (w, data) = (mask.width() as i64, mask.data());
    keypoints.retain(|k| {
        let (x, y) = ((k.x + 0.5) as i64, (k.y + 0.5) as i64);
        let at = y.saturating_mul(w).saturating_add(x);
        at >= 0 && (at as u64) < data.len() as u64 && data[at as usize] != 0
    });
}

/// The mask pixel under `Point(pt)`, `cvRound` of each coordinate, read as
/// [`run_by_pixels_mask`] reads (SURF's own mask loop uses this rounding).
pub(crate) fn run_by_rounded_mask(keypoints: &mut Vec<KeyPoint>, mask: &GrayImage) {
    let (w, data) = (mask.width() as i64, mask.data());
    keypoints.retain(|k| {
        let (x, y) = (cv_round(k.x) as i64, cv_round(k.y) as i64);
        let at = y.saturating_mul(w).saturating_add(x);
        at >= 0 && (at as u64) < data.len() as u64 && data[at as usize] != 0
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn kp(x: f32, y: f32, response: f32) -> KeyPoint {
        KeyPoint {
            x,
            y,
            size: 7.0,
            angle: -1.0,
            response,
            octave: 0,
            class_id: -1,
        }
    }

    #[test]
    fn ties_at_the_boundary_are_all_kept() {
        let mut k: Vec<_> = [5.0, 3.0, 3.0, 9.0, 3.0, 1.0]
            .iter()
            .map(|&r| kp(0.0, 0.0, r))
            .collect();
        retain_best(&mut k, 3);
        let mut r: Vec<f32> = k.iter().map(|k| k.response).collect();
        r.sort_by(f32::total_cmp);
        assert_eq!(r, vec![3.0, 3.0, 3.0, 5.0, 9.0]);
        retain_best(&mut k, 0);
        assert!(k.is_empty());
    }

    #[test]
    fn border_uses_rounded_positions() {
        let mut k = vec![
            kp(30.5, 40.0, 1.0),
            kp(31.5, 40.0, 1.0),
            kp(68.4, 40.0, 1.0),
            kp(68.6, 40.0, 1.0),
        ];
        run_by_image_border(&mut k, 100, 100, 31);
        // cvRound(30.5) = 30 (dropped), cvRound(31.5) = 32, 68, 69 (x < 69 fails).
        let xs: Vec<f32> = k.iter().map(|k| k.x).collect();
        assert_eq!(xs, vec![31.5, 68.4]);
        let mut k = vec![kp(31.0, 31.0, 1.0)];
        run_by_image_border(&mut k, 62, 100, 31);
        assert!(k.is_empty());
    }

    #[test]
    fn pixel_mask_truncates_half_up_sums() {
        let mut m = GrayImage::filled(4, 3, 0);
        m.data_mut()[4 + 2] = 255; // (x 2, y 1)
        m.data_mut()[8] = 1; // (x 0, y 2): any nonzero value keeps
        let mut k = vec![
            kp(1.5, 0.5, 1.0),  // (2, 1): kept
            kp(2.49, 1.4, 2.0), // (2, 1): kept
            kp(2.5, 1.0, 3.0),  // (3, 1): dropped
            kp(0.2, 2.3, 4.0),  // (0, 2): kept
            kp(3.7, 2.0, 5.0),  // (4, 2): past the buffer, dropped
        ];
        run_by_pixels_mask(&mut k, &m);
        let r: Vec<f32> = k.iter().map(|k| k.response).collect();
        assert_eq!(r, vec![1.0, 2.0, 4.0]);
        // cvRound instead: 1.5 → 2 and 0.5 → 0 (ties to even), 2.5 → 2.
        let mut k = vec![kp(1.5, 0.5, 1.0), kp(2.5, 1.0, 3.0)];
        run_by_rounded_mask(&mut k, &m);
        let r: Vec<f32> = k.iter().map(|k| k.response).collect();
        assert_eq!(r, vec![3.0]);
    }

    proptest! {
        #[test]
        fn retain_best_is_the_sorted_cut(r in proptest::collection::vec(0u8..20, 0..60), n in 0usize..70) {
            let mut k: Vec<_> = r.iter().map(|&v| kp(0.0, 0.0, v as f32)).collect();
            retain_best(&mut k, n);
            let mut got: Vec<f32> = k.iter().map(|k| k.response).collect();
            got.sort_by(f32::total_cmp);
            let mut sorted = r.clone();
            sorted.sort_unstable_by(|a, b| b.cmp(a));
            let mut expect: Vec<f32> = if n >= r.len() {
                r.iter().map(|&v| v as f32).collect()
            } else if n == 0 {
                Vec::new()
            } else {
                let cut = sorted[n - 1];
                r.iter().filter(|&&v| v >= cut).map(|&v| v as f32).collect()
            };
            expect.sort_by(f32::total_cmp);
            prop_assert_eq!(got, expect);
        }
    }
}

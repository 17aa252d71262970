//! Border extrapolation and `copyMakeBorder`, as OpenCV does them.
//!
//! # Algorithm
//! A coordinate `p` outside `[0, len)` is mapped back inside by
//! [`border_interpolate`] (OpenCV's `cv::borderInterpolate`,
//! `core/src/copy.cpp`); [`copy_make_border`] builds a larger image whose
//! extra rows and columns are filled that way (`cv::copyMakeBorder`, whose
//! `copyMakeBorder_8u` uses the same index table).
//!
//! | mode | OpenCV | pattern for `abcdefgh` |
//! |---|---|---|
//! | [`BorderMode::Reflect101`] | `BORDER_REFLECT_101` (the default) | `gfedcb|abcdefgh|gfedcba` |
//! | [`BorderMode::Reflect`] | `BORDER_REFLECT` | `fedcba|abcdefgh|hgfedcb` |
//! | [`BorderMode::Replicate`] | `BORDER_REPLICATE` | `aaaaaa|abcdefgh|hhhhhhh` |
//! | [`BorderMode::Constant`] | `BORDER_CONSTANT` | `vvvvvv|abcdefgh|vvvvvvv` |
//!
//! Reflection repeats when the border is wider than the image, exactly as
//! OpenCV's loop does; a 1-pixel-long axis reflects onto itself.

use super::GrayImage;

/// How pixels outside an image are extrapolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BorderMode {
    /// `BORDER_REFLECT_101`: mirror without repeating the edge pixel.
    Reflect101,
    /// `BORDER_REFLECT`: mirror repeating the edge pixel.
    Reflect,
    /// `BORDER_REPLICATE`: repeat the edge pixel.
    Replicate,
    /// `BORDER_CONSTANT`: a fixed value.
    Constant(u8),
}

/// `cv::borderInterpolate(p, len, mode)`: the source index for coordinate
/// `p`, or `None` for [`BorderMode::Constant`] outside the image.
///
/// # Panics
/// If `len == 0`.
pub fn border_interpolate(p: isize, len: usize, mode: BorderMode) -> Option<usize> {
    assert!(len > 0, "border_interpolate on an empty axis");
    let n = len as isize;
    if (0..n).contains(&p) {
        return Some(p as usize);
    }
    let mut p = p;
    match mode {
        BorderMode::Constant(_) => return None,
        BorderMode::Replicate => p = if p < 0 { 0 } else { n - 1 },
        BorderMode::Reflect | BorderMode::Reflect101 => {
            if n == 1 {
                return Some(0);
            }
            let delta = isize::from(mode == BorderMode::Reflect101);
            while !(0..n).contains(&p) {
                p = if p < 0 {
                    -p - 1 + delta
                } else {
                    n - 1 - (p - n) - delta
                };
            }
        }
    }
    Some(p as usize)
}

/// `cv::copyMakeBorder(src, dst, top, bottom, left, right, mode)`.
///
/// # Panics
/// If `src` has no pixels.
pub fn copy_make_border(
    src: &GrayImage,
    top: usize,
    bottom: usize,
    left: usize,
    right: usize,
    mode: BorderMode,
) -> GrayImage {
    let (w, h) = (src.width(), src.height());
    let (ow, oh) = (w + left + right, h + top + bottom);
    let fill = match mode {
        BorderMode::Constant(v) => v,
        _ => 0,
    };
    let index = |p: isize, n: usize| border_interpolate(p, n, mode);
    let left_tab: Vec<Option<usize>> = (0..left)
        .map(|x| index(x as isize - left as isize, w))
        .collect();
    let right_tab: Vec<Option<usize>> = (0..right).map(|x| index((w + x) as isize, w)).collect();
    let (left_run, right_run) = (descending_run(&left_tab), descending_run(&right_tab));
    let mut data = Vec::with_capacity(ow * oh);
    for y in 0..oh {
        match index(y as isize - top as isize, h) {
            None => data.resize(data.len() + ow, fill),
            Some(sy) => {
                let srow = src.row(sy);
                extend_side(&mut data, srow, &left_tab, left_run, fill);
                data.extend_from_slice(srow);
                extend_side(&mut data, srow, &right_tab, right_run, fill);
            }
        }
    }
    GrayImage::from_vec(ow, oh, data).expect("copy_make_border builds exactly ow × oh pixels")
}

/// `Some((lo, hi))` when `tab` is `hi, hi − 1, …, lo` (a reflected run of
/// source columns, as every reflecting border narrower than the image
/// gives), so that its pixels can be copied as one reversed slice.
fn descending_run(tab: &[Option<usize>]) -> Option<(usize, usize)> {
    let hi = (*tab.first()?)?;
    let lo = hi.checked_sub(tab.len() - 1)?;
    let run = tab.iter().enumerate().all(|(i, &t)| t == Some(hi - i));
    run.then_some((lo, hi))
}

/// Appends one side border of a row: the reversed run when the table is
/// one, else the table's pixels one by one.
fn extend_side(
    data: &mut Vec<u8>,
    srow: &[u8],
    tab: &[Option<usize>],
    run: Option<(usize, usize)>,
    fill: u8,
) {
    match run {
        Some((lo, hi)) => data.extend(srow[lo..=hi].iter().rev()),
        None => data.extend(tab.iter().map(|t| t.map_or(fill, |sx| srow[sx]))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_matches_opencv_pattern() {
        let m = BorderMode::Reflect101;
        let got: Vec<usize> = (-3..11)
            .map(|p| border_interpolate(p, 8, m).unwrap())
            .collect();
        assert_eq!(got, vec![3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 6, 5, 4]);
        // Repeated reflection when the border exceeds the length.
        assert_eq!(border_interpolate(-5, 3, m), Some(1));
        assert_eq!(border_interpolate(7, 3, m), Some(1));
        assert_eq!(border_interpolate(-4, 1, m), Some(0));
    }

    #[test]
    fn other_modes() {
        assert_eq!(border_interpolate(-2, 5, BorderMode::Reflect), Some(1));
        assert_eq!(border_interpolate(6, 5, BorderMode::Reflect), Some(3));
        assert_eq!(border_interpolate(-9, 5, BorderMode::Replicate), Some(0));
        assert_eq!(border_interpolate(9, 5, BorderMode::Replicate), Some(4));
        assert_eq!(border_interpolate(9, 5, BorderMode::Constant(7)), None);
    }

    #[test]
    fn copy_make_border_pads_each_side() {
        let src = GrayImage::from_vec(3, 2, vec![1, 2, 3, 4, 5, 6]).unwrap();
        let out = copy_make_border(&src, 1, 2, 2, 1, BorderMode::Reflect101);
        assert_eq!((out.width(), out.height()), (6, 5));
        assert_eq!(out.row(0), &[6, 5, 4, 5, 6, 5]);
        assert_eq!(out.row(1), &[3, 2, 1, 2, 3, 2]);
        assert_eq!(out.row(2), &[6, 5, 4, 5, 6, 5]);
        assert_eq!(out.row(3), &[3, 2, 1, 2, 3, 2]);
        let c = copy_make_border(&src, 1, 0, 0, 1, BorderMode::Constant(9));
        assert_eq!(c.row(0), &[9, 9, 9, 9]);
        assert_eq!(c.row(1), &[1, 2, 3, 9]);
    }

    proptest::proptest! {
        /// Every padded pixel is the source pixel `border_interpolate`
        /// names (or the constant), whichever way its row was built:
        /// reversed runs, repeated reflections on narrow images, every mode.
        #[test]
        fn copy_make_border_is_border_interpolate(
            w in 1usize..12, h in 1usize..6, l in 0usize..20, r in 0usize..20,
            t in 0usize..4, b in 0usize..4, mode in 0u8..4, seed in 0u8..255,
        ) {
            let mode = match mode {
                0 => BorderMode::Reflect101,
                1 => BorderMode::Reflect,
                2 => BorderMode::Replicate,
                _ => BorderMode::Constant(seed),
            };
            let data: Vec<u8> = (0..w * h).map(|i| (i as u8).wrapping_mul(37).wrapping_add(seed)).collect();
            let src = GrayImage::from_vec(w, h, data).unwrap();
            let out = copy_make_border(&src, t, b, l, r, mode);
            for y in 0..h + t + b {
                for x in 0..w + l + r {
                    let sy = border_interpolate(y as isize - t as isize, h, mode);
                    let sx = border_interpolate(x as isize - l as isize, w, mode);
                    let want = match (sy, sx) {
                        (Some(sy), Some(sx)) => src.row(sy)[sx],
                        _ => seed,
                    };
                    proptest::prop_assert_eq!(out.row(y)[x], want, "({}, {})", x, y);
                }
            }
        }
    }
}

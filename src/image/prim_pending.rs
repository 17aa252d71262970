//! Stand-ins for the shared primitives that the `prim` branch is adding to
//! `src/image/` (`filter_f32::sep_filter2d`, `deriv::scharr`,
//! `resize::resize_area_f32`, `solve::solve_2x2`), written only so that the
//! AKAZE module can be developed and checked against OpenCV before those land.
//! AKAZE calls them through the same names; this file is deleted when `main`
//! gains the real ones.
//!
//! # Algorithm (OpenCV 4.10)
//! - `sepFilter2D` on `CV_32F` (`imgproc/src/filter.simd.hpp`): the row pass
//!   uses the folded small-kernel formulas for symmetric and antisymmetric
//!   kernels of length ≤ 5 (`SymmRowSmallFilter`), otherwise `Σₖ kₖ·S(x−r+k)`
//!   in increasing `k` (`RowFilter`); the column pass folds symmetric and
//!   antisymmetric kernels (`SymmColumnFilter`, `SymmColumnSmallFilter` for
//!   length 3), otherwise sums in order (`ColumnFilter`).
//! - `resize(…, INTER_AREA)` on `CV_32F` (`imgproc/src/resize.cpp`): an exact
//!   halving averages each 2×2 block as `((a+b)+(c+d))·0.25` in the vector
//!   part of a row and `(((a+b)+c)+d)·0.25` in its scalar tail; other ratios
//!   use the weight tables of `computeResizeAreaTab`.
//! - `solve(A, b, x, DECOMP_LU)` for a 2×2 `float` system
//!   (`core/src/lapack.cpp:1067`): Cramer's rule in double.

use super::border::{border_interpolate, BorderMode};
use super::float::FloatImage;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Symmetry {
    Symmetric,
    Antisymmetric,
    General,
}

fn symmetry(k: &[f32]) -> Symmetry {
    let n = k.len();
    if n % 2 == 1 && (0..n).all(|i| k[i] == k[n - 1 - i]) {
        Symmetry::Symmetric
    } else if n % 2 == 1 && (0..n).all(|i| k[i] == -k[n - 1 - i]) {
        Symmetry::Antisymmetric
    } else {
        Symmetry::General
    }
}

fn row_value(ext: &[f32], x: usize, k: &[f32], sym: Symmetry) -> f32 {
    let n = k.len();
    let r = n / 2;
    let c = x + r;
    match sym {
        Symmetry::Symmetric if n <= 5 => {
            let kc = &k[r..];
            let mut s = ext[c] * kc[0];
            for j in 1..=r {
                s += (ext[c - j] + ext[c + j]) * kc[j];
            }
            s
        }
        Symmetry::Antisymmetric if n <= 5 => {
            let kc = &k[r..];
            if n == 3 && kc[0] == 0.0 && kc[1] == 1.0 {
                return ext[c + 1] - ext[c - 1];
            }
            let mut s = (ext[c + 1] - ext[c - 1]) * kc[1];
            for j in 2..=r {
                s += (ext[c + j] - ext[c - j]) * kc[j];
            }
            s
        }
        _ => {
            let mut s = ext[x] * k[0];
            for (i, &ki) in k.iter().enumerate().skip(1) {
                s += ext[x + i] * ki;
            }
            s
        }
    }
}

/// `cv::sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1,-1), 0, border)`.
///
/// # Panics
/// If a kernel is empty or `border` is `Constant`.
pub fn sep_filter2d(src: &FloatImage, kx: &[f32], ky: &[f32], border: BorderMode) -> FloatImage {
    assert!(!kx.is_empty() && !ky.is_empty());
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return src.clone();
    }
    let rx = kx.len() / 2;
    let symx = symmetry(kx);
    let mut rows = vec![0.0f32; w * h];
    let mut ext = vec![0.0f32; w + kx.len() - 1];
    for y in 0..h {
        let s = src.row(y);
        for (i, e) in ext.iter_mut().enumerate() {
            *e = s[border_interpolate(i as isize - rx as isize, w, border)
                .expect("no constant border")];
        }
        for x in 0..w {
            rows[y * w + x] = row_value(&ext, x, kx, symx);
        }
    }
    let ry = ky.len() / 2;
    let symy = symmetry(ky);
    let n = ky.len();
    let mut out = FloatImage::filled(w, h, 0.0);
    let at = |yy: isize, x: usize| rows[border_interpolate(yy, h, border).unwrap() * w + x];
    for y in 0..h {
        let yi = y as isize;
        let dst = out.row_mut(y);
        for (x, d) in dst.iter_mut().enumerate() {
            *d = match symy {
                Symmetry::Symmetric if n == 3 => {
                    (at(yi - 1, x) + at(yi + 1, x)) * ky[2] + at(yi, x) * ky[1] + 0.0
                }
                Symmetry::Symmetric => {
                    let kc = &ky[ry..];
                    let mut s = kc[0] * at(yi, x) + 0.0;
                    for j in 1..=ry {
                        s += kc[j] * (at(yi + j as isize, x) + at(yi - j as isize, x));
                    }
                    s
                }
                Symmetry::Antisymmetric if n == 3 && ky[1] == 0.0 && ky[2].abs() == 1.0 => {
                    let (a, b) = (at(yi + 1, x), at(yi - 1, x));
                    if ky[2] > 0.0 {
                        a - b + 0.0
                    } else {
                        b - a + 0.0
                    }
                }
                Symmetry::Antisymmetric if n == 3 => (at(yi + 1, x) - at(yi - 1, x)) * ky[2] + 0.0,
                Symmetry::Antisymmetric => {
                    let kc = &ky[ry..];
                    let mut s = 0.0f32;
                    for j in 1..=ry {
                        s += kc[j] * (at(yi + j as isize, x) - at(yi - j as isize, x));
                    }
                    s
                }
                Symmetry::General => {
                    let mut s = ky[0] * at(yi - ry as isize, x);
                    for (i, &ki) in ky.iter().enumerate().skip(1) {
                        s += ki * at(yi - ry as isize + i as isize, x);
                    }
                    s
                }
            };
        }
    }
    out
}

/// `cv::Scharr(src, dst, CV_32F, dx, dy, 1, 0, BORDER_DEFAULT)`.
pub fn scharr_f32(src: &FloatImage, dx: bool) -> FloatImage {
    let d = [-1.0f32, 0.0, 1.0];
    let s = [3.0f32, 10.0, 3.0];
    if dx {
        sep_filter2d(src, &d, &s, BorderMode::Reflect101)
    } else {
        sep_filter2d(src, &s, &d, BorderMode::Reflect101)
    }
}

struct Alpha {
    di: usize,
    si: usize,
    alpha: f32,
}

fn area_tab(ssize: usize, dsize: usize, scale: f64) -> Vec<Alpha> {
    let mut tab = Vec::new();
    for dx in 0..dsize {
        let fsx1 = dx as f64 * scale;
        let fsx2 = fsx1 + scale;
        let cell = scale.min(ssize as f64 - fsx1);
        let mut sx2 = fsx2.floor() as i64;
        let mut sx1 = fsx1.ceil() as i64;
        sx2 = sx2.min(ssize as i64 - 1);
        sx1 = sx1.min(sx2);
        if sx1 as f64 - fsx1 > 1e-3 {
            tab.push(Alpha {
                di: dx,
                si: (sx1 - 1) as usize,
                alpha: ((sx1 as f64 - fsx1) / cell) as f32,
            });
        }
        for sx in sx1..sx2 {
            tab.push(Alpha {
                di: dx,
                si: sx as usize,
                alpha: (1.0 / cell) as f32,
            });
        }
        if fsx2 - sx2 as f64 > 1e-3 {
            tab.push(Alpha {
                di: dx,
                si: sx2 as usize,
                alpha: ((fsx2 - sx2 as f64).min(1.0).min(cell) / cell) as f32,
            });
        }
    }
    tab
}

/// `cv::resize(src, dst, Size(w, h), 0, 0, INTER_AREA)` on `f32`, for
/// reductions.
pub fn resize_area_f32(src: &FloatImage, w: usize, h: usize) -> FloatImage {
    let (sw, sh) = (src.width(), src.height());
    let mut out = FloatImage::filled(w, h, 0.0);
    if sw == 2 * w && sh == 2 * h {
        let vec_end = w / 4 * 4;
        for y in 0..h {
            let (r0, r1) = (src.row(2 * y), src.row(2 * y + 1));
            let d = out.row_mut(y);
            for x in 0..w {
                let (a, b, c, e) = (r0[2 * x], r0[2 * x + 1], r1[2 * x], r1[2 * x + 1]);
                d[x] = if x < vec_end {
                    ((a + b) + (c + e)) * 0.25
                } else {
                    (0.0 + a + b + c + e) * 0.25
                };
            }
        }
        return out;
    }
    let scale_x = 1.0 / (w as f64 / sw as f64);
    let scale_y = 1.0 / (h as f64 / sh as f64);
    let xtab = area_tab(sw, w, scale_x);
    let ytab = area_tab(sh, h, scale_y);
    let mut buf = vec![0.0f32; w];
    let mut sum = vec![0.0f32; w];
    let mut prev_dy = ytab[0].di;
    for t in &ytab {
        let s = src.row(t.si);
        buf.iter_mut().for_each(|b| *b = 0.0);
        for a in &xtab {
            buf[a.di] += s[a.si] * a.alpha;
        }
        if t.di != prev_dy {
            out.row_mut(prev_dy).copy_from_slice(&sum);
            for (s, &b) in sum.iter_mut().zip(&buf) {
                *s = b * t.alpha;
            }
            prev_dy = t.di;
        } else {
            for (s, &b) in sum.iter_mut().zip(&buf) {
                *s += b * t.alpha;
            }
        }
    }
    out.row_mut(prev_dy).copy_from_slice(&sum);
    out
}

/// `cv::solve(A, b, x, DECOMP_LU)` for `A = [[a, b], [c, d]]` in `float`:
/// `None` when the determinant (in double) is zero.
pub fn solve_2x2(m: [[f32; 2]; 2], rhs: [f32; 2]) -> Option<[f32; 2]> {
    let det = f64::from(m[0][0]) * f64::from(m[1][1]) - f64::from(m[0][1]) * f64::from(m[1][0]);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let x0 = ((f64::from(rhs[0]) * f64::from(m[1][1]) - f64::from(rhs[1]) * f64::from(m[0][1]))
        * inv) as f32;
    let x1 = ((f64::from(rhs[1]) * f64::from(m[0][0]) - f64::from(rhs[0]) * f64::from(m[1][0]))
        * inv) as f32;
    Some([x0, x1])
}

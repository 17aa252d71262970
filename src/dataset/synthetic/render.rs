//! Rendering primitives of the synthetic generator: the pinhole camera, the
//! plane-induced homography, mirrored bilinear sampling and supersampled
//! frame rendering (the maths is in the [parent module's docs](super)).

use crate::image::GrayImage;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// A pinhole camera without distortion. Pixel `(u, v)` has its centre at
/// integer coordinates, u to the right, v down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Focal length, pixels.
    pub focal: f64,
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
}

/// V4RL's synthetic camera: 752×480, f = 455 px, principal point (376.5, 240.5).
pub const V4RL_CAMERA: Camera = Camera {
    width: 752,
    height: 480,
    focal: 455.0,
    cx: 376.5,
    cy: 240.5,
};

impl Camera {
    /// The same camera at half resolution (pixel-centre exact; see the module docs).
    pub fn half(&self) -> Camera {
        Camera {
            width: self.width / 2,
            height: self.height / 2,
            focal: self.focal / 2.0,
            cx: (self.cx + 0.5) / 2.0 - 0.5,
            cy: (self.cy + 0.5) / 2.0 - 0.5,
        }
    }

    /// The same camera at `width × height` pixels: focal length and
    /// principal point scaled by `width / self.width` (pixel-centre exact,
    /// as [`Camera::half`]), the principal point's row by
    /// `height / self.height`, so another aspect ratio keeps the horizontal
    /// field of view and square pixels.
    pub fn resized(&self, width: usize, height: usize) -> Camera {
        let (sx, sy) = (
            width as f64 / self.width as f64,
            height as f64 / self.height as f64,
        );
        Camera {
            width,
            height,
            focal: self.focal * sx,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
        }
    }

    fn matrix(&self) -> DMat3 {
        DMat3::from_cols(
            DVec3::new(self.focal, 0.0, 0.0),
            DVec3::new(0.0, self.focal, 0.0),
            DVec3::new(self.cx, self.cy, 1.0),
        )
    }
}

/// Where one frame looks: its optical axis meets the plane at column `hit`, yawed by `yaw_deg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Strip column (plane X) of the optical-axis hit, strip pixels.
    pub hit: f64,
    /// Yaw towards the direction of travel, degrees.
    pub yaw_deg: f64,
}

/// The plane-induced homography from strip pixels to frame pixels for `pose`.
pub(super) fn homography(
    camera: &Camera,
    pose: &Pose,
    distance: f64,
    strip_height: usize,
) -> DMat3 {
    let (sin, cos) = libm::sincos(pose.yaw_deg.to_radians());
    let r_cw = DMat3::from_cols(
        DVec3::new(cos, 0.0, -sin),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(sin, 0.0, cos),
    );
    let r = r_cw.transpose();
    let centre = DVec3::new(pose.hit - distance * (sin / cos), 0.0, 0.0);
    let t = -(r * centre);
    let n = DVec3::new(0.0, 0.0, -1.0);
    let t_nt = DMat3::from_cols(t * n.x, t * n.y, t * n.z);
    let plane = r - t_nt * (1.0 / distance);
    let r0 = (strip_height as f64 - 1.0) / 2.0;
    let k_s = DMat3::from_cols(
        DVec3::new(distance, 0.0, 0.0),
        DVec3::new(0.0, distance, 0.0),
        DVec3::new(0.0, r0, 1.0),
    );
    camera.matrix() * plane * k_s.inverse()
}

/// Mirror index into `0..n` (reflect without repeating the edge pixel's neighbour twice).
pub(super) fn reflect(i: i64, n: usize) -> usize {
    let n = n as i64;
    if n == 1 {
        return 0;
    }
    let period = 2 * n - 2;
    let m = i.rem_euclid(period);
    (if m < n { m } else { period - m }) as usize
}

pub(super) fn bilinear(img: &GrayImage, x: f64, y: f64) -> f64 {
    let x0 = x.floor();
    let y0 = y.floor();
    let fx = x - x0;
    let fy = y - y0;
    let (w, h) = (img.width(), img.height());
    let xa = reflect(x0 as i64, w);
    let xb = reflect(x0 as i64 + 1, w);
    let ya = reflect(y0 as i64, h);
    let yb = reflect(y0 as i64 + 1, h);
    let p = |x: usize, y: usize| f64::from(img.get(x, y));
    let top = p(xa, ya) * (1.0 - fx) + p(xb, ya) * fx;
    let bottom = p(xa, yb) * (1.0 - fx) + p(xb, yb) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Renders one frame: each pixel the mean of `supersample²` bilinear strip samples.
pub(super) fn render(
    strip: &GrayImage,
    camera: &Camera,
    h_inv: &DMat3,
    supersample: usize,
) -> GrayImage {
    let (w, h) = (camera.width, camera.height);
    let mut data = vec![0u8; w * h];
    let n = supersample as f64;
    let offsets: Vec<f64> = (0..supersample)
        .map(|k| (k as f64 + 0.5) / n - 0.5)
        .collect();
    let weight = 1.0 / (n * n);
    data.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, out) in row.iter_mut().enumerate() {
            let mut sum = 0.0;
            for &dy in &offsets {
                for &dx in &offsets {
                    let p = *h_inv * DVec3::new(u as f64 + dx, v as f64 + dy, 1.0);
                    sum += bilinear(strip, p.x / p.z, p.y / p.z);
                }
            }
            *out = (sum * weight + 0.5).floor().clamp(0.0, 255.0) as u8;
        }
    });
    GrayImage::from_vec(w, h, data).expect("buffer sized width × height")
}

/// Resizes `img` to `height` rows (aspect kept), bilinear with pixel centres aligned.
pub(super) fn resize_to_height(img: &GrayImage, height: usize) -> GrayImage {
    let scale = img.height() as f64 / height as f64;
    let width = ((img.width() as f64 / scale).round() as usize).max(1);
    let sx = img.width() as f64 / width as f64;
    let mut data = Vec::with_capacity(width * height);
    for y in 0..height {
        let fy = ((y as f64 + 0.5) * scale - 0.5).clamp(0.0, img.height() as f64 - 1.0);
        for x in 0..width {
            let fx = ((x as f64 + 0.5) * sx - 0.5).clamp(0.0, img.width() as f64 - 1.0);
            data.push((bilinear(img, fx, fy) + 0.5).floor() as u8);
        }
    }
    GrayImage::from_vec(width, height, data).expect("buffer sized width × height")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin of [`homography`]⁻¹: cast the pixel's ray and intersect it with the plane.
    fn ray_cast(
        camera: &Camera,
        pose: &Pose,
        d: f64,
        strip_height: usize,
        u: f64,
        v: f64,
    ) -> (f64, f64) {
        let (sin, cos) = libm::sincos(pose.yaw_deg.to_radians());
        let xc = (u - camera.cx) / camera.focal;
        let yc = (v - camera.cy) / camera.focal;
        let dir = (cos * xc + sin, yc, -sin * xc + cos);
        let centre_x = pose.hit - d * sin / cos;
        let t = d / dir.2;
        (
            centre_x + t * dir.0,
            t * dir.1 + (strip_height as f64 - 1.0) / 2.0,
        )
    }

    proptest! {
        #[test]
        fn homography_equals_ray_casting(
            hit in 0.0f64..3000.0, yaw in -45.0f64..45.0, d in 50.0f64..800.0,
            u in 0.0f64..751.0, v in 0.0f64..479.0,
        ) {
            let pose = Pose { hit, yaw_deg: yaw };
            let h_inv = homography(&V4RL_CAMERA, &pose, d, 480).inverse();
            let p = h_inv * DVec3::new(u, v, 1.0);
            let (x, y) = ray_cast(&V4RL_CAMERA, &pose, d, 480, u, v);
            prop_assert!((p.x / p.z - x).abs() < 1e-6 * (1.0 + x.abs()), "{} vs {}", p.x / p.z, x);
            prop_assert!((p.y / p.z - y).abs() < 1e-6 * (1.0 + y.abs()), "{} vs {}", p.y / p.z, y);
        }

        #[test]
        fn reflect_stays_in_range(i in -10_000i64..10_000, n in 1usize..50) {
            prop_assert!(reflect(i, n) < n);
        }
    }

    #[test]
    fn optical_axis_meets_the_plane_at_the_hit() {
        for yaw in [0.0, 15.0, 45.0] {
            let pose = Pose {
                hit: 1234.5,
                yaw_deg: yaw,
            };
            let h = homography(&V4RL_CAMERA, &pose, 360.0, 480);
            let p = h * DVec3::new(1234.5, 239.5, 1.0);
            assert!((p.x / p.z - V4RL_CAMERA.cx).abs() < 1e-9);
            assert!((p.y / p.z - V4RL_CAMERA.cy).abs() < 1e-9);
        }
    }

    #[test]
    fn half_camera_is_pixel_centre_exact() {
        let half = V4RL_CAMERA.half();
        assert_eq!((half.width, half.height, half.focal), (376, 240, 227.5));
        assert_eq!((half.cx, half.cy), (188.0, 120.0));
    }

    #[test]
    fn reflection_mirrors_without_repeating_the_edge() {
        let got: Vec<usize> = (-3..7).map(|i| reflect(i, 4)).collect();
        assert_eq!(got, vec![3, 2, 1, 0, 1, 2, 3, 2, 1, 0]);
    }
}

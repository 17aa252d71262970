//! What every stage of AKAZE shares: an evolution level (`MEvolution`),
//! the buffers a detector keeps between images, and the Scharr derivative
//! rows that the contrast factor and the conductivity both take.
//!
//! A leaf of the AKAZE modules: [`scale_space`](super::scale_space) builds
//! the levels, the later stages read them, and none of them is imported
//! here.

use crate::image::border::BorderMode;
use crate::image::float::FloatImage;
use crate::image::sep_filter_sparse::SparseRows;
use std::sync::{Mutex, PoisonError};

/// Scharr's difference kernel (`getScharrKernels`, order 1, unnormalised).
const SCHARR_DIFF: [f32; 3] = [-1.0, 0.0, 1.0];
/// Scharr's smoothing kernel (order 0, unnormalised, as `cv::Scharr` uses it).
const SCHARR_SMOOTH: [f32; 3] = [3.0, 10.0, 3.0];
/// One evolution level (`MEvolution`): the diffused image `lt`, the
/// scaled first derivatives `lx`, `ly` and the response `ldet`.
pub struct Level {
    /// Level width, pixels.
    pub width: usize,
    /// Level height, pixels.
    pub height: usize,
    /// The level's scale σ in input pixels.
    pub esigma: f32,
    /// The derivative scale in level pixels.
    pub sigma_size: usize,
    /// Octave index.
    pub octave: usize,
    /// `2ᵒ`.
    pub octave_ratio: f32,
    /// Detector border, level pixels.
    pub border: usize,
    /// `Lt`: the evolution image (intensity 0..1).
    pub lt: FloatImage,
    /// `Lx`: first x derivative at `sigma_size` (of `L_σ`).
    pub lx: FloatImage,
    /// `Ly`: first y derivative at `sigma_size`.
    pub ly: FloatImage,
    /// `Ldet`: the scale-normalised Hessian determinant.
    pub ldet: FloatImage,
}

/// `Scharr(src, CV_32F, 1, 0)` and `Scharr(src, CV_32F, 0, 1)` (scale 1,
/// `BORDER_DEFAULT`) of the row-major `(data, w, h)` image `src`, as row
/// streams from row `y0`: `sepFilter2D` with Scharr's kernels, as
/// `cv::Scharr` runs it (`image::deriv::scharr_f32` gives the same bits).
pub(crate) fn scharr_rows(
    src: (&[f32], usize, usize),
    y0: usize,
) -> (SparseRows<'_>, SparseRows<'_>) {
    let (d, s) = (SCHARR_DIFF, SCHARR_SMOOTH);
    let f = |kx: &[f32], ky: &[f32]| {
        SparseRows::new(src, kx, ky, BorderMode::Reflect101, y0).expect("a non-empty image")
    };
    (f(&d, &s), f(&s, &d))
}

/// The image buffers of finished scale spaces, for the next one to reuse.
///
/// A scale space holds about `85·W·H` bytes of images (`Lt`, `Lx`, `Ly`,
/// `Ldet` of every level) and `12·W·H` of scratch. Fresh memory of that
/// size is mapped and zeroed by the kernel page by page on every image (and
/// the C allocator returns it to the system when the scale space is freed),
/// which cost a quarter of the time on 320×240 images; an [`Akaze`](super::Akaze)
/// therefore keeps the buffers of its last scale space and hands them to
/// the next one (buffers are matched by length, so images of another size
/// allocate anew and evict the old buffers). At most one scale space's
/// buffers are kept; every pixel of a reused buffer is overwritten, so
/// reuse changes no output.
///
/// A pool made by [`BufferPool::disabled`] keeps nothing: every scale space
/// allocates its own buffers and frees them when done, so an idle detector
/// holds no image memory (for small-memory targets, at the cost of that
/// time; [`Akaze::with_buffer_pool`](super::Akaze::with_buffer_pool)).
pub struct BufferPool {
    kept: Mutex<Vec<Vec<f32>>>,
    enabled: bool,
}

impl Default for BufferPool {
    /// An empty pool that keeps buffers.
    fn default() -> Self {
        BufferPool {
            kept: Mutex::new(Vec::new()),
            enabled: true,
        }
    }
}

impl BufferPool {
    /// A pool that keeps no buffer between scale spaces.
    pub fn disabled() -> Self {
        BufferPool {
            enabled: false,
            ..BufferPool::default()
        }
    }

    /// `true` unless made by [`BufferPool::disabled`].
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Vec<f32>>> {
        self.kept.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// A buffer of `n` values, reused when one of that length is kept (its
    /// contents are stale: callers overwrite every value).
    pub(crate) fn take(&self, n: usize) -> Vec<f32> {
        let mut pool = self.lock();
        match pool.iter().rposition(|v| v.len() == n) {
            Some(i) => pool.swap_remove(i),
            None => {
                drop(pool);
                vec![0.0f32; n]
            }
        }
    }

    /// Keeps `buffers` for the next scale space, and at most `keep` buffers
    /// in all (the oldest are dropped).
    pub(crate) fn give(&self, buffers: impl IntoIterator<Item = Vec<f32>>, keep: usize) {
        if !self.enabled {
            return;
        }
        let mut pool = self.lock();
        pool.extend(buffers);
        let excess = pool.len().saturating_sub(keep);
        pool.drain(..excess);
    }

    /// Keeps the images of `levels` (see [`give`](Self::give)), and at
    /// most one scale space's buffers in all.
    pub(crate) fn recycle(&self, levels: Vec<Level>) {
        let keep = IMAGES_PER_LEVEL * levels.len() + SCRATCH_IMAGES;
        self.give(
            levels
                .into_iter()
                .flat_map(|l| [l.lt, l.lx, l.ly, l.ldet].map(FloatImage::into_vec)),
            keep,
        );
    }
}

impl Clone for BufferPool {
    /// An empty pool of the same kind: buffers are not shared between
    /// detectors.
    fn clone(&self) -> Self {
        BufferPool {
            enabled: self.enabled,
            ..BufferPool::default()
        }
    }
}

impl std::fmt::Debug for BufferPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.enabled {
            write!(f, "BufferPool({} buffers)", self.lock().len())
        } else {
            write!(f, "BufferPool(disabled)")
        }
    }
}

/// Images kept per level: `Lt`, `Lx`, `Ly`, `Ldet`.
const IMAGES_PER_LEVEL: usize = 4;
/// Scratch images of the construction: `L_σ`, the conductivity, the FED scratch.
const SCRATCH_IMAGES: usize = 3;

//! `vpr._vpr`: the compiled half of the `vpr` Python package.
//!
//! The Python half (`python/vpr/__init__.py`) gives every detector cv2's
//! factory, keyword names, getters and setters; this module does the work:
//! - [`PyKeyPoint`] is `cv2.KeyPoint` (same fields, same types);
//! - [`Feature2D`] wraps one registry detector (built from a vpr detector
//!   spec) and implements cv2's `detect`, `compute` and `detectAndCompute`
//!   on numpy arrays, with the GIL released while the detector runs;
//! - [`Vocabulary`], [`Map`], [`vlad`] are the VPR pipeline, reading and
//!   writing the CLI's vocabulary and map files;
//! - `setNumThreads` / `getNumThreads` mirror cv2's, over a rayon pool.
//!
//! Input arrays are checked here (dtype, shape, mask size) so that nothing
//! reaches the library that could make it fail other than with an error.

use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::cell::RefCell;
use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use vpr::features::{Descriptors, Detector, KeyPoint};
use vpr::image::GrayImage;

pyo3::create_exception!(
    _vpr,
    error,
    PyException,
    "A vpr library failure (the counterpart of cv2.error)."
);

fn vpr_err(e: vpr::Error) -> PyErr {
    error::new_err(e.to_string())
}

// ---------------------------------------------------------------- threads

/// `setNumThreads`' setting: `< 0` is the default (rayon's global pool, all
/// cores); `n ≥ 1` gives every calling thread a pool of `n` threads of its
/// own (`0` counts as 1, cv2's "sequential"). Per-caller pools are what
/// lets a thread pool of Python callers scale: one shared pool would queue
/// their calls one behind the other.
static THREADS: AtomicI64 = AtomicI64::new(-1);
/// Bumped by every `setNumThreads`, so cached per-thread pools are rebuilt.
static GENERATION: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static LOCAL_POOL: RefCell<Option<(u64, Arc<rayon::ThreadPool>)>> = const { RefCell::new(None) };
}

/// The calling thread's pool under the current setting (`None`: global).
fn local_pool() -> Result<Option<Arc<rayon::ThreadPool>>, String> {
    let n = THREADS.load(Ordering::SeqCst);
    if n < 0 {
        return Ok(None);
    }
    let generation = GENERATION.load(Ordering::SeqCst);
    LOCAL_POOL.with(|cell| {
        let mut cell = cell.borrow_mut();
        if let Some((g, p)) = cell.as_ref() {
            if *g == generation {
                return Ok(Some(p.clone()));
            }
        }
        let threads = n.clamp(1, 1024) as usize;
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| format!("cannot start {threads} threads: {e}"))?;
        let p = Arc::new(p);
        *cell = Some((generation, p.clone()));
        Ok(Some(p))
    })
}

/// Runs `f` with the GIL released, in the pool `setNumThreads` chose.
fn run_detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> vpr::Result<T> + Send) -> PyResult<T> {
    py.allow_threads(move || match local_pool() {
        Ok(Some(p)) => p.install(f).map_err(|e| e.to_string()),
        Ok(None) => f().map_err(|e| e.to_string()),
        Err(e) => Err(e),
    })
    .map_err(error::new_err)
}

/// `cv2.setNumThreads(n)`: up to `n > 0` threads per call, `0` runs each
/// call on one thread, `n < 0` restores the default (all cores).
#[pyfunction]
#[pyo3(name = "setNumThreads")]
fn set_num_threads(n: i64) {
    THREADS.store(if n < 0 { -1 } else { n.max(1) }, Ordering::SeqCst);
    GENERATION.fetch_add(1, Ordering::SeqCst);
}

/// `cv2.getNumThreads()`: the threads one call may use.
#[pyfunction]
#[pyo3(name = "getNumThreads")]
fn get_num_threads() -> usize {
    match THREADS.load(Ordering::SeqCst) {
        n if n < 0 => rayon::current_num_threads(),
        n => n as usize,
    }
}

// ------------------------------------------------------------------ input

/// The dtype name and shape of `obj`, or a `TypeError` if it is no numpy array.
fn array_info<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    obj.downcast::<PyUntypedArray>().cloned().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a numpy array, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().to_string()
}

/// An 8-bit image as a [`GrayImage`]: a 2-D array (or `H×W×1`) as it is, a
/// `H×W×3` BGR or `H×W×4` BGRA array by cv2's `COLOR_BGR2GRAY` rule (what
/// cv2's detectors do to colour input). A C-contiguous gray array is one
/// block copy; any other layout is gathered element by element.
fn gray_image(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<GrayImage> {
    let info = array_info(obj, what)?;
    let a = obj.downcast::<PyArrayDyn<u8>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be uint8 (8-bit, as cv2's detectors need), got {}",
            dtype_name(&info)
        ))
    })?;
    let ro = a.readonly();
    let v = ro.as_array();
    let shape = v.shape().to_vec();
    let channels = match shape.len() {
        2 => 1,
        3 if matches!(shape[2], 1 | 3 | 4) => shape[2],
        _ => {
            return Err(PyValueError::new_err(format!(
                "{what} must be H×W (gray), H×W×3 (BGR) or H×W×4 (BGRA), got shape {shape:?}"
            )))
        }
    };
    let (h, w) = (shape[0], shape[1]);
    let data: Vec<u8> = if channels == 1 {
        match v.as_slice() {
            Some(s) => s.to_vec(),
            None => v.iter().copied().collect(),
        }
    } else {
        let v3 = v
            .into_dimensionality::<numpy::ndarray::Ix3>()
            .expect("three dimensions checked");
        let mut out = Vec::with_capacity(h * w);
        for y in 0..h {
            for x in 0..w {
                let (b, g, r) = (v3[[y, x, 0]], v3[[y, x, 1]], v3[[y, x, 2]]);
                out.push(vpr::image::rgb_to_gray(r, g, b));
            }
        }
        out
    };
    GrayImage::from_vec(w, h, data).map_err(vpr_err)
}

/// A detection mask for an image of `w × h`: `None`, or a uint8 array of
/// that size (cv2 requires `CV_8UC1` of the image's size).
fn mask_image(obj: Option<&Bound<'_, PyAny>>, w: usize, h: usize) -> PyResult<Option<GrayImage>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let info = array_info(obj, "mask")?;
    let shape = info.shape().to_vec();
    if info.ndim() != 2 && !(info.ndim() == 3 && shape[2] == 1) {
        return Err(PyValueError::new_err(format!(
            "mask must be a single-channel H×W array, got shape {shape:?}"
        )));
    }
    let m = gray_image(obj, "mask")?;
    if (m.width(), m.height()) != (w, h) {
        return Err(PyValueError::new_err(format!(
            "mask is {}×{} (H×W) but the image is {h}×{w}; a mask must have the image's size",
            m.height(),
            m.width()
        )));
    }
    Ok(Some(m))
}

// --------------------------------------------------------------- KeyPoint

/// `cv2.KeyPoint`: a keypoint with `pt`, `size`, `angle`, `response`,
/// `octave` and `class_id`, stored in cv2's types (`float` fields are
/// 32-bit, as in C++).
#[pyclass(module = "vpr", name = "KeyPoint")]
#[derive(Clone, Copy)]
struct PyKeyPoint(KeyPoint);

#[pymethods]
impl PyKeyPoint {
    /// `cv2.KeyPoint(x, y, size, angle=-1, response=0, octave=0, class_id=-1)`.
    #[new]
    #[pyo3(signature = (x=0.0, y=0.0, size=0.0, angle=-1.0, response=0.0, octave=0, class_id=-1))]
    fn new(
        x: f32,
        y: f32,
        size: f32,
        angle: f32,
        response: f32,
        octave: i32,
        class_id: i32,
    ) -> Self {
        PyKeyPoint(KeyPoint {
            x,
            y,
            size,
            angle,
            response,
            octave,
            class_id,
        })
    }

    /// The centre `(x, y)` in pixels.
    #[getter]
    fn pt(&self) -> (f32, f32) {
        (self.0.x, self.0.y)
    }
    #[setter]
    fn set_pt(&mut self, pt: (f32, f32)) {
        (self.0.x, self.0.y) = pt;
    }
    /// Diameter of the meaningful neighbourhood.
    #[getter]
    fn size(&self) -> f32 {
        self.0.size
    }
    #[setter]
    fn set_size(&mut self, v: f32) {
        self.0.size = v;
    }
    /// Orientation in degrees, or -1.
    #[getter]
    fn angle(&self) -> f32 {
        self.0.angle
    }
    #[setter]
    fn set_angle(&mut self, v: f32) {
        self.0.angle = v;
    }
    /// Detector response.
    #[getter]
    fn response(&self) -> f32 {
        self.0.response
    }
    #[setter]
    fn set_response(&mut self, v: f32) {
        self.0.response = v;
    }
    /// Octave (detector-specific encoding, as in OpenCV).
    #[getter]
    fn octave(&self) -> i32 {
        self.0.octave
    }
    #[setter]
    fn set_octave(&mut self, v: i32) {
        self.0.octave = v;
    }
    /// Object class, or -1.
    #[getter]
    fn class_id(&self) -> i32 {
        self.0.class_id
    }
    #[setter]
    fn set_class_id(&mut self, v: i32) {
        self.0.class_id = v;
    }

    /// The same keypoint as a `cv2.KeyPoint` (needs cv2 importable).
    // The name for it; pyo3 methods take `&self`.
    #[allow(clippy::wrong_self_convention)]
    fn to_cv2<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let k = &self.0;
        py.import("cv2")?
            .getattr("KeyPoint")?
            .call1((k.x, k.y, k.size, k.angle, k.response, k.octave, k.class_id))
    }

    /// A `vpr.KeyPoint` from a `cv2.KeyPoint` (or any object with its fields).
    #[staticmethod]
    fn from_cv2(kp: &Bound<'_, PyAny>) -> PyResult<Self> {
        keypoint_of(kp).map(PyKeyPoint)
    }

    fn __repr__(&self) -> String {
        let k = &self.0;
        format!(
            "KeyPoint(pt=({}, {}), size={}, angle={}, response={}, octave={}, class_id={})",
            k.x, k.y, k.size, k.angle, k.response, k.octave, k.class_id
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .downcast::<PyKeyPoint>()
            .map(|o| o.borrow().0 == self.0)
            .unwrap_or(false)
    }
}

/// A keypoint from a `vpr.KeyPoint` or anything with cv2.KeyPoint's fields.
fn keypoint_of(obj: &Bound<'_, PyAny>) -> PyResult<KeyPoint> {
    if let Ok(k) = obj.downcast::<PyKeyPoint>() {
        return Ok(k.borrow().0);
    }
    let field = |name: &str| {
        obj.getattr(name).map_err(|_| {
            PyTypeError::new_err(format!(
                "keypoints must be vpr.KeyPoint or cv2.KeyPoint; an element has no `{name}`"
            ))
        })
    };
    let (x, y): (f32, f32) = field("pt")?.extract()?;
    Ok(KeyPoint {
        x,
        y,
        size: field("size")?.extract()?,
        angle: field("angle")?.extract()?,
        response: field("response")?.extract()?,
        octave: field("octave")?.extract()?,
        class_id: field("class_id")?.extract()?,
    })
}

fn keypoint_tuple<'py>(py: Python<'py>, kps: &[KeyPoint]) -> PyResult<Bound<'py, PyTuple>> {
    let objs = kps
        .iter()
        .map(|&k| Bound::new(py, PyKeyPoint(k)))
        .collect::<PyResult<Vec<_>>>()?;
    PyTuple::new(py, objs)
}

/// Descriptors as cv2 returns them: `uint8` or `float32` of shape
/// `(N, cols)` (the buffer moves into numpy, no copy), `None` when empty.
fn descriptor_array<'py>(py: Python<'py>, d: Descriptors) -> PyResult<Bound<'py, PyAny>> {
    let (rows, cols) = (d.rows(), d.cols());
    if rows == 0 {
        return Ok(py.None().into_bound(py));
    }
    Ok(match d {
        Descriptors::Binary { data, .. } => PyArray1::from_vec(py, data)
            .reshape([rows, cols])?
            .into_any(),
        Descriptors::Float { data, .. } => PyArray1::from_vec(py, data)
            .reshape([rows, cols])?
            .into_any(),
    })
}

/// A 2-D descriptor array (`uint8` binary, `float32` float) as [`Descriptors`].
fn descriptors_of(obj: &Bound<'_, PyAny>) -> PyResult<Descriptors> {
    let info = array_info(obj, "descriptors")?;
    if info.ndim() != 2 {
        return Err(PyValueError::new_err(format!(
            "descriptors must be a 2-D (N, D) array, got shape {:?}",
            info.shape()
        )));
    }
    let cols = info.shape()[1];
    if let Ok(a) = obj.downcast::<PyArrayDyn<u8>>() {
        let ro = a.readonly();
        let data = ro.as_array().iter().copied().collect();
        return Ok(Descriptors::Binary { cols, data });
    }
    if let Ok(a) = obj.downcast::<PyArrayDyn<f32>>() {
        let ro = a.readonly();
        let data = ro.as_array().iter().copied().collect();
        return Ok(Descriptors::Float { cols, data });
    }
    Err(PyTypeError::new_err(format!(
        "descriptors must be uint8 (binary) or float32, got {}",
        dtype_name(&info)
    )))
}

// -------------------------------------------------------------- Feature2D

/// One detector of vpr's registry with cv2's `Feature2D` methods. The
/// `vpr.*_create` factories build it; its detector is replaced (never
/// changed in place) by the parameter setters, so a call that is running
/// keeps the detector it started with.
#[pyclass(module = "vpr", subclass, frozen)]
struct Feature2D {
    inner: Mutex<Arc<dyn Detector>>,
}

impl Feature2D {
    fn detector(&self) -> PyResult<Arc<dyn Detector>> {
        self.inner
            .lock()
            .map(|d| d.clone())
            .map_err(|_| error::new_err("detector lock poisoned"))
    }
}

fn build(spec: &str) -> PyResult<Arc<dyn Detector>> {
    vpr::features::detector(spec)
        .map(Arc::from)
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

#[pymethods]
impl Feature2D {
    /// A detector from a vpr detector spec, `NAME[:KEY=VALUE,…]`.
    #[new]
    fn new(spec: &str) -> PyResult<Self> {
        Ok(Feature2D {
            inner: Mutex::new(build(spec)?),
        })
    }

    /// Replaces the detector by the one `spec` names (the setters' path).
    fn _set_spec(&self, spec: &str) -> PyResult<()> {
        let d = build(spec)?;
        *self
            .inner
            .lock()
            .map_err(|_| error::new_err("detector lock poisoned"))? = d;
        Ok(())
    }

    /// The canonical detector spec: name and every parameter.
    #[getter]
    fn spec(&self) -> PyResult<String> {
        Ok(self.detector()?.spec())
    }

    /// `Feature2D::detect(image, mask)`: the keypoints, a tuple of
    /// `vpr.KeyPoint` (empty for an empty image).
    #[pyo3(signature = (image, mask=None))]
    fn detect<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let d = self.detector()?;
        let img = gray_image(image, "image")?;
        let m = mask_image(mask, img.width(), img.height())?;
        let kps = run_detached(py, || d.detect_masked(&img, m.as_ref()))?;
        keypoint_tuple(py, &kps)
    }

    /// `Feature2D::compute(image, keypoints)`: `(keypoints, descriptors)`,
    /// the keypoints dropped, reordered and rewritten as cv2's detector
    /// does, descriptors `None` when none is left. Accepts `vpr.KeyPoint`
    /// and `cv2.KeyPoint`.
    #[pyo3(signature = (image, keypoints, descriptors=None))]
    fn compute<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        keypoints: &Bound<'py, PyAny>,
        descriptors: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let _ = descriptors; // cv2's output argument, never read
        let d = self.detector()?;
        let img = gray_image(image, "image")?;
        let kps = keypoint_list(keypoints)?;
        let f = run_detached(py, || d.compute(&img, &kps))?;
        let k = keypoint_tuple(py, &f.keypoints)?;
        PyTuple::new(py, [k.into_any(), descriptor_array(py, f.descriptors)?])
    }

    /// `Feature2D::detectAndCompute(image, mask)`: `(keypoints,
    /// descriptors)`, descriptors `None` when there is no keypoint. With
    /// `useProvidedKeypoints`, `compute` on `keypoints` (the mask unused,
    /// as in cv2).
    #[pyo3(signature = (image, mask=None, descriptors=None, useProvidedKeypoints=false, keypoints=None))]
    #[allow(non_snake_case)]
    fn detectAndCompute<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        mask: Option<&Bound<'py, PyAny>>,
        descriptors: Option<&Bound<'py, PyAny>>,
        useProvidedKeypoints: bool,
        keypoints: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        if useProvidedKeypoints {
            let kps = keypoints.ok_or_else(|| {
                PyValueError::new_err("useProvidedKeypoints=True needs keypoints=")
            })?;
            return self.compute(py, image, kps, descriptors);
        }
        let d = self.detector()?;
        let img = gray_image(image, "image")?;
        let m = mask_image(mask, img.width(), img.height())?;
        let f = run_detached(py, || d.detect_and_compute_masked(&img, m.as_ref()))?;
        let k = keypoint_tuple(py, &f.keypoints)?;
        PyTuple::new(py, [k.into_any(), descriptor_array(py, f.descriptors)?])
    }

    /// `descriptorSize()`: bytes (binary) or values (float) per descriptor, 0 for keypoint-only detectors.
    #[pyo3(name = "descriptorSize")]
    fn descriptor_size(&self) -> PyResult<usize> {
        use vpr::features::DescriptorKind::*;
        Ok(match self.detector()?.descriptor() {
            Some(Binary { bytes }) => bytes,
            Some(Float { len }) => len,
            None => 0,
        })
    }

    /// `descriptorType()`: `cv2.CV_8U` (0) binary, `cv2.CV_32F` (5) float, -1 none.
    #[pyo3(name = "descriptorType")]
    fn descriptor_type(&self) -> PyResult<i32> {
        use vpr::features::DescriptorKind::*;
        Ok(match self.detector()?.descriptor() {
            Some(Binary { .. }) => 0,
            Some(Float { .. }) => 5,
            None => -1,
        })
    }

    /// `defaultNorm()`: `cv2.NORM_HAMMING` (6) binary, `cv2.NORM_L2` (4) otherwise.
    #[pyo3(name = "defaultNorm")]
    fn default_norm(&self) -> PyResult<i32> {
        Ok(match self.detector()?.descriptor() {
            Some(vpr::features::DescriptorKind::Binary { .. }) => 6,
            _ => 4,
        })
    }

    /// `empty()`: always `False` (a built detector is never empty).
    fn empty(&self) -> bool {
        false
    }
}

fn keypoint_list(obj: &Bound<'_, PyAny>) -> PyResult<Vec<KeyPoint>> {
    let it = obj.try_iter().map_err(|_| {
        PyTypeError::new_err("keypoints must be a sequence of vpr.KeyPoint or cv2.KeyPoint")
    })?;
    it.map(|k| keypoint_of(&k?)).collect()
}

// --------------------------------------------------------------- pipeline

fn binary_mode(name: &str) -> PyResult<vpr::vocab::BinaryMode> {
    match name {
        "bytes" => Ok(vpr::vocab::BinaryMode::Bytes),
        "bits" => Ok(vpr::vocab::BinaryMode::Bits),
        _ => Err(PyValueError::new_err(format!(
            "binary_mode must be 'bytes' or 'bits', got {name:?}"
        ))),
    }
}

/// A visual dictionary (k-means centres) and the parameters it was
/// trained with; the files are the CLI's (`vpr vocab`, `vpr map --vocab`).
#[pyclass(module = "vpr", frozen)]
struct Vocabulary {
    params: vpr::map::MapParams,
    vocab: vpr::vocab::Vocabulary,
}

#[pymethods]
impl Vocabulary {
    /// k-means on a descriptor matrix (`uint8` binary rows are converted
    /// by `binary_mode`, `float32` used as they are), seeded: the same
    /// centres as the CLI's for the same rows and parameters. `detector`
    /// (a spec) is recorded for the file and for `Map.build`.
    #[staticmethod]
    #[pyo3(signature = (descriptors, words, seed=0, detector=None, binary_mode="bytes", max_iter=300, tol=1e-4, max_training=Some(vpr::map::DEFAULT_MAX_TRAINING)))]
    #[allow(clippy::too_many_arguments)]
    fn train(
        py: Python<'_>,
        descriptors: &Bound<'_, PyAny>,
        words: usize,
        seed: u64,
        detector: Option<&str>,
        binary_mode: &str,
        max_iter: usize,
        tol: f64,
        max_training: Option<usize>,
    ) -> PyResult<Self> {
        let d = descriptors_of(descriptors)?;
        let spec = match detector {
            Some(s) => vpr::features::registry::canonical(s)
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
            None => String::new(),
        };
        let mut params = vpr::map::MapParams::defaults_for(&spec, words);
        params.seed = seed;
        params.binary_mode = self::binary_mode(binary_mode)?;
        params.max_iter = max_iter;
        params.tol = tol;
        params.max_training = max_training;
        let (x, dim) = vpr::vocab::descriptor_matrix(&d, params.binary_mode);
        let k = params.kmeans();
        let vocab = run_detached(py, || vpr::vocab::Vocabulary::train(&x, dim, &k))?;
        Ok(Vocabulary { params, vocab })
    }

    /// Trains on every image of `folder` as `vpr vocab` does: extract with
    /// `detector`, stack, k-means with the study's defaults (`words`
    /// defaults to the detector's).
    #[staticmethod]
    #[pyo3(signature = (folder, detector, words=None, seed=0))]
    fn train_folder(
        py: Python<'_>,
        folder: PathBuf,
        detector: &str,
        words: Option<usize>,
        seed: u64,
    ) -> PyResult<Self> {
        let mut params = vpr::map::MapParams::for_detector(detector)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if let Some(w) = words {
            params.words = w;
        }
        params.seed = seed;
        let det = build(&params.detector)?;
        let source = vpr::source::FolderSource::open(&folder).map_err(vpr_err)?;
        let vocab = run_detached(py, || {
            vpr::map::train_vocabulary(&params, det.as_ref(), &source)
        })?;
        Ok(Vocabulary { params, vocab })
    }

    /// Loads a vocabulary file (`vpr vocab --out`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let (params, vocab) = vpr::map::load_vocabulary(&path).map_err(vpr_err)?;
        Ok(Vocabulary { params, vocab })
    }

    /// Writes the vocabulary file (atomically, versioned and checksummed).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        vpr::map::save_vocabulary(&path, &self.params, &self.vocab).map_err(vpr_err)
    }

    /// Number of words `k`.
    #[getter]
    fn words(&self) -> usize {
        self.vocab.words()
    }

    /// Dimensions of a word.
    #[getter]
    fn dim(&self) -> usize {
        self.vocab.dim()
    }

    /// The detector spec it was trained for (`""` if none was given).
    #[getter]
    fn detector(&self) -> String {
        self.params.detector.clone()
    }

    /// The centres, `float32` of shape `(words, dim)`.
    #[getter]
    fn centroids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_slice(py, self.vocab.centroids())
            .reshape([self.vocab.words(), self.vocab.dim()])?
            .into_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "Vocabulary(words={}, dim={}, detector={:?})",
            self.vocab.words(),
            self.vocab.dim(),
            self.params.detector
        )
    }
}

/// `vlad(vocabulary, descriptors)`: the VLAD vector of one image's
/// descriptors, `float32` of `words·dim` values (unit L2 norm, or zeros for
/// no descriptor), encoded as maps encode (the vocabulary's binary mode).
#[pyfunction]
#[pyo3(signature = (vocabulary, descriptors, intra_normalize=None))]
fn vlad<'py>(
    py: Python<'py>,
    vocabulary: &Bound<'py, Vocabulary>,
    descriptors: &Bound<'py, PyAny>,
    intra_normalize: Option<bool>,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let v = vocabulary.get();
    let d = if descriptors.is_none() {
        // cv2 gives None for no keypoint: the empty VLAD.
        Descriptors::Float {
            cols: v.vocab.dim(),
            data: Vec::new(),
        }
    } else {
        descriptors_of(descriptors)?
    };
    let mut p = v.params.vlad();
    if let Some(i) = intra_normalize {
        p.intra_normalize = i;
    }
    let out = run_detached(py, || vpr::vlad::encode(&v.vocab, &d, &p))?;
    Ok(PyArray1::from_vec(py, out.values))
}

/// A reference map: the CLI's map files (`vpr map`, `vpr query`).
#[pyclass(module = "vpr", frozen)]
struct Map {
    map: vpr::map::Map,
    detector: Arc<dyn Detector>,
}

/// The answer of [`Map::query`].
#[pyclass(module = "vpr", frozen, get_all)]
struct Localisation {
    /// Names of the nearest reference images, nearest first.
    names: Vec<String>,
    /// Their indices in the map.
    indices: Vec<usize>,
    /// Their VLAD distances.
    distances: Vec<f32>,
    /// Keypoints found in the query.
    keypoints: usize,
    /// `True` when the query had no descriptor.
    empty: bool,
    /// Milliseconds per stage: `extract`, `vlad`, `search`, `total`.
    timings: Py<PyDict>,
}

#[pymethods]
impl Localisation {
    fn __repr__(&self) -> String {
        format!(
            "Localisation(names={:?}, distances={:?}, keypoints={})",
            self.names, self.distances, self.keypoints
        )
    }
}

impl Map {
    fn of(map: vpr::map::Map) -> PyResult<Self> {
        let detector = map.detector().map(Arc::from).map_err(vpr_err)?;
        Ok(Map { map, detector })
    }
}

#[pymethods]
impl Map {
    /// Builds the map of the images of `folder` (in file-name order) with
    /// `vocabulary` (its detector and binary mode), as `vpr map --vocab`
    /// does: the same file for the same options (`--intra-normalize`,
    /// `--leaf-size`, `--verify-keypoints`, which keeps each reference's
    /// strongest keypoints for [`Localiser`]'s geometric verification).
    #[staticmethod]
    #[pyo3(signature = (folder, vocabulary, intra_normalize=false, leaf_size=None, verify_keypoints=0))]
    fn build(
        py: Python<'_>,
        folder: PathBuf,
        vocabulary: &Bound<'_, Vocabulary>,
        intra_normalize: bool,
        leaf_size: Option<usize>,
        verify_keypoints: usize,
    ) -> PyResult<Self> {
        let v = vocabulary.get();
        if v.params.detector.is_empty() {
            return Err(PyValueError::new_err(
                "the vocabulary names no detector; train it with detector=... or train_folder",
            ));
        }
        let mut params = v.params.clone();
        params.intra_normalize = intra_normalize;
        if let Some(l) = leaf_size {
            params.leaf_size = l;
        }
        let det = build(&params.detector)?;
        let source = vpr::source::FolderSource::open(&folder).map_err(vpr_err)?;
        let vocab = v.vocab.clone();
        let map = run_detached(py, || {
            vpr::map::Map::build_verified(&params, vocab, det.as_ref(), &source, verify_keypoints)
        })?;
        Map::of(map)
    }

    /// Loads a map file (`vpr map --out`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let map = run_detached(py, || vpr::map::Map::load(&path))?;
        Map::of(map)
    }

    /// Writes the map file (atomically, versioned and checksummed).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        run_detached(py, || self.map.save(&path))
    }

    /// Localises `image` (gray or BGR uint8): its `top` nearest references.
    #[pyo3(signature = (image, top=5))]
    fn query(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        top: usize,
    ) -> PyResult<Localisation> {
        let img = gray_image(image, "image")?;
        let loc = run_detached(py, || self.map.query(self.detector.as_ref(), &img, top))?;
        let t = loc.timing;
        let timings = PyDict::new(py);
        timings.set_item("extract", t.extract_ms)?;
        timings.set_item("vlad", t.vlad_ms)?;
        timings.set_item("search", t.search_ms)?;
        timings.set_item("total", t.total_ms())?;
        Ok(Localisation {
            names: loc.ranked.iter().map(|r| r.name.clone()).collect(),
            indices: loc.ranked.iter().map(|r| r.index).collect(),
            distances: loc.ranked.iter().map(|r| r.distance).collect(),
            keypoints: loc.keypoints,
            empty: loc.empty,
            timings: timings.unbind(),
        })
    }

    /// Reference image names, in map order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.map.names().to_vec()
    }

    /// The canonical detector spec the map was built with.
    #[getter]
    fn detector(&self) -> String {
        self.map.params().detector.clone()
    }

    /// Number of VLAD dimensions.
    #[getter]
    fn vlad_dim(&self) -> usize {
        self.map.vlad_dim()
    }

    /// Dimensions of the searched vectors: `vlad_dim`, or the PCA's output
    /// of a compact map.
    #[getter]
    fn index_dim(&self) -> usize {
        self.map.index_dim()
    }

    /// The reference vectors exactly as the search compares queries with
    /// them, what `vpr export` writes: `float32` `(len, index_dim)`, one
    /// row per reference in map order (the full VLAD, its PCA projection,
    /// or its f16/int8 code decoded; zeros for a reference without
    /// descriptors, listed by `vpr export` as `empty`). Rows are written
    /// straight into the array numpy owns, once: the map keeps them in
    /// several layouts (dense, block-sparse, codes), so there is no one
    /// buffer to lend without copying.
    fn vectors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, d) = (self.map.len(), self.map.index_dim());
        let out = PyArray2::<f32>::zeros(py, [n, d], false);
        {
            let mut rows = out.readwrite();
            let flat = rows.as_slice_mut()?;
            for (i, row) in flat.chunks_exact_mut(d.max(1)).enumerate().take(n) {
                self.map.searched_vector_into(i, row);
            }
        }
        Ok(out)
    }

    /// The map's vocabulary.
    #[getter]
    fn vocabulary(&self) -> Vocabulary {
        Vocabulary {
            params: self.map.params().clone(),
            vocab: self.map.vocabulary().clone(),
        }
    }

    fn __len__(&self) -> usize {
        self.map.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Map({} images, detector={:?}, {} words)",
            self.map.len(),
            self.map.params().detector,
            self.map.params().words
        )
    }
}

/// The streaming localiser (`vpr::localise::Localiser`, `vpr localise`):
/// frames pushed one by one, each answered with a [`Fix`], with optional
/// geometric verification of the first `verify` candidates (a map built
/// with `verify_keypoints`) and sequence matching over the last `sequence`
/// frames. The same fixes as `vpr localise` for the same map and options.
#[pyclass(module = "vpr")]
struct Localiser {
    inner: vpr::localise::Localiser,
}

/// The answer of [`Localiser::push`] for one frame.
#[pyclass(module = "vpr", frozen, get_all)]
struct Fix {
    /// Index of the frame in the stream (0 for the first pushed).
    frame: u64,
    /// Index of the best reference, or `None` when the frame has no descriptor.
    place: Option<usize>,
    /// Name of the best reference, or `None` (the CLI line's `reference`).
    reference: Option<String>,
    /// Its VLAD distance to the frame.
    distance: f32,
    /// RANSAC inliers of the place (0 without verification).
    inliers: usize,
    /// Confidence in [0, 1].
    confidence: f64,
    /// The place's sequence score, when sequence matching is on.
    sequence_score: Option<f32>,
    /// Whether the fix is a confident match.
    confident: bool,
    /// Keypoints extracted from the frame.
    keypoints: usize,
    /// Milliseconds per stage: `extract`, `vlad`, `search`, `verify`,
    /// `sequence`, `total`.
    timings: Py<PyDict>,
}

#[pymethods]
impl Fix {
    fn __repr__(&self) -> String {
        format!(
            "Fix(frame={}, reference={:?}, distance={}, inliers={}, confident={})",
            self.frame, self.reference, self.distance, self.inliers, self.confident
        )
    }
}

#[pymethods]
impl Localiser {
    /// A localiser over (a copy of) `map`; the keywords are `vpr
    /// localise`'s options. `model` is `"homography"` (planar or downward
    /// views) or `"fundamental"` (general 3-D scenes).
    #[new]
    #[pyo3(signature = (map, candidates=20, verify=0, sequence=0, model="homography", min_confidence=0.99))]
    fn new(
        map: &Bound<'_, Map>,
        candidates: usize,
        verify: usize,
        sequence: usize,
        model: &str,
        min_confidence: f64,
    ) -> PyResult<Self> {
        let model = match model {
            "homography" => vpr::geometry::Model::Homography,
            "fundamental" => vpr::geometry::Model::Fundamental,
            m => {
                return Err(PyValueError::new_err(format!(
                    "model {m:?}: use \"homography\" or \"fundamental\""
                )))
            }
        };
        let defaults = vpr::localise::LocaliserParams::default();
        let params = vpr::localise::LocaliserParams {
            candidates,
            verify,
            sequence,
            min_confidence,
            ransac: vpr::geometry::RansacParams {
                model,
                ..defaults.ransac
            },
            ..defaults
        };
        let inner =
            vpr::localise::Localiser::new(map.get().map.clone(), params).map_err(vpr_err)?;
        Ok(Localiser { inner })
    }

    /// Localises the next frame (gray or BGR uint8). A frame that fails
    /// (no pixels, say) raises `vpr.error` and is not counted.
    fn push(&mut self, py: Python<'_>, image: &Bound<'_, PyAny>) -> PyResult<Fix> {
        let img = gray_image(image, "image")?;
        let inner = &mut self.inner;
        let fix = run_detached(py, || inner.push(&img))?;
        let t = fix.timing;
        let timings = PyDict::new(py);
        for (k, v) in [
            ("extract", t.extract_ms),
            ("vlad", t.vlad_ms),
            ("search", t.search_ms),
            ("verify", t.verify_ms),
            ("sequence", t.sequence_ms),
            ("total", t.total_ms()),
        ] {
            timings.set_item(k, v)?;
        }
        Ok(Fix {
            frame: fix.frame,
            place: fix.place,
            reference: fix.place.map(|i| self.inner.map().names()[i].clone()),
            distance: fix.distance,
            inliers: fix.inliers,
            confidence: fix.confidence,
            sequence_score: fix.sequence_score,
            confident: fix.confident,
            keypoints: fix.keypoints,
            timings: timings.unbind(),
        })
    }

    fn __repr__(&self) -> String {
        let p = self.inner.params();
        format!(
            "Localiser({} references, candidates={}, verify={}, sequence={})",
            self.inner.map().len(),
            p.candidates,
            p.verify,
            p.sequence
        )
    }
}

/// The canonical form of a detector spec (every parameter, registry order).
#[pyfunction]
fn canonical(spec: &str) -> PyResult<String> {
    vpr::features::registry::canonical(spec).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `cv2.imread(path, cv2.IMREAD_GRAYSCALE)` for PNG and JPEG files: a
/// `uint8` array `(H, W)` (colour converted to gray as OpenCV does).
#[pyfunction]
fn imread<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let img = run_detached(py, || vpr::image::load_gray(&path))?;
    let (w, h) = (img.width(), img.height());
    Ok(PyArray1::from_vec(py, img.into_vec())
        .reshape([h, w])?
        .into_any())
}

/// The measurement hook of `tools/bench_python.py`: the seconds of each of
/// `repeats` `detect_and_compute` calls of `spec` on `image` made from
/// Rust (image converted once, outside the timing), in the same pool and
/// with the GIL released as the bindings' calls, so that the bindings'
/// per-call overhead is their time minus this one.
#[pyfunction]
fn _rust_call_seconds(
    py: Python<'_>,
    spec: &str,
    image: &Bound<'_, PyAny>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let d = build(spec)?;
    let img = gray_image(image, "image")?;
    let mut out = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        run_detached(py, || d.detect_and_compute(&img))?;
        out.push(t.elapsed().as_secs_f64());
    }
    Ok(out)
}

#[pymodule]
fn _vpr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("error", m.py().get_type::<error>())?;
    m.add_class::<PyKeyPoint>()?;
    m.add_class::<Feature2D>()?;
    m.add_class::<Vocabulary>()?;
    m.add_class::<Map>()?;
    m.add_class::<Localisation>()?;
    m.add_class::<Localiser>()?;
    m.add_class::<Fix>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(vlad, m)?)?;
    m.add_function(wrap_pyfunction!(canonical, m)?)?;
    m.add_function(wrap_pyfunction!(imread, m)?)?;
    m.add_function(wrap_pyfunction!(_rust_call_seconds, m)?)?;
    Ok(())
}

//! The intermediate data of a detector, stage by stage (feature `stages`),
//! for `vpr stages` and its walk-through pages.
//!
//! Each detector's `stages` method (for example
//! [`Orb::stages`](super::orb::Orb::stages)) runs the same stage functions,
//! in the same order and with the same arguments, as its
//! [`Detector::detect_and_compute`](super::Detector::detect_and_compute),
//! and keeps their buffers instead of dropping them. Where a stage lives
//! inside a fused loop (SIFT's extrema scan, ORB's per-level FAST and
//! Harris cuts) the loop takes a compile-time tap: the normal path is
//! monomorphised without it, so a detector not asked for its stages does
//! no extra work and no extra allocation. `tests/stages.rs` checks the
//! buffers' CRC-32s against the values the stage tests compare with
//! OpenCV's own intermediates.
//!
//! Nothing here draws: [`Content`] is data, rendered by the CLI
//! (`src/cli/stages.rs`).

use crate::image::float::FloatImage;
use crate::image::GrayImage;

/// What a picture shows.
#[derive(Clone, Debug)]
pub enum Content {
    /// An 8-bit image, shown as it is.
    Gray(GrayImage),
    /// A float image; `signed` ones get a diverging colour map centred on 0.
    Float {
        /// The buffer.
        image: FloatImage,
        /// Whether the values have both signs (DoG, Hessian responses).
        signed: bool,
    },
    /// A histogram (bars in order), such as SIFT's 36 orientation bins.
    Histogram(Vec<f32>),
    /// A `cells × cells` grid of `bins`-direction histograms (SIFT's 4×4×8
    /// descriptor), values in row-major cell order, bins innermost.
    Grid {
        /// Cells per side.
        cells: usize,
        /// Directions per cell.
        bins: usize,
        /// `cells² · bins` values.
        values: Vec<f32>,
    },
}

/// The colour class of a mark (the renderer picks the colours).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tone {
    /// Kept by the stage.
    Kept,
    /// Rejected by the stage.
    Rejected,
    /// An annotation (orientation, sampling pairs).
    Note,
}

/// A mark drawn over a picture, in its pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    /// A circle of `radius` pixels around (`x`, `y`).
    Circle {
        /// Centre x.
        x: f32,
        /// Centre y.
        y: f32,
        /// Radius in pixels.
        radius: f32,
        /// Colour class.
        tone: Tone,
    },
    /// A segment from (`x0`, `y0`) to (`x1`, `y1`).
    Line {
        /// Start x.
        x0: f32,
        /// Start y.
        y0: f32,
        /// End x.
        x1: f32,
        /// End y.
        y1: f32,
        /// Colour class.
        tone: Tone,
    },
}

/// One picture of a stage.
#[derive(Clone, Debug)]
pub struct Picture {
    /// File stem, unique within the detector (`octave0_layer2`).
    pub name: String,
    /// One line saying what the picture shows.
    pub caption: String,
    /// The data.
    pub content: Content,
    /// Marks over the data.
    pub marks: Vec<Mark>,
}

impl Picture {
    /// A picture without marks.
    pub fn new(name: impl Into<String>, caption: impl Into<String>, content: Content) -> Picture {
        Picture {
            name: name.into(),
            caption: caption.into(),
            content,
            marks: Vec::new(),
        }
    }
}

/// One stage of a detector.
#[derive(Clone, Debug)]
pub struct Stage {
    /// The number of the step in the module doc's `# Algorithm` list.
    pub step: usize,
    /// Short title.
    pub title: &'static str,
    /// The OpenCV 4.10.0 source this stage reproduces, `file:first-last`
    /// (paths under `modules/`).
    pub opencv: &'static str,
    /// How this stage's output is checked against OpenCV, naming the test.
    pub parity: &'static str,
    /// The doc comment of the module that implements the stage (Markdown).
    pub doc: String,
    /// Numbers a reader can check (name, value).
    pub numbers: Vec<(String, String)>,
    /// The pictures.
    pub pictures: Vec<Picture>,
}

impl Stage {
    /// A stage without numbers or pictures; `source` is the text of the
    /// module implementing it (`include_str!`), whose doc comment it keeps.
    pub(crate) fn new(
        step: usize,
        title: &'static str,
        source: &str,
        opencv: &'static str,
        parity: &'static str,
    ) -> Stage {
        Stage {
            step,
            title,
            opencv,
            parity,
            doc: module_doc(source),
            numbers: Vec::new(),
            pictures: Vec::new(),
        }
    }
}

/// All stages of one detector on one image.
#[derive(Clone, Debug)]
pub struct Stages {
    /// The detector name (`orb`).
    pub detector: &'static str,
    /// The canonical spec of the detector run (every parameter).
    pub spec: String,
    /// The detector module's doc comment (its `//!` lines), as Markdown.
    pub doc: String,
    /// Whole-run numbers (keypoints found, image size).
    pub numbers: Vec<(String, String)>,
    /// The stages in the order the detector runs them.
    pub stages: Vec<Stage>,
}

/// The `//!` doc comment at the top of a module's source, as Markdown.
pub(crate) fn module_doc(source: &str) -> String {
    source
        .lines()
        .take_while(|l| l.starts_with("//!"))
        .map(|l| {
            l.strip_prefix("//! ")
                .unwrap_or(l.trim_start_matches("//!"))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A float image of `width × height` from `data` (sizes from a buffer that
/// has them, so the conversion cannot fail).
pub(crate) fn float(width: usize, height: usize, data: Vec<f32>) -> FloatImage {
    FloatImage::from_vec(width, height, data).expect("the buffer's own size")
}

/// `(name, value)` with the value formatted by `Display`.
pub(crate) fn number(name: &str, value: impl std::fmt::Display) -> (String, String) {
    (name.to_string(), value.to_string())
}

/// The `n` strongest of `keypoints` (by response, earliest first on ties),
/// as indices; the keypoints a stage annotates one by one.
pub(crate) fn strongest(keypoints: &[super::KeyPoint], n: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..keypoints.len()).collect();
    idx.sort_by(|&a, &b| keypoints[b].response.total_cmp(&keypoints[a].response));
    idx.truncate(n);
    idx
}

/// The `w × h` region of `img` at (`x`, `y`) (inside it).
pub(crate) fn crop(img: &GrayImage, x: usize, y: usize, w: usize, h: usize) -> GrayImage {
    let data = (y..y + h)
        .flat_map(|r| img.row(r)[x..x + w].iter().copied())
        .collect();
    GrayImage::from_vec(w, h, data).expect("a region inside the image")
}

/// The `w × h` region of `img` at (`x`, `y`) (inside it).
pub(crate) fn crop_float(img: &FloatImage, x: usize, y: usize, w: usize, h: usize) -> FloatImage {
    let data = (y..y + h)
        .flat_map(|r| img.row(r)[x..x + w].iter().copied())
        .collect();
    FloatImage::from_vec(w, h, data).expect("a region inside the image")
}

/// The region of `img` within `half` pixels of (`x`, `y`), clipped to the
/// image, and its top-left corner (to shift marks into it).
pub(crate) fn crop_around(img: &GrayImage, x: f32, y: f32, half: usize) -> (GrayImage, f32, f32) {
    let (cx, cy) = (x.max(0.0) as usize, y.max(0.0) as usize);
    let (x0, y0) = (cx.saturating_sub(half), cy.saturating_sub(half));
    let w = (cx + half + 1).min(img.width()).saturating_sub(x0);
    let h = (cy + half + 1).min(img.height()).saturating_sub(y0);
    (crop(img, x0, y0, w, h), x0 as f32, y0 as f32)
}

/// Circle and direction marks of a keypoint: radius `size/2`, a line along
/// `angle` (degrees, measured towards y down, as ORB, AKAZE and SURF give
/// it).
pub(crate) fn oriented_marks(k: &super::KeyPoint) -> [Mark; 2] {
    let (r, a) = (k.size / 2.0, k.angle.to_radians());
    [
        Mark::Circle {
            x: k.x,
            y: k.y,
            radius: r,
            tone: Tone::Kept,
        },
        Mark::Line {
            x0: k.x,
            y0: k.y,
            x1: k.x + r * a.cos(),
            y1: k.y + r * a.sin(),
            tone: Tone::Note,
        },
    ]
}

/// `image` with a circle of radius `size/2` around every keypoint.
pub(crate) fn keypoints_picture(image: &GrayImage, keypoints: &[super::KeyPoint]) -> Picture {
    let mut pic = Picture::new(
        "keypoints",
        format!("{} keypoints on the input, radius size/2", keypoints.len()),
        Content::Gray(image.clone()),
    );
    pic.marks = keypoints
        .iter()
        .map(|k| Mark::Circle {
            x: k.x,
            y: k.y,
            radius: k.size / 2.0,
            tone: Tone::Kept,
        })
        .collect();
    pic
}

/// `image` with the circle and direction of the keypoints at `chosen`.
pub(crate) fn orientation_picture(
    image: &GrayImage,
    keypoints: &[super::KeyPoint],
    chosen: &[usize],
    caption: String,
) -> Picture {
    let mut pic = Picture::new("orientation", caption, Content::Gray(image.clone()));
    pic.marks = chosen
        .iter()
        .flat_map(|&i| oriented_marks(&keypoints[i]))
        .collect();
    pic
}

/// The number row of binary descriptor `i`: its bytes in hexadecimal.
pub(crate) fn descriptor_number(i: usize, row: &[u8]) -> (String, String) {
    number(
        &format!("descriptor {i}"),
        row.iter().map(|b| format!("{b:02x}")).collect::<String>(),
    )
}

/// The number row of keypoint `i`: every field.
pub(crate) fn keypoint_number(i: usize, k: &super::KeyPoint) -> (String, String) {
    number(
        &format!("keypoint {i}"),
        format!(
            "x {} y {} size {} angle {}° response {} octave {} class_id {}",
            k.x, k.y, k.size, k.angle, k.response, k.octave, k.class_id
        ),
    )
}

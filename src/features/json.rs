//! The feature JSON exchange format, shared by `vpr features`, the OpenCV
//! reference fixtures and `vpr audit`.
//!
//! ```text
//! {"detector": "orb", "width": 640, "height": 480,
//!  "keypoints": [{"x": f, "y": f, "size": f, "angle": f, "response": f,
//!                 "octave": i, "class_id": i}, …],
//!  "descriptors": {"type": "u8" | "f32", "rows": N, "cols": C,
//!                  "data": [[…C numbers…], …]} | null}
//! ```
//!
//! Keypoint fields mean what `cv::KeyPoint`'s fields mean for that detector;
//! descriptor rows follow keypoint order, one per keypoint. A keypoint-only
//! detector (FAST) writes `"descriptors": null`; files of earlier versions
//! wrote an empty block with `"cols": 0`, which reads as `null`. A path
//! ending in `.gz` is read and written gzip-compressed. `detector` is the
//! canonical detector spec (older files and the OpenCV fixtures give the
//! bare name).

use super::{Descriptors, Detector, KeyPoint};
use crate::error::{Error, Result};
use crate::image::GrayImage;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::Path;

/// A detector's output on one image, as stored in feature JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureFile {
    /// Detector spec (or bare registry name).
    pub detector: String,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The keypoints.
    pub keypoints: Vec<KeyPoint>,
    /// One descriptor row per keypoint; `None` for a keypoint-only detector.
    pub descriptors: Option<Descriptors>,
}

#[derive(Serialize, Deserialize)]
struct JsonDescriptors {
    #[serde(rename = "type")]
    kind: String,
    rows: usize,
    cols: usize,
    data: Vec<Vec<serde_json::Number>>,
}

#[derive(Serialize, Deserialize)]
struct JsonFile {
    detector: String,
    width: usize,
    height: usize,
    keypoints: Vec<KeyPoint>,
    descriptors: Option<JsonDescriptors>,
}

fn json_descriptors(d: &Descriptors) -> JsonDescriptors {
    let cols = d.cols();
    let (kind, data) = match d {
        Descriptors::Binary { data, .. } => (
            "u8",
            data.chunks(cols.max(1))
                .map(|r| r.iter().map(|&v| serde_json::Number::from(v)).collect())
                .collect(),
        ),
        Descriptors::Float { data, .. } => (
            "f32",
            data.chunks(cols.max(1))
                .map(|r| {
                    r.iter()
                        .map(|&v| {
                            serde_json::Number::from_f64(v as f64)
                                .unwrap_or_else(|| serde_json::Number::from(0))
                        })
                        .collect()
                })
                .collect(),
        ),
    };
    JsonDescriptors {
        kind: kind.into(),
        rows: d.rows(),
        cols,
        data,
    }
}

impl FeatureFile {
    /// The output of `detector` on `image`: keypoints and descriptors, or
    /// keypoints alone for a keypoint-only detector.
    pub fn extract(detector: &dyn Detector, image: &GrayImage) -> Result<FeatureFile> {
        Self::extract_masked(detector, image, None)
    }

    /// [`FeatureFile::extract`] with OpenCV's detection mask
    /// ([`Detector::detect_masked`]).
    pub fn extract_masked(
        detector: &dyn Detector,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<FeatureFile> {
        let (keypoints, descriptors) = match detector.descriptor() {
            Some(_) => {
                let f = detector.detect_and_compute_masked(image, mask)?;
                (f.keypoints, Some(f.descriptors))
            }
            None => (detector.detect_masked(image, mask)?, None),
        };
        Ok(FeatureFile {
            detector: detector.spec(),
            width: image.width(),
            height: image.height(),
            keypoints,
            descriptors,
        })
    }

    /// Serialises to the JSON text of the format above.
    pub fn to_json(&self) -> String {
        let file = JsonFile {
            detector: self.detector.clone(),
            width: self.width,
            height: self.height,
            keypoints: self.keypoints.clone(),
            descriptors: self.descriptors.as_ref().map(json_descriptors),
        };
        serde_json::to_string(&file).expect("feature JSON serialisation cannot fail")
    }

    /// Parses feature JSON; `name` is used in error messages.
    pub fn from_json(text: &str, name: &Path) -> Result<FeatureFile> {
        let f: JsonFile = serde_json::from_str(text)
            .map_err(|e| Error::format_caused(name, "not feature JSON", e))?;
        let bad = |m: String| Error::format(name, m);
        // Earlier files of keypoint-only detectors: zero rows and zero columns.
        let Some(d) = f.descriptors.filter(|d| !(d.rows == 0 && d.cols == 0)) else {
            return Ok(FeatureFile {
                detector: f.detector,
                width: f.width,
                height: f.height,
                keypoints: f.keypoints,
                descriptors: None,
            });
        };
        if d.rows != d.data.len() {
            return Err(bad(format!(
                "descriptors.rows is {} but data has {} rows",
                d.rows,
                d.data.len()
            )));
        }
        if d.rows != f.keypoints.len() {
            return Err(bad(format!(
                "{} keypoints but {} descriptor rows",
                f.keypoints.len(),
                d.rows
            )));
        }
        let cols = d.cols;
        if let Some(i) = d.data.iter().position(|r| r.len() != cols) {
            return Err(bad(format!(
                "descriptor row {i} does not have {cols} values"
            )));
        }
        let values = d.data.iter().flatten();
        let descriptors = match d.kind.as_str() {
            "u8" => Descriptors::Binary {
                cols,
                data: values
                    .map(|v| {
                        v.as_u64()
                            .filter(|&b| b <= 255)
                            .map(|b| b as u8)
                            .ok_or_else(|| bad(format!("descriptor value {v} is not a byte")))
                    })
                    .collect::<Result<_>>()?,
            },
            "f32" => Descriptors::Float {
                cols,
                data: values
                    .map(|v| {
                        v.as_f64()
                            .map(|x| x as f32)
                            .ok_or_else(|| bad(format!("descriptor value {v} is not a number")))
                    })
                    .collect::<Result<_>>()?,
            },
            other => return Err(bad(format!("unknown descriptor type `{other}`"))),
        };
        Ok(FeatureFile {
            detector: f.detector,
            width: f.width,
            height: f.height,
            keypoints: f.keypoints,
            descriptors: Some(descriptors),
        })
    }

    /// Reads a `.json` or `.json.gz` file.
    pub fn read(path: impl AsRef<Path>) -> Result<FeatureFile> {
        let path = path.as_ref();
        let text = read_text_maybe_gz(path)?;
        FeatureFile::from_json(&text, path)
    }

    /// Writes a `.json` or (by extension) `.json.gz` file atomically.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let json = self.to_json();
        let bytes = if path.extension().is_some_and(|e| e == "gz") {
            let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
            enc.write_all(json.as_bytes())
                .and_then(|_| enc.finish())
                .map_err(|e| Error::io(path, e))?
        } else {
            json.into_bytes()
        };
        crate::util::write_atomic(path, &bytes)
    }
}

/// Reads a text file, gunzipping it when its name ends in `.gz`.
#[doc(hidden)]
pub fn read_text_maybe_gz(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if path.extension().is_some_and(|e| e == "gz") {
        let mut text = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut text)
            .map_err(|e| Error::format_caused(path, "not valid gzip text", e))?;
        Ok(text)
    } else {
        String::from_utf8(bytes).map_err(|_| Error::format(path, "not UTF-8 text"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> FeatureFile {
        FeatureFile {
            detector: "orb".into(),
            width: 10,
            height: 8,
            keypoints: vec![KeyPoint {
                x: 1.5,
                y: 2.25,
                size: 31.0,
                angle: 12.5,
                response: 0.001,
                octave: 0,
                class_id: -1,
            }],
            descriptors: Some(Descriptors::Binary {
                cols: 2,
                data: vec![7, 255],
            }),
        }
    }

    #[test]
    fn round_trip() {
        let f = sample();
        let back = FeatureFile::from_json(&f.to_json(), Path::new("t.json")).unwrap();
        assert_eq!(back, f);
    }

    #[test]
    fn keypoint_only_files_have_no_descriptors() {
        let f = FeatureFile {
            descriptors: None,
            ..sample()
        };
        let text = f.to_json();
        assert!(text.contains("\"descriptors\":null"));
        assert_eq!(
            FeatureFile::from_json(&text, Path::new("t.json")).unwrap(),
            f
        );
        let legacy = text.replace(
            "\"descriptors\":null",
            "\"descriptors\":{\"type\":\"u8\",\"rows\":0,\"cols\":0,\"data\":[]}",
        );
        assert_eq!(
            FeatureFile::from_json(&legacy, Path::new("t.json")).unwrap(),
            f
        );
    }

    #[test]
    fn row_count_mismatch_is_an_error() {
        let text = sample().to_json().replace("\"rows\":1", "\"rows\":2");
        assert!(FeatureFile::from_json(&text, Path::new("t.json")).is_err());
    }
}

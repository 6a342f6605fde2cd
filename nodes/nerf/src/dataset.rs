//! Posed image datasets in the NeRF-synthetic / instant-ngp `transforms_*.json` format: ours, or any
//! user's capture (`camera_angle_x` or `fl_x`/`fl_y`/`cx`/`cy`, frames with `file_path` and a 4x4
//! camera-to-world `transform_matrix`, RGBA or RGB images).
use crate::camera::{Camera, FrameMap};
use crate::{Error, Result};
use nalgebra::Matrix4;
use std::path::{Path, PathBuf};

pub struct Dataset {
    pub dir: PathBuf,
    pub split: String,
    pub cameras: Vec<Camera>,
    /// Straight-alpha RGBA in [0, 1] (the PNG's sRGB values), row-major, one per camera.
    pub images: Vec<Vec<[f32; 4]>>,
    pub frame: FrameMap,
}

impl Dataset {
    /// `dir/transforms_<split>.json` and its images.
    pub fn load(dir: &Path, split: &str) -> Result<Dataset> {
        let path = dir.join(format!("transforms_{split}.json"));
        let text = std::fs::read_to_string(&path).map_err(|cause| Error::Input {
            path: path.clone(),
            hint: "is --data a NeRF dataset directory?",
            cause,
        })?;
        let json: serde_json::Value =
            serde_json::from_str(&text).map_err(|cause| Error::Parse {
                path: path.clone(),
                expected: "valid JSON",
                cause,
            })?;
        let bad = |what: &str| Error::Format {
            path: path.clone(),
            message: what.into(),
        };
        let bad_frame = |cause: Error| Error::Field {
            path: path.clone(),
            field: "nerfpush_frame",
            cause: Box::new(cause),
        };
        let frames = json["frames"]
            .as_array()
            .ok_or_else(|| bad("no \"frames\" array"))?;
        if frames.is_empty() {
            return Err(bad("\"frames\" is empty"));
        }
        let frame = match json.get("nerfpush_frame") {
            Some(v) => serde_json::from_value(v.clone()).map_err(|e| bad_frame(e.into()))?,
            None => FrameMap::nerf_synthetic(),
        };
        frame.check().map_err(bad_frame)?;
        let mut cameras = Vec::new();
        let mut images = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let file = f["file_path"]
                .as_str()
                .ok_or_else(|| bad(&format!("frame {i} has no file_path")))?;
            let mut img_path = dir.join(file);
            if img_path.extension().is_none() {
                img_path.set_extension("png");
            }
            let img = image::open(&img_path)
                .map_err(|cause| Error::Image {
                    what: format!("frame {i} of {}: reading image", path.display()),
                    path: img_path.clone(),
                    cause,
                })?
                .to_rgba32f();
            let (w, h) = img.dimensions();
            let m = f["transform_matrix"]
                .as_array()
                .filter(|r| r.len() >= 3)
                .ok_or_else(|| bad(&format!("frame {i}: transform_matrix is not a 4x4 matrix")))?;
            let mut mat = Matrix4::identity();
            for (r, row) in m.iter().enumerate().take(4) {
                let row = row.as_array().filter(|r| r.len() == 4).ok_or_else(|| {
                    bad(&format!(
                        "frame {i}: transform_matrix row {r} is not 4 numbers"
                    ))
                })?;
                for (c, v) in row.iter().enumerate() {
                    mat[(r, c)] = v.as_f64().filter(|v| v.is_finite()).ok_or_else(|| {
                        bad(&format!("frame {i}: transform_matrix has a non-number"))
                    })?;
                }
            }
            let num = |k: &str| f.get(k).or_else(|| json.get(k)).and_then(|v| v.as_f64());
            let (fx, fy) = match (num("fl_x"), num("camera_angle_x")) {
                (Some(fx), _) => (fx, num("fl_y").unwrap_or(fx)),
                (None, Some(a)) if a > 0.0 && a < std::f64::consts::PI => {
                    let fx = 0.5 * w as f64 / (0.5 * a).tan();
                    (
                        fx,
                        num("camera_angle_y")
                            .map(|b| 0.5 * h as f64 / (0.5 * b).tan())
                            .unwrap_or(fx),
                    )
                }
                _ => return Err(bad("needs camera_angle_x (0..pi) or fl_x")),
            };
            let (cx, cy) = (
                num("cx").unwrap_or(w as f64 / 2.0),
                num("cy").unwrap_or(h as f64 / 2.0),
            );
            cameras.push(Camera::from_matrix(&mat, w, h, fx, fy, cx, cy));
            images.push(img.pixels().map(|p| [p[0], p[1], p[2], p[3]]).collect());
        }
        Ok(Dataset {
            dir: dir.to_path_buf(),
            split: split.to_string(),
            cameras,
            images,
            frame,
        })
    }

    pub fn pixel_count(&self) -> usize {
        self.images.iter().map(|i| i.len()).sum()
    }
}

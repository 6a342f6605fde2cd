//! The two model kinds, what they see and predict, and the model directory.
//!
//! Both are invariant to where the object stands on the table: neither sees its position.
//! - **absolute** (the report's x_t+1 = f(x_t, u_t)): the next pose itself, expressed in the
//!   object's frame at time t (where x_t is the origin), from the action alone. Being relative to
//!   the object, it is invariant to its orientation too; x_t+1 = x_t ∘ f(u_t).
//! - **residual**: the change of the state in the world, x_t+1 = x_t + f(θ_t, u_t), from the
//!   action and the object's heading (cos θ_t, sin θ_t), as the report's residual model predicts
//!   the displacement of the state.
//!
//! Inputs are (cos φ, sin φ, θ, l) [+ (cos θ_t, sin θ_t)], normalised by the training set's mean
//! and spread; outputs (x, y, θ) are scaled back the same way inside the model.
use planar::{wrap_angle, Pose2, PushAction};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    Absolute,
    Residual,
}

impl std::str::FromStr for ModelKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "absolute" => Ok(ModelKind::Absolute),
            "residual" => Ok(ModelKind::Residual),
            _ => Err(format!("{s:?} is not a model kind (absolute or residual)")),
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ModelKind::Absolute => "absolute",
            ModelKind::Residual => "residual",
        })
    }
}

impl ModelKind {
    pub fn input_dim(self) -> usize {
        match self {
            ModelKind::Absolute => 4,
            ModelKind::Residual => 6,
        }
    }

    /// The network's input for a push with `action` from `before`.
    pub fn features(self, before: &Pose2, action: &PushAction, out: &mut [f32]) {
        let (s, c) = action.phi.sin_cos();
        out[0] = c as f32;
        out[1] = s as f32;
        out[2] = action.theta as f32;
        out[3] = action.length_fraction as f32;
        if self == ModelKind::Residual {
            let (s, c) = before.theta.sin_cos();
            out[4] = c as f32;
            out[5] = s as f32;
        }
    }

    /// What the network should output for the transition `before` -> `after`.
    pub fn target(self, before: &Pose2, after: &Pose2) -> [f64; 3] {
        match self {
            ModelKind::Absolute => before.relative(after).to_array(),
            ModelKind::Residual => [
                after.x - before.x,
                after.y - before.y,
                wrap_angle(after.theta - before.theta),
            ],
        }
    }

    /// The next pose from the network's output.
    pub fn apply(self, before: &Pose2, out: [f64; 3]) -> Pose2 {
        match self {
            ModelKind::Absolute => before.compose(&Pose2::from_array(out)),
            ModelKind::Residual => Pose2::new(
                before.x + out[0],
                before.y + out[1],
                wrap_angle(before.theta + out[2]),
            ),
        }
    }
}

/// The network's shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    pub kind: ModelKind,
    /// Widths of the hidden layers (ReLU after each).
    pub hidden: Vec<usize>,
}

impl Architecture {
    /// The report's size: three hidden layers of 100.
    pub fn report(kind: ModelKind) -> Architecture {
        Architecture {
            kind,
            hidden: vec![100, 100, 100],
        }
    }

    /// (inputs, outputs) of each linear layer.
    pub fn layers(&self) -> Vec<(usize, usize)> {
        let mut dims = vec![self.kind.input_dim()];
        dims.extend(&self.hidden);
        dims.push(3);
        dims.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

/// Input and output scaling, from the training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub input_mean: Vec<f32>,
    pub input_std: Vec<f32>,
    pub output_mean: [f32; 3],
    pub output_std: [f32; 3],
}

/// One epoch's losses (the report's SE(2) loss, means over the set).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Epoch {
    pub epoch: usize,
    pub train_loss: f64,
    pub val_loss: f64,
}

/// `model.json`: everything but the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub format: String,
    pub architecture: Architecture,
    pub normalisation: Normalisation,
    /// The loss's weight of the squared angle error: sqrt((w^2 + l^2) / 12) of the contour.
    pub r_g: f64,
    pub train: crate::config::TrainConfig,
    pub data: crate::data::DataSummary,
    pub train_transitions: usize,
    pub val_transitions: usize,
    pub train_seconds: f64,
    pub curve: Vec<Epoch>,
}

pub const FORMAT: &str = "nerfpush-dynamics-1";
pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const SIDECAR_FILE: &str = "model.json";
pub const CURVE_FILE: &str = "loss.png";

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: {message}")]
    File {
        path: std::path::PathBuf,
        message: String,
    },
}

/// The weights of each linear layer, row-major `[out][in]`, and its bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    pub layers: Vec<(Vec<f32>, Vec<f32>)>,
}

pub fn layer_names(i: usize) -> (String, String) {
    (format!("layer{i}.weight"), format!("layer{i}.bias"))
}

impl Weights {
    pub fn save(&self, dir: &Path, sidecar: &Sidecar) -> Result<(), ModelError> {
        let file_err = |path: &Path, e: &dyn std::fmt::Display| ModelError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, &e))?;
        let dims = sidecar.architecture.layers();
        let fits = self.layers.len() == dims.len()
            && self
                .layers
                .iter()
                .zip(&dims)
                .all(|((w, b), (din, dout))| w.len() == din * dout && b.len() == *dout);
        if !fits {
            return Err(file_err(
                dir,
                &"the weights do not have the sidecar's architecture",
            ));
        }
        let mut tensors = Vec::new();
        for (i, ((w, b), (din, dout))) in self.layers.iter().zip(&dims).enumerate() {
            let (wn, bn) = layer_names(i);
            tensors.push((wn, vec![*dout, *din], w.as_slice()));
            tensors.push((bn, vec![*dout], b.as_slice()));
        }
        write_files(dir, WEIGHTS_FILE, &tensors, SIDECAR_FILE, sidecar)
    }

    /// Loads a model directory; a missing file, another format, or weights of another shape than
    /// the sidecar says are errors that name the file.
    pub fn load(dir: &Path) -> Result<(Weights, Sidecar), ModelError> {
        let err = |path: &Path, message: String| ModelError::File {
            path: path.to_path_buf(),
            message,
        };
        let sp = dir.join(SIDECAR_FILE);
        let text = std::fs::read_to_string(&sp)
            .map_err(|e| err(&sp, format!("{e} (not a dynamics model directory?)")))?;
        let sidecar: Sidecar = serde_json::from_str(&text)
            .map_err(|e| err(&sp, format!("not a dynamics model sidecar: {e}")))?;
        if sidecar.format != FORMAT {
            return Err(err(
                &sp,
                format!("format {:?}, expected {FORMAT:?}", sidecar.format),
            ));
        }
        let wp = dir.join(WEIGHTS_FILE);
        let raw = std::fs::read(&wp).map_err(|e| err(&wp, e.to_string()))?;
        let st = safetensors::SafeTensors::deserialize(&raw)
            .map_err(|e| err(&wp, format!("not a safetensors file: {e}")))?;
        let mut layers = Vec::new();
        let needs = "the sidecar's architecture needs";
        for (i, (din, dout)) in sidecar.architecture.layers().into_iter().enumerate() {
            let (wn, bn) = layer_names(i);
            layers.push((
                f32_tensor(&st, &wp, &wn, &[dout, din], needs)?,
                f32_tensor(&st, &wp, &bn, &[dout], needs)?,
            ));
        }
        let n = &sidecar.normalisation;
        let din = sidecar.architecture.kind.input_dim();
        if n.input_mean.len() != din
            || n.input_std.len() != din
            || n.input_std
                .iter()
                .chain(&n.output_std)
                .any(|s| !(*s > 0.0) || !s.is_finite())
        {
            return Err(err(
                &sp,
                "the normalisation does not fit the architecture or has a zero scale".into(),
            ));
        }
        Ok((Weights { layers }, sidecar))
    }
}

/// Writes `tensors` (name, shape, values) as the safetensors file `weights_file` and `sidecar`
/// as the JSON file `sidecar_file` in `dir`, which is made if missing: a model's files, or its
/// tip head's beside them.
pub(crate) fn write_files(
    dir: &Path,
    weights_file: &str,
    tensors: &[(String, Vec<usize>, &[f32])],
    sidecar_file: &str,
    sidecar: &impl Serialize,
) -> Result<(), ModelError> {
    let file_err = |path: &Path, e: &dyn std::fmt::Display| ModelError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| file_err(dir, &e))?;
    let data: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = tensors
        .iter()
        .zip(&data)
        .map(|((n, shape, _), data)| {
            (
                n.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), data)
                    .expect("shape matches data"),
            )
        })
        .collect();
    let path = dir.join(weights_file);
    safetensors::serialize_to_file(views, None, &path).map_err(|e| file_err(&path, &e))?;
    let path = dir.join(sidecar_file);
    std::fs::write(
        &path,
        serde_json::to_string_pretty(sidecar).expect("serialisable") + "\n",
    )
    .map_err(|e| file_err(&path, &e))
}

/// The F32 tensor `name` of `shape` in `st`, read from `path`; a missing tensor or another
/// shape or type is an error naming the file (`needs` says what asked for the shape).
pub(crate) fn f32_tensor(
    st: &safetensors::SafeTensors<'_>,
    path: &Path,
    name: &str,
    shape: &[usize],
    needs: &str,
) -> Result<Vec<f32>, ModelError> {
    let err = |message: String| ModelError::File {
        path: path.to_path_buf(),
        message,
    };
    let t = st
        .tensor(name)
        .map_err(|e| err(format!("tensor {name}: {e}")))?;
    if t.shape() != shape || t.dtype() != safetensors::Dtype::F32 {
        return Err(err(format!(
            "tensor {name} is {:?} {:?}, {needs} F32 {shape:?}",
            t.dtype(),
            t.shape()
        )));
    }
    Ok(t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_and_apply_are_inverse_and_invariant_to_where_the_object_is() {
        let (before, after) = (Pose2::new(0.5, -0.1, 2.8), Pose2::new(0.53, -0.08, -3.0));
        for kind in [ModelKind::Absolute, ModelKind::Residual] {
            let t = kind.target(&before, &after);
            let back = kind.apply(&before, t);
            assert!(
                back.distance(&after) < 1e-12 && back.angle_distance(&after) < 1e-12,
                "{kind}: {back:?}"
            );
        }
        // The absolute target is the same wherever the pair is moved and turned to.
        let shift = Pose2::new(-0.2, 0.3, 1.1);
        let t0 = ModelKind::Absolute.target(&before, &after);
        let t1 = ModelKind::Absolute.target(&shift.compose(&before), &shift.compose(&after));
        assert!(
            t0.iter().zip(t1).all(|(a, b)| (a - b).abs() < 1e-12),
            "{t0:?} {t1:?}"
        );
        // The residual one only moved: the same; turned, not.
        let moved = |p: &Pose2| Pose2::new(p.x + 0.1, p.y - 0.2, p.theta);
        let t2 = ModelKind::Residual.target(&moved(&before), &moved(&after));
        assert!(ModelKind::Residual
            .target(&before, &after)
            .iter()
            .zip(t2)
            .all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn the_report_architecture_has_three_hidden_layers_of_100() {
        assert_eq!(
            Architecture::report(ModelKind::Absolute).layers(),
            vec![(4, 100), (100, 100), (100, 100), (100, 3)]
        );
        assert_eq!(
            Architecture::report(ModelKind::Residual).layers()[0],
            (6, 100)
        );
        assert_eq!("residual".parse::<ModelKind>(), Ok(ModelKind::Residual));
        assert!("relative".parse::<ModelKind>().is_err());
    }
}

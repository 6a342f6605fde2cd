//! nerf's error type: reading and writing datasets, meshes, images and model directories, refused
//! settings, surface queries, and the tensor operations candle runs.
use std::path::PathBuf;

/// Everything that can fail in nerf.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or directory that could not be read, written or created (`what` says which).
    #[error("{what} {}: {}", path.display(), chain(cause))]
    Io {
        what: String,
        path: PathBuf,
        cause: std::io::Error,
    },
    /// An input directory's file that could not be read; `hint` says what the directory should be.
    #[error("reading {} ({hint}): {}", path.display(), chain(cause))]
    Input {
        path: PathBuf,
        hint: &'static str,
        cause: std::io::Error,
    },
    /// A JSON file that does not parse as what it should be (`expected`, e.g. "valid JSON").
    #[error("{} is not {expected}: {}", path.display(), chain(cause))]
    Parse {
        path: PathBuf,
        expected: &'static str,
        cause: serde_json::Error,
    },
    /// A JSON (de)serialisation error, passed on as serde_json reports it.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A field of a JSON file whose value is refused.
    #[error("{}: bad {field:?}: {}", path.display(), chain(cause))]
    Field {
        path: PathBuf,
        field: &'static str,
        cause: Box<Error>,
    },
    /// A file whose contents are not what they should be (a dataset's transforms, a model's
    /// sidecar or weights, a URDF).
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
    /// A model sidecar whose configuration is refused or gives no model.
    #[error("in {}: {}", path.display(), chain(cause))]
    Sidecar { path: PathBuf, cause: Box<Error> },
    /// A weights file that candle could not write or read (`message` names the file and the step).
    #[error("{message}: {}", chain(cause))]
    Weights {
        message: String,
        cause: candle_core::Error,
    },
    /// An image that could not be read or written (`what` says which).
    #[error("{what} {}: {}", path.display(), chain(cause))]
    Image {
        what: String,
        path: PathBuf,
        cause: image::ImageError,
    },
    /// A URDF that could not be read or parsed.
    #[error("reading URDF {}: {}", path.display(), chain(cause))]
    Urdf {
        path: PathBuf,
        cause: urdf_rs::UrdfError,
    },
    /// Bad settings, arguments or inputs.
    #[error("{0}")]
    Invalid(String),
    /// Training stopped by its stop flag between two steps.
    #[error("training interrupted after {steps} steps")]
    Interrupted { steps: usize },
    /// A tensor operation that failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    /// A surface query that was refused or found no surface.
    #[error(transparent)]
    Surface(#[from] SurfaceError),
}

/// `Result` with nerf's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Why a surface query gave no surface: the request refused, or no density above tau there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    /// A request with NaN, out-of-range or nonsensical parameters, or whose density query failed.
    #[error("invalid query: {0}")]
    Invalid(String),
    /// No density above `tau` in the slice at world height `z_m`.
    #[error("empty surface: no density above tau = {tau} at z = {z_m} m")]
    Empty { z_m: f64, tau: f64 },
}

/// An error and its sources, each after ": ": a cause as error reports printed it before this type.
pub(crate) struct Chain<'a>(&'a (dyn std::error::Error + 'static));

pub(crate) fn chain<'a>(e: &'a (dyn std::error::Error + 'static)) -> Chain<'a> {
    Chain(e)
}

impl std::fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)?;
        let mut source = self.0.source();
        while let Some(e) = source {
            write!(f, ": {e}")?;
            source = e.source();
        }
        Ok(())
    }
}

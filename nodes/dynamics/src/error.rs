//! dynamics' error type: what fails in reading bags, training, writing and loading models, and
//! the dynamics node on DDS.
use crate::data::DataError;
use crate::model::ModelError;
use std::path::PathBuf;

/// Everything that can fail in dynamics.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad settings or inputs: no data to train on, no r_g, two models of one kind.
    #[error("{0}")]
    Invalid(String),
    /// Training stopped by its stop flag (a Ctrl-C) after this many epochs.
    #[error("training interrupted after {0} epochs")]
    Interrupted(usize),
    /// The loss-curve PNG could not be written.
    #[error("writing {}: {}", path.display(), chain(cause))]
    Png {
        path: PathBuf,
        cause: image::ImageError,
    },
    /// A candle tensor operation of training failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    /// A model directory that could not be written or loaded.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Bags that could not be found or read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The node's endpoints on DDS failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
}

/// `Result` with dynamics' [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An error and its sources, each after ": ": a cause as error reports printed it before this type.
struct Chain<'a>(&'a (dyn std::error::Error + 'static));

fn chain<'a>(e: &'a (dyn std::error::Error + 'static)) -> Chain<'a> {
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

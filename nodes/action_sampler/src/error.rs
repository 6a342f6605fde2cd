//! action_sampler's error type: what fails in the node's settings, the surface fetched from
//! surface_server, and the action_sampler node on DDS.
use planar::polygon::ContourError;

/// Everything that can fail in action_sampler.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad setting or argument (a push height, seed or trajectory length out of range).
    #[error("{0}")]
    Invalid(String),
    /// surface_server answered that it has no contour at push height.
    #[error("surface_server has no contour at push height z = {z_m} m: {message}")]
    NoContour { z_m: f64, message: String },
    /// surface_server's contour is not a polygon actions can be grounded on.
    #[error("surface_server's contour: {cause}")]
    Contour { cause: ContourError },
    /// A ros2-client/rustdds call failed; the text holds what was done and its Debug value.
    #[error("{0}")]
    Dds(String),
    /// The node's endpoints on DDS, or a call to surface_server, failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
}

/// `Result` with action_sampler's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

//! surface_server's error type: what fails in loading the NeRF, finding the slice height, querying
//! the surface and drawing it, and the surface_server node on DDS.

/// Everything that can fail in surface_server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad setting or argument (no height given for a model that names no object).
    #[error("{0}")]
    Invalid(String),
    /// A ros2-client/rustdds call failed; the text is its Debug value.
    #[error("{0}")]
    Dds(String),
    /// A surface query that was refused or found no surface.
    #[error(transparent)]
    Surface(#[from] nerf::surface::SurfaceError),
    /// The NeRF could not be loaded, or its figure drawn.
    #[error(transparent)]
    Nerf(#[from] nerf::Error),
    /// The object's info (its slice height) could not be read.
    #[error(transparent)]
    Assets(#[from] assets::Error),
    /// The node's endpoints on DDS failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
}

/// `Result` with surface_server's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

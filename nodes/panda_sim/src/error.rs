//! panda_sim's error type: what fails in building the world and its arm from the URDFs, carrying
//! out and replaying pushes, and the panda_sim node on DDS.
use crate::description::DescriptionError;
use crate::headless::HeadlessError;
use crate::kinematics::{ChainError, IkError};
use crate::replay::ReplayError;
use crate::tf::TreeError;
use crate::world::WorldError;

/// Everything that can fail in panda_sim.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad setting or argument (the node's `--start`).
    #[error("{0}")]
    Invalid(String),
    /// A ros2-client/rustdds call failed; the text is its Debug value.
    #[error("{0}")]
    Dds(String),
    /// The robot description could not be made for `/robot_description`.
    #[error("the robot description: {cause}")]
    Description { cause: DescriptionError },
    /// The world could not be built or restarted.
    #[error(transparent)]
    World(#[from] WorldError),
    /// A push or picture without DDS failed.
    #[error(transparent)]
    Headless(#[from] HeadlessError),
    /// The arm's kinematic chain could not be read from the URDF.
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// Inverse kinematics found no solution.
    #[error(transparent)]
    Ik(#[from] IkError),
    /// The URDF's links are not a tf tree.
    #[error(transparent)]
    Tree(#[from] TreeError),
    /// Recorded pushes could not be read or carried out again.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The node's endpoints on DDS failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
}

/// `Result` with panda_sim's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

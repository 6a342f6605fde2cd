//! orchestra's error type: what fails in starting, watching and stopping the nodes' processes, the
//! pipeline's stages, collection, the soak, runs, evaluations, replay checks and benchmarks.
use graph::bag::BagError;
use graph::context::ContextError;
use graph::ros_args::RosArgsError;
use nerfpush_msgs::cdr::CdrError;
use planar::polygon::ContourError;
use std::path::PathBuf;

/// Everything that can fail in orchestra.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad settings, arguments or inputs, or something they name that is not there (a binary, a
    /// model, a node of launch.json, the messages a replay check needs in a bag).
    #[error("{0}")]
    Invalid(String),
    /// A command line that its node's parser refuses (`what` says whose, and what it was).
    #[error("{what}: {cause}")]
    Cli { what: String, cause: clap::Error },
    /// ROS arguments that do not split from a node's command line (`what` says whose).
    #[error("{what}: {cause}")]
    RosArgs { what: String, cause: RosArgsError },
    /// A node or peer process that exited, failed, or did not stop and was killed.
    #[error("{0}")]
    Process(String),
    /// Something that did not happen in time: a node not ready, a topic not matched, an answer lost.
    #[error("{0}")]
    Timeout(String),
    /// Stopped by the stop flag (a Ctrl-C) before it was done.
    #[error("{0}")]
    Interrupted(String),
    /// A node that refused what it was asked (a goal, a reset, a parameter) or answered a failure.
    #[error("{0}")]
    Refused(String),
    /// A ros2-client/rustdds call failed; the text holds what was done and its Debug value.
    #[error("{0}")]
    Dds(String),
    /// An operating system call on no one file that failed: a process that could not be started,
    /// a directory not moved, a file not read (`what` says which, and on what).
    #[error("{what}: {}", chain(cause))]
    System { what: String, cause: std::io::Error },
    /// A file or directory that could not be written or created, or a binary not started (`what`
    /// says which).
    #[error("{what} {}: {}", path.display(), chain(cause))]
    Io {
        what: String,
        path: PathBuf,
        cause: std::io::Error,
    },
    /// An I/O error as std reports it, at the call sites that never named a file.
    #[error(transparent)]
    RawIo(#[from] std::io::Error),
    /// JSON that does not parse as what it should be (`what` says what it is and what it is not).
    #[error("{what}: {}", chain(cause))]
    Parse {
        what: String,
        cause: serde_json::Error,
    },
    /// A value that does not encode as JSON, or JSON that does not decode, passed on as serde_json
    /// reports it.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A recorded message that does not decode (`what` names its topic).
    #[error("{what}: {cause}")]
    Decode { what: String, cause: CdrError },
    /// A recorded `/surface/contour` that is not a contour.
    #[error("/surface/contour: {cause}")]
    Contour { cause: ContourError },
    /// A figure that could not be written.
    #[error("writing {}: {}", path.display(), chain(cause))]
    Png {
        path: PathBuf,
        cause: image::ImageError,
    },
    /// The NeRF model a replay check or the oracle grounds its pushes on could not be loaded.
    #[error("the NeRF model {}: {}", path.display(), chain(cause))]
    NerfModel {
        path: PathBuf,
        cause: Box<nerf::Error>,
    },
    /// The launch description that could not be loaded.
    #[error("the launch description {}: {}", path.display(), chain(cause))]
    Description { path: PathBuf, cause: Box<Error> },
    /// An evaluation's JSON file that could not be read or does not parse.
    #[error("{}: not an evaluation's JSON: {}", path.display(), chain(cause))]
    NotEvaluation { path: PathBuf, cause: Box<Error> },
    /// The evaluations given with `--beside` that could not be read.
    #[error("--beside {}", chain(cause))]
    Beside { cause: Box<Error> },
    /// An object's evaluation stopped by a failed job or trial (`failure` says which and why).
    #[error("{object}: {failure}; the trials finished so far are in the report")]
    Evaluation { object: String, failure: String },
    /// The graph's own node, its endpoints on DDS, a config file or a recording failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
    /// The DDS settings of the environment are bad, or a participant could not be made.
    #[error(transparent)]
    DdsContext(#[from] ContextError),
    /// A bag that could not be opened or read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The assets could not be installed, or an object's info read.
    #[error(transparent)]
    Assets(#[from] assets::Error),
    /// A NeRF stage (rendering, training, loading, evaluating) failed.
    #[error(transparent)]
    Nerf(#[from] nerf::Error),
    /// A surface query that was refused or found no surface.
    #[error(transparent)]
    Surface(#[from] nerf::surface::SurfaceError),
    /// surface_server's library (a slice height) failed.
    #[error(transparent)]
    SurfaceServer(#[from] surface_server::Error),
    /// A dynamics stage (training, its bags, its models) failed.
    #[error(transparent)]
    Dynamics(#[from] dynamics::Error),
    /// A dynamics model directory that could not be loaded.
    #[error(transparent)]
    DynamicsModel(#[from] dynamics::model::ModelError),
    /// Push bags that could not be found or read for a dynamics model.
    #[error(transparent)]
    DynamicsData(#[from] dynamics::data::DataError),
    /// mppi's settings or model could not be resolved.
    #[error(transparent)]
    Mppi(#[from] mppi::Error),
    /// MPPI could not plan.
    #[error(transparent)]
    Plan(#[from] mppi::PlanError),
    /// action_sampler's surface could not be fetched.
    #[error(transparent)]
    ActionSampler(#[from] action_sampler::Error),
    /// A simulator world that could not be built or restarted.
    #[error(transparent)]
    World(#[from] panda_sim::world::WorldError),
}

/// `Result` with orchestra's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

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

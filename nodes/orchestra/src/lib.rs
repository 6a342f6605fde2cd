//! The graph's orchestration, as a library the `nerfpush` command line calls: node processes
//! started as a user starts them (`procs`), the launch description and its graph (`launch`), the
//! pipeline's cached stages (`stages`), random-push collection (`collect`), the panda_sim soak
//! (`soak`), the main job's episode and its report and figure (`episode`, `report`, `figure`),
//! the evaluation (`eval` runs it, `eval_report` is its data, `oracle` the privileged planner,
//! `eval_figure` its figure), a NeRF model against its object (`nerf_eval`), the report's
//! Table I for our objects (`table`), the checks that replay a bag through the nodes' libraries
//! (`replay`), and the benchmarks' graphs: the dynamics server and MPPI (`bench_models`), a DDS
//! round trip and the recorder under load (`bench_dds`).
pub mod bench_body;
pub mod bench_dds;
pub mod bench_models;
pub mod collect;
pub mod episode;
mod error;
pub mod eval;
pub mod eval_figure;
pub mod eval_report;
pub mod figure;
pub mod launch;
pub mod nerf_eval;
pub mod oracle;
pub mod procs;
pub mod replay;
pub mod report;
pub mod soak;
pub mod stages;
pub mod table;

pub use error::{Error, Result};

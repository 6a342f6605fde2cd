//! The `nerfpush` command line's subcommands, shared by the `nerfpush` and `recorder` binaries.
pub mod bench;
pub mod bench_models;
pub mod cli_bag;
pub mod collect;
pub mod dynamics;
pub mod episode;
pub mod eval;
pub mod launch;
pub mod msgs;
pub mod nerf;
pub mod procs;
pub mod replay;
pub mod report;
pub mod sim;
pub mod soak;
pub mod stages;
pub mod topic;

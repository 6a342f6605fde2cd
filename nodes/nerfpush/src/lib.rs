//! The `nerfpush` command line's subcommands, shared by the `nerfpush` and `recorder` binaries;
//! the orchestration they drive is the `orchestra` library's.
pub mod bench;
pub mod cli_bag;
pub mod collect;
pub mod dynamics;
pub mod msgs;
pub mod nerf;
pub mod sim;
pub mod topic;

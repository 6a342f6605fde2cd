//! What the graph tests share: the binaries beside `nerfpush`, the data directory, processes that
//! die with the test, unique domains, and a small cube NeRF trained once per test run.
#![allow(dead_code)]
use graph::process::ChildGuard;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn data() -> PathBuf {
    std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("data"))
}

pub fn nerfpush() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_nerfpush"))
}

/// A node binary built beside `nerfpush` by `cargo build --bins` (tests/run does).
pub fn bin(name: &str) -> PathBuf {
    let p = nerfpush().with_file_name(name);
    assert!(
        p.exists(),
        "{} not built: cargo build --workspace --bins",
        p.display()
    );
    p
}

/// `name ARGS` in ROS domain `domain`, as a user starts it.
pub fn start(name: &str, args: &[&str], domain: u16) -> ChildGuard {
    ChildGuard::interrupt_first(
        Command::new(bin(name))
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("NERFPUSH_DATA", data())
            .stdin(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}")),
        std::time::Duration::from_secs(2),
    )
}

/// `nerfpush ARGS`, its stdout; fails the test with its stderr if it fails.
pub fn run(args: &[&str], domain: u16) -> String {
    let out = Command::new(nerfpush())
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("NERFPUSH_DATA", data())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "nerfpush {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A cube NeRF small enough for CI (60 views of 128 px, 600 steps: about 20 s), trained once per
/// run into target/test-fixtures/ and reused.
pub fn small_cube_nerf() -> &'static Path {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL.get_or_init(|| {
        let dir = nerfpush()
            .parent()
            .unwrap()
            .parent()
            .unwrap()
            .join("test-fixtures/cube-nerf");
        let (dataset, model) = (dir.join("dataset"), dir.join("model"));
        if !model.join("model.json").exists() {
            let _ = std::fs::remove_dir_all(&dir);
            run(
                &[
                    "nerf",
                    "render",
                    "--object",
                    "cube",
                    "--out",
                    dataset.to_str().unwrap(),
                    "--views",
                    "60",
                    "--size",
                    "128",
                ],
                0,
            );
            let tmp = dir.join("model.partial");
            run(
                &[
                    "nerf",
                    "train",
                    "--data",
                    dataset.to_str().unwrap(),
                    "--out",
                    tmp.to_str().unwrap(),
                    "--steps",
                    "600",
                    "--max-seconds",
                    "900",
                    "--samples",
                    "8192",
                    "--log2-table-size",
                    "14",
                    "--max-resolution",
                    "256",
                ],
                0,
            );
            std::fs::rename(&tmp, &model).unwrap();
        }
        model
    })
}

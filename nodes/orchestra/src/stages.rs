//! The pipeline's stages, each cached under the data directory and made only when missing:
//! assets, the object's renders and NeRF (`nerf/<object>/`), its push data
//! (`dynamics/<object>/pushes/`) and its dynamics models (`dynamics/<object>/<kind>/`). A stage is
//! made by running this program's own subcommand, as a user would, so its progress shows.
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// How the stages are made when missing.
#[derive(Debug, Clone)]
pub struct StageOptions {
    /// Wall time of a NeRF training (s).
    pub nerf_seconds: f64,
    pub pushes: usize,
    pub workers: usize,
    pub trajectory_length: u32,
    pub epochs: usize,
}

impl Default for StageOptions {
    fn default() -> Self {
        StageOptions {
            nerf_seconds: 120.0,
            pushes: 5000,
            workers: 2,
            trajectory_length: 10,
            epochs: 1000,
        }
    }
}

/// `nerfpush ARGS` as a child; its stdout goes to our stderr with its progress, so a stage never
/// writes into the `--json` output of the command that needed it.
fn nerfpush(args: &[&str]) -> Result<()> {
    // This very executable. On Linux by /proc/self/exe, which still runs it when its file was
    // replaced meanwhile: `cargo build` during an hour of stages left `current_exe()` naming
    // "nerfpush (deleted)", and the next stage failed to start.
    let proc_exe = Path::new("/proc/self/exe");
    let exe = if proc_exe.exists() {
        proc_exe.to_path_buf()
    } else {
        std::env::current_exe()?
    };
    let status = Command::new(&exe)
        .args(args)
        .stdout(std::io::stderr())
        .status()
        .with_context(|| format!("running {} {}", exe.display(), args.join(" ")))?;
    if !status.success() {
        bail!("nerfpush {} failed ({status})", args.join(" "));
    }
    Ok(())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap_or_default()
}

/// `nerfpush assets` (a no-op when installed).
pub fn assets(data: &Path) -> Result<()> {
    assets::install(data).map(|_| ())
}

/// The object's NeRF model directory, rendered and trained if missing.
pub fn nerf(data: &Path, object: &str, opts: &StageOptions) -> Result<PathBuf> {
    let dir = data.join("nerf").join(object);
    let (dataset, model) = (dir.join("dataset"), dir.join("model"));
    if !dataset.join("transforms_train.json").exists() {
        eprintln!(
            "stage: rendering {object}'s dataset into {}",
            dataset.display()
        );
        nerfpush(&["nerf", "render", "--object", object, "--out", s(&dataset)])?;
    }
    if !model.join("model.json").exists() {
        eprintln!(
            "stage: training {object}'s NeRF for {} s into {}",
            opts.nerf_seconds,
            model.display()
        );
        nerfpush(&[
            "nerf",
            "train",
            "--data",
            s(&dataset),
            "--out",
            s(&model),
            "--steps",
            "100000",
            "--max-seconds",
            &opts.nerf_seconds.to_string(),
        ])?;
    }
    Ok(model)
}

/// The object's push data (a directory of worker bags), collected if missing.
pub fn pushes(data: &Path, object: &str, opts: &StageOptions) -> Result<PathBuf> {
    let dir = data.join("dynamics").join(object).join("pushes");
    let done = dir.join(".complete");
    if done.exists() {
        return Ok(dir);
    }
    let model = nerf(data, object, opts)?;
    if dir.exists() {
        // A collection that did not finish: its bags are kept aside, not mixed in.
        let aside = dir.with_extension(format!("incomplete-{}", std::process::id()));
        std::fs::rename(&dir, &aside).with_context(|| format!("moving {} aside", dir.display()))?;
        eprintln!(
            "stage: an unfinished collection was moved to {}",
            aside.display()
        );
    }
    eprintln!(
        "stage: collecting {} pushes of {object} into {}",
        opts.pushes,
        dir.display()
    );
    nerfpush(&[
        "collect",
        "--object",
        object,
        "--pushes",
        &opts.pushes.to_string(),
        "--workers",
        &opts.workers.to_string(),
        "--trajectory-length",
        &opts.trajectory_length.to_string(),
        "--model",
        s(&model),
        "--out",
        s(&dir),
    ])?;
    std::fs::write(&done, format!("{} pushes\n", opts.pushes))?;
    Ok(dir)
}

/// The object's dynamics model of `kind` ("absolute" or "residual"), trained if missing.
pub fn dynamics(data: &Path, object: &str, kind: &str, opts: &StageOptions) -> Result<PathBuf> {
    let out = data.join("dynamics").join(object).join(kind);
    if out.join("model.json").exists() {
        return Ok(out);
    }
    let bags = pushes(data, object, opts)?;
    eprintln!(
        "stage: training {object}'s {kind} model into {}",
        out.display()
    );
    nerfpush(&[
        "dynamics",
        "train",
        "--bag",
        s(&bags),
        "--model",
        kind,
        "--out",
        s(&out),
        "--epochs",
        &opts.epochs.to_string(),
    ])?;
    Ok(out)
}

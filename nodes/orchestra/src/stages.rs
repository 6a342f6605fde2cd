//! The pipeline's stages, each cached under the data directory and made only when missing:
//! assets, the object's renders and NeRF (`nerf/<object>/`), its push data
//! (`dynamics/<object>/pushes/`) and its dynamics models (`dynamics/<object>/<kind>/`). A stage
//! is made in this process by the same functions the subcommands call (`nerf render`, `nerf
//! train`, `collect`, `dynamics train`), with typed settings, its progress on stderr; Ctrl-C
//! (the caller's stop flag) stops it between two steps, and a stopped stage writes nothing it
//! would later take for done.
use crate::collect::{collect, CollectConfig};
use crate::{Error, Result};
use assets::ObjectInfo;
use candle_core::Device;
use dynamics::{FitReport, ModelKind};
use nerf::mesh::ColoredMesh;
use nerf::render::{self, RenderOptions};
use nerf::{ModelConfig, TrainConfig};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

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

/// A stage's NeRF training runs on its wall-time budget: this many steps is more than fit in it.
pub const NERF_STAGE_STEPS: usize = 100_000;

impl Default for StageOptions {
    /// Two minutes of NeRF training, the collection's and the dynamics training's own defaults.
    fn default() -> Self {
        let collect = CollectConfig::default();
        StageOptions {
            nerf_seconds: 120.0,
            pushes: collect.pushes,
            workers: collect.workers,
            trajectory_length: collect.trajectory_length,
            epochs: dynamics::TrainConfig::default().epochs,
        }
    }
}

/// `nerfpush assets` (a no-op when installed).
pub fn assets(data: &Path) -> Result<()> {
    assets::install(data)?;
    Ok(())
}

/// The object's visual mesh (object frame) and its info, from the assets' URDF.
pub fn object_mesh(data: &Path, name: &str) -> Result<(ObjectInfo, ColoredMesh)> {
    let info = ObjectInfo::load(data, name)?;
    let mesh = ColoredMesh::from_urdf_visuals(&info.urdf_path(data))?;
    Ok((info, mesh))
}

/// Renders `object`'s posed views into the dataset directory `out` (`nerfpush nerf render`).
pub fn render_dataset(data: &Path, object: &str, out: &Path, opt: &RenderOptions) -> Result<()> {
    let (info, mesh) = object_mesh(data, object)?;
    let frame = render::frame_for(&mesh, &info.name, info.com_height_m);
    let t = Instant::now();
    render::write_dataset(&mesh, &frame, out, opt)?;
    eprintln!(
        "rendered {} ({} triangles): {} + {} + {} views of {} px in {:.1} s into {}",
        object,
        mesh.triangles.len(),
        opt.train_views,
        opt.val_views,
        opt.test_views,
        opt.size,
        t.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// What a NeRF training gave (`nerfpush nerf train --json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct NerfTrainReport {
    pub final_psnr_db: f64,
    pub model: PathBuf,
    pub occupied_fraction: f64,
    /// "val" when the dataset has a validation split, else "train batches".
    pub psnr_split: &'static str,
    pub steps: usize,
    pub train_seconds: f64,
}

/// Trains a NeRF on the dataset directory `dataset` and writes the model directory `out`, with a
/// progress bar on stderr (`nerfpush nerf train`).
pub fn train_nerf(
    dataset: &Path,
    out: &Path,
    model: ModelConfig,
    settings: TrainConfig,
    stop: &AtomicBool,
) -> Result<NerfTrainReport> {
    let data = nerf::dataset::Dataset::load(dataset, "train")?;
    eprintln!(
        "training on {} images ({} pixels) from {}",
        data.images.len(),
        data.pixel_count(),
        dataset.display()
    );
    let bar = indicatif::ProgressBar::new(settings.steps as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] step {pos}/{len} {msg}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    let mut smooth = None::<f64>;
    let (model, sidecar) = nerf::train_until(&data, model, settings, &Device::Cpu, stop, |e| {
        let s = smooth.map_or(e.loss, |s| 0.95 * s + 0.05 * e.loss);
        smooth = Some(s);
        bar.set_position(e.step as u64);
        bar.set_message(format!(
            "loss {:.5} psnr {:.2} dB, {} rays, {} samples",
            s,
            nerf::psnr(s),
            e.rays,
            e.samples
        ));
    })?;
    bar.finish();
    let val = match nerf::dataset::Dataset::load(dataset, "val") {
        Ok(v) => Some(nerf::test_psnr(&model, &v)?.0),
        Err(_) => None,
    };
    let final_psnr_db = val.unwrap_or_else(|| nerf::psnr(smooth.unwrap_or(1.0)));
    model.save(out, &sidecar)?;
    Ok(NerfTrainReport {
        final_psnr_db,
        model: out.to_path_buf(),
        occupied_fraction: model.occupied_fraction(),
        psnr_split: if val.is_some() {
            "val"
        } else {
            "train batches"
        },
        steps: sidecar.steps,
        train_seconds: sidecar.train_seconds,
    })
}

/// Trains a dynamics model of `kind` on push bags into `out`, with a progress bar on stderr
/// (`nerfpush dynamics train`).
pub fn train_dynamics(
    bags: &[PathBuf],
    kind: ModelKind,
    cfg: &dynamics::TrainConfig,
    r_g: Option<f64>,
    out: &Path,
    stop: &AtomicBool,
) -> Result<FitReport> {
    if out.join("model.json").exists() {
        return Err(Error::Invalid(format!(
            "{} holds a model already; choose another --out",
            out.display()
        )));
    }
    let bar = indicatif::ProgressBar::new(cfg.epochs as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "train {prefix} {bar:40} epoch {pos}/{len} {msg} ({elapsed_precise})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(kind.to_string());
    let r = dynamics::fit_until(bags, kind, cfg, r_g, out, stop, |e| {
        bar.set_position(e.epoch as u64);
        bar.set_message(format!("train {:.3e} val {:.3e}", e.train_loss, e.val_loss));
    })?;
    bar.finish_and_clear();
    Ok(r)
}

/// The object's NeRF model directory, rendered and trained if missing.
pub fn nerf(data: &Path, object: &str, opts: &StageOptions, stop: &AtomicBool) -> Result<PathBuf> {
    let dir = data.join("nerf").join(object);
    let (dataset, model) = (dir.join("dataset"), dir.join("model"));
    if !dataset.join("transforms_train.json").exists() {
        eprintln!(
            "stage: rendering {object}'s dataset into {}",
            dataset.display()
        );
        render_dataset(data, object, &dataset, &RenderOptions::default())?;
    }
    if !model.join("model.json").exists() {
        eprintln!(
            "stage: training {object}'s NeRF for {} s into {}",
            opts.nerf_seconds,
            model.display()
        );
        let settings = TrainConfig {
            steps: NERF_STAGE_STEPS,
            max_seconds: opts.nerf_seconds,
            ..TrainConfig::default()
        };
        train_nerf(&dataset, &model, ModelConfig::default(), settings, stop)?;
    }
    Ok(model)
}

/// Where the pushes stage keeps `object`'s bags (a `.complete` marker once they are all there).
fn pushes_dir(data: &Path, object: &str) -> PathBuf {
    data.join("dynamics").join(object).join("pushes")
}

/// What a collection was made on, in its `.complete` marker: the simulator's revision and the
/// objects' asset format. Pushes made on another world are not this world's pushes.
fn world_stamp() -> String {
    let format = assets::objects::OBJECT_FORMAT;
    format!(
        "world: simulator revision {}, objects format {}",
        panda_sim::world::WORLD_REVISION,
        format.split(':').next().unwrap_or(format)
    )
}

#[derive(Debug, PartialEq)]
enum Collection {
    Missing,
    Current,
    /// Complete, but made on another world (an older simulator or older object parts).
    Stale,
}

fn collection(dir: &Path) -> Collection {
    match std::fs::read_to_string(dir.join(".complete")) {
        Err(_) => Collection::Missing,
        Ok(text) if text.lines().any(|l| l == world_stamp()) => Collection::Current,
        Ok(_) => Collection::Stale,
    }
}

/// Renames `dir` to `<dir>.<suffix>`; the new path.
fn move_aside(dir: &Path, suffix: &str) -> Result<PathBuf> {
    let aside = dir.with_extension(suffix);
    std::fs::rename(dir, &aside).map_err(|cause| Error::System {
        what: format!("moving {} aside", dir.display()),
        cause,
    })?;
    Ok(aside)
}

/// Moves `object`'s stale collection and the models trained on it aside (`<dir>.stale-<pid>`).
fn set_aside_stale(data: &Path, object: &str) -> Result<()> {
    let base = data.join("dynamics").join(object);
    let suffix = format!("stale-{}", std::process::id());
    for name in ["pushes", "absolute", "residual"] {
        let dir = base.join(name);
        if !dir.exists() {
            continue;
        }
        let aside = move_aside(&dir, &suffix)?;
        eprintln!(
            "stage: {} was made on an older world ({} now): moved to {}",
            dir.display(),
            world_stamp(),
            aside.display()
        );
    }
    Ok(())
}

/// The object's push data (a directory of worker bags), collected if missing or made on an
/// older world (then it and the models trained on it are moved aside).
pub fn pushes(
    data: &Path,
    object: &str,
    opts: &StageOptions,
    stop: &AtomicBool,
) -> Result<PathBuf> {
    let dir = pushes_dir(data, object);
    let done = dir.join(".complete");
    match collection(&dir) {
        Collection::Current => return Ok(dir),
        Collection::Stale => set_aside_stale(data, object)?,
        Collection::Missing => {}
    }
    let model = nerf(data, object, opts, stop)?;
    if dir.exists() {
        // A collection that did not finish: its bags are kept aside, not mixed in.
        let aside = move_aside(&dir, &format!("incomplete-{}", std::process::id()))?;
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
    let cfg = CollectConfig {
        object: object.to_string(),
        pushes: opts.pushes,
        workers: opts.workers,
        trajectory_length: opts.trajectory_length,
        model: Some(model),
        out: dir.clone(),
        ..CollectConfig::default()
    };
    let r = collect(&cfg, stop)?;
    if stop.load(Ordering::Relaxed) {
        return Err(Error::Interrupted(format!(
            "collection interrupted after {} pushes; its bags in {} are set aside next time",
            r.pushes,
            dir.display()
        )));
    }
    std::fs::write(
        &done,
        format!("{} pushes\n{}\n", opts.pushes, world_stamp()),
    )?;
    Ok(dir)
}

/// The object's dynamics model of `kind`, trained if missing.
pub fn dynamics(
    data: &Path,
    object: &str,
    kind: ModelKind,
    opts: &StageOptions,
    stop: &AtomicBool,
) -> Result<PathBuf> {
    let out = data.join("dynamics").join(object).join(kind.to_string());
    let cfg = dynamics::TrainConfig {
        epochs: opts.epochs,
        ..dynamics::TrainConfig::default()
    };
    // A model of pushes from an older world is remade with them; one without its pushes here
    // (copied in by hand) is kept.
    let stale = collection(&pushes_dir(data, object)) == Collection::Stale;
    if out.join("model.json").exists() && !stale {
        // A model cached before tip heads were trained beside models gets its head from the
        // same pushes (seconds), where they are still there.
        let bags = pushes_dir(data, object);
        if !dynamics::TipHead::exists(&out) && bags.join(".complete").exists() {
            eprintln!("stage: training {object}'s tip head into {}", out.display());
            dynamics::fit_tip(&[bags], &cfg, &out, stop)?;
        }
        return Ok(out);
    }
    let bags = pushes(data, object, opts, stop)?;
    eprintln!(
        "stage: training {object}'s {kind} model into {}",
        out.display()
    );
    train_dynamics(&[bags], kind, &cfg, None, &out, stop)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pushes_from_an_older_world_are_set_aside_with_their_models() {
        let data = tempfile::tempdir().unwrap();
        let base = data.path().join("dynamics/clamp");
        let dir = pushes_dir(data.path(), "clamp");
        assert_eq!(collection(&dir), Collection::Missing);
        // A marker from before the world was stamped, and a model trained on those pushes.
        std::fs::create_dir_all(base.join("absolute")).unwrap();
        std::fs::write(base.join("absolute/model.json"), "{}").unwrap();
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(".complete"), "5000 pushes\n").unwrap();
        assert_eq!(collection(&dir), Collection::Stale);
        set_aside_stale(data.path(), "clamp").unwrap();
        assert!(!dir.exists() && !base.join("absolute").exists());
        let aside = format!("stale-{}", std::process::id());
        assert!(base.join(format!("pushes.{aside}/.complete")).exists());
        assert!(base.join(format!("absolute.{aside}/model.json")).exists());
        // A marker with this world's stamp is current.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(".complete"),
            format!("5000 pushes\n{}\n", world_stamp()),
        )
        .unwrap();
        assert_eq!(collection(&dir), Collection::Current);
        assert!(world_stamp().contains(&panda_sim::world::WORLD_REVISION.to_string()));
    }
}

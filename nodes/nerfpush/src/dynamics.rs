//! `nerfpush dynamics train` and `nerfpush dynamics table` (the report's Table I).
use anyhow::{anyhow, Result};
use clap::{Args, Subcommand};
use dynamics::{FitReport, ModelKind, TrainConfig};
use orchestra::stages::{self, StageOptions};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum DynamicsCommand {
    /// Train a model on push bags (read straight from the bags).
    Train(TrainArgs),
    /// The report's Table I: both models per object, collecting and training what is missing.
    Table(TableArgs),
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Bags, or directories holding bags (nerfpush collect's output).
    #[arg(long = "bag", required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// absolute or residual.
    #[arg(long)]
    pub model: ModelKind,
    /// The model directory to write.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    pub epochs: usize,
    #[arg(long, default_value_t = TrainConfig::default().learning_rate)]
    pub learning_rate: f64,
    #[arg(long, default_value_t = TrainConfig::default().batch_size)]
    pub batch_size: usize,
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
    /// Hidden layer widths.
    #[arg(long, value_delimiter = ',', default_values_t = TrainConfig::default().hidden)]
    pub hidden: Vec<usize>,
    /// r_g of the loss (default: from the bags' /surface/contour).
    #[arg(long)]
    pub r_g: Option<f64>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct TableArgs {
    #[arg(long, value_delimiter = ',', default_value = "cube,clamp,link6,link7")]
    pub objects: Vec<String>,
    /// Pushes to collect per object when its data is missing.
    #[arg(long, default_value_t = StageOptions::default().pushes)]
    pub pushes: usize,
    #[arg(long, default_value_t = StageOptions::default().workers)]
    pub workers: usize,
    #[arg(long, default_value_t = StageOptions::default().epochs)]
    pub epochs: usize,
    /// NeRF training time when an object's NeRF is missing (s).
    #[arg(long, default_value_t = StageOptions::default().nerf_seconds)]
    pub nerf_seconds: f64,
    #[arg(long)]
    pub json: bool,
}

/// The report's Table I (train, validation loss after 1000 epochs).
pub const REPORT_TABLE: &[(&str, &str, f64, f64)] = &[
    ("link7", "absolute", 0.000457, 0.000804),
    ("link7", "residual", 0.000478, 0.000838),
    ("link6", "absolute", 0.001572, 0.002055),
    ("link6", "residual", 0.001309, 0.002684),
    ("cube", "absolute", 0.000834, 0.001564),
    ("cube", "residual", 0.000741, 0.001718),
];

fn report_row(object: &str, kind: &str) -> Option<(f64, f64)> {
    REPORT_TABLE
        .iter()
        .find(|r| r.0 == object && r.1 == kind)
        .map(|r| (r.2, r.3))
}

pub fn run(command: DynamicsCommand) -> Result<()> {
    match command {
        DynamicsCommand::Train(a) => train(a),
        DynamicsCommand::Table(a) => table(a),
    }
}

fn train(a: TrainArgs) -> Result<()> {
    let cfg = TrainConfig {
        epochs: a.epochs,
        learning_rate: a.learning_rate,
        batch_size: a.batch_size,
        seed: a.seed,
        hidden: a.hidden.clone(),
        ..TrainConfig::default()
    };
    let stop = graph::process::stop_flag()?;
    let r = stages::train_dynamics(&a.bags, a.model, &cfg, a.r_g, &a.out, &stop)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_fit(&r);
    }
    Ok(())
}

fn print_fit(r: &FitReport) {
    println!(
        "{} model: train loss {:.6}, validation loss {:.6} after {} transitions ({} validation) in {:.1} s; 5-push open loop {:.1} mm, {:.2} deg (mean, {} runs); r_g {:.4}; in {}",
        r.kind,
        r.train_loss,
        r.val_loss,
        r.train_transitions,
        r.val_transitions,
        r.train_seconds,
        r.open_loop.pos_mm_mean,
        r.open_loop.ang_deg_mean,
        r.open_loop.windows,
        r.r_g,
        r.out.display()
    );
}

/// One row of the table, read back from the model's sidecar and evaluated on its data.
fn row(
    data: &std::path::Path,
    object: &str,
    kind: &str,
    opts: &StageOptions,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<serde_json::Value> {
    let model: ModelKind = kind.parse().map_err(|e: String| anyhow!(e))?;
    let dir = stages::dynamics(data, object, model, opts, stop)?;
    let (mut p, side) = dynamics::Predictor::load(&dir)?;
    let last = side.curve.last().copied();
    let bags: Vec<PathBuf> = side.data.bags.iter().map(PathBuf::from).collect();
    let (ts, _) = dynamics::data::load(&bags)?;
    let (_, val) = dynamics::data::split(&ts, side.train.val_fraction, side.train.seed);
    let ol = dynamics::eval::open_loop(&mut p, &val, 5);
    let mut v = serde_json::json!({
        "train_loss": last.map(|e| e.train_loss),
        "val_loss": last.map(|e| e.val_loss),
        "open_loop_pos_mm": ol.pos_mm_mean,
        "open_loop_ang_deg": ol.ang_deg_mean,
        "open_loop_pos_mm_median": ol.pos_mm_median,
        "open_loop_ang_deg_median": ol.ang_deg_median,
        "open_loop_runs": ol.windows,
        "epochs": side.curve.len(),
        "train_transitions": side.train_transitions,
        "val_transitions": side.val_transitions,
        "train_seconds": side.train_seconds,
        "r_g": side.r_g,
        "model": dir,
    });
    if let Some((t, va)) = report_row(object, kind) {
        v["report_train_loss"] = t.into();
        v["report_val_loss"] = va.into();
    }
    Ok(v)
}

fn table(a: TableArgs) -> Result<()> {
    let data = assets::data_dir();
    stages::assets(&data)?;
    let opts = StageOptions {
        nerf_seconds: a.nerf_seconds,
        pushes: a.pushes,
        workers: a.workers,
        epochs: a.epochs,
        ..StageOptions::default()
    };
    let stop = graph::process::stop_flag()?;
    let mut objects = serde_json::Map::new();
    for o in &a.objects {
        let mut m = serde_json::Map::new();
        for kind in ["absolute", "residual"] {
            m.insert(kind.into(), row(&data, o, kind, &opts, &stop)?);
        }
        objects.insert(o.clone(), m.into());
    }
    let out = serde_json::json!({ "objects": objects });
    if a.json {
        println!("{out}");
        return Ok(());
    }
    println!(
        "{:8} {:9} {:>11} {:>11} {:>13} {:>13} {:>9} {:>9}",
        "object",
        "model",
        "train loss",
        "val loss",
        "report train",
        "report val",
        "5-push mm",
        "5-push deg"
    );
    for (o, m) in objects {
        for kind in ["absolute", "residual"] {
            let r = &m[kind];
            let f = |k: &str| r[k].as_f64().map_or("-".to_string(), |v| format!("{v:.6}"));
            let g = |k: &str| r[k].as_f64().map_or("-".to_string(), |v| format!("{v:.1}"));
            println!(
                "{o:8} {kind:9} {:>11} {:>11} {:>13} {:>13} {:>9} {:>9}",
                f("train_loss"),
                f("val_loss"),
                f("report_train_loss"),
                f("report_val_loss"),
                g("open_loop_pos_mm"),
                g("open_loop_ang_deg")
            );
        }
    }
    Ok(())
}

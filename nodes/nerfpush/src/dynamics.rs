//! `nerfpush dynamics train`, `nerfpush dynamics tip` and `nerfpush dynamics table` (the report's
//! Table I).
use anyhow::Result;
use clap::{Args, Subcommand};
use dynamics::{FitReport, ModelKind, TrainConfig};
use orchestra::stages::{self, StageOptions};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum DynamicsCommand {
    /// Train a model on push bags (read straight from the bags).
    Train(TrainArgs),
    /// Train a tip head (the probability that a push tips the object) on push bags into an
    /// existing model directory; `train` makes one beside every model already.
    Tip(TipArgs),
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
    /// Train the model on the pushes that did not tip the object only (the tip head beside it
    /// still learns from all of them).
    #[arg(long)]
    pub leave_out_tipped: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct TipArgs {
    /// Bags, or directories holding bags (the model's own, for its validation split).
    #[arg(long = "bag", required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// The model directory to add the head to.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = TrainConfig::default().epochs)]
    pub epochs: usize,
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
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

pub fn run(command: DynamicsCommand) -> Result<()> {
    match command {
        DynamicsCommand::Train(a) => train(a),
        DynamicsCommand::Tip(a) => tip(a),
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
        leave_out_tipped: a.leave_out_tipped,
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

fn tip(a: TipArgs) -> Result<()> {
    if !a.out.join(dynamics::model::SIDECAR_FILE).exists() {
        anyhow::bail!(
            "{} holds no dynamics model: the tip head goes beside one",
            a.out.display()
        );
    }
    let cfg = TrainConfig {
        epochs: a.epochs,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let stop = graph::process::stop_flag()?;
    let side = dynamics::fit_tip(&a.bags, &cfg, &a.out, &stop)?;
    if a.json {
        println!("{}", serde_json::to_string(&side)?);
        return Ok(());
    }
    match &side.validation {
        Some(v) => println!(
            "tip head: {} training pushes ({:.1} % tipped), validation {} pushes ({} tipped): AUC {}, cross entropy {:.3} against {:.3} for the base rate, accuracy {:.3}; {:.1} % of the pushes it gives under 0.2 tipped; in {:.1} s, into {}",
            side.train_pushes,
            100.0 * side.base_rate,
            v.pushes,
            v.tipped,
            v.auc.map_or("-".to_string(), |a| format!("{a:.3}")),
            v.bce,
            v.bce_base_rate,
            v.accuracy,
            100.0 * v.tipped_below_0_2,
            side.train_seconds,
            a.out.display()
        ),
        None => println!(
            "tip head: {} training pushes, no validation set; into {}",
            side.train_pushes,
            a.out.display()
        ),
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

fn table(a: TableArgs) -> Result<()> {
    let opts = StageOptions {
        nerf_seconds: a.nerf_seconds,
        pushes: a.pushes,
        workers: a.workers,
        epochs: a.epochs,
        ..StageOptions::default()
    };
    let stop = graph::process::stop_flag()?;
    let t = orchestra::table::table(&a.objects, &opts, &stop)?;
    if a.json {
        println!("{}", serde_json::to_string(&t)?);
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
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.6}"));
    for (o, m) in &t.objects {
        for (kind, r) in m {
            println!(
                "{o:8} {kind:9} {:>11} {:>11} {:>13} {:>13} {:>9.1} {:>9.1}",
                f(r.train_loss),
                f(r.val_loss),
                f(r.report_train_loss),
                f(r.report_val_loss),
                r.open_loop_pos_mm,
                r.open_loop_ang_deg
            );
        }
    }
    Ok(())
}

//! The report's Table I for our objects (`nerfpush dynamics table`): both models per object,
//! their stages made where missing, each row read back from the model's sidecar and evaluated on
//! its validation trajectories, beside the report's own figures where it has them.
use crate::stages::{self, StageOptions};
use crate::Result;
use dynamics::ModelKind;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The report's Table I: (object, model, train loss, validation loss) after 1000 epochs.
pub const REPORT_TABLE: &[(&str, ModelKind, f64, f64)] = &[
    ("link7", ModelKind::Absolute, 0.000457, 0.000804),
    ("link7", ModelKind::Residual, 0.000478, 0.000838),
    ("link6", ModelKind::Absolute, 0.001572, 0.002055),
    ("link6", ModelKind::Residual, 0.001309, 0.002684),
    ("cube", ModelKind::Absolute, 0.000834, 0.001564),
    ("cube", ModelKind::Residual, 0.000741, 0.001718),
];

/// The report's (train, validation) loss for `object`'s `kind` model, where it has one.
pub fn report_row(object: &str, kind: ModelKind) -> Option<(f64, f64)> {
    REPORT_TABLE
        .iter()
        .find(|r| r.0 == object && r.1 == kind)
        .map(|r| (r.2, r.3))
}

/// One model's row (its JSON keys in alphabetical order, as before).
#[derive(Debug, Clone, Serialize)]
pub struct TableRow {
    pub epochs: usize,
    pub model: PathBuf,
    pub open_loop_ang_deg: f64,
    pub open_loop_ang_deg_median: f64,
    pub open_loop_pos_mm: f64,
    pub open_loop_pos_mm_median: f64,
    pub open_loop_runs: usize,
    pub r_g: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_train_loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_val_loss: Option<f64>,
    pub train_loss: Option<f64>,
    pub train_seconds: f64,
    pub train_transitions: usize,
    pub val_loss: Option<f64>,
    pub val_transitions: usize,
}

/// The table: object -> model kind ("absolute", "residual") -> row.
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    pub objects: BTreeMap<String, BTreeMap<String, TableRow>>,
}

/// `object`'s `kind` model (trained, with its data, if missing), evaluated.
pub fn row(
    data: &Path,
    object: &str,
    kind: ModelKind,
    opts: &StageOptions,
    stop: &AtomicBool,
) -> Result<TableRow> {
    let dir = stages::dynamics(data, object, kind, opts, stop)?;
    let (mut p, side) = dynamics::Predictor::load(&dir)?;
    let last = side.curve.last().copied();
    let bags: Vec<PathBuf> = side.data.bags.iter().map(PathBuf::from).collect();
    let (ts, _) = dynamics::data::load(&bags)?;
    let (_, val) = dynamics::data::split(&ts, side.train.val_fraction, side.train.seed);
    let ol = dynamics::eval::open_loop(&mut p, &val, 5);
    let report = report_row(object, kind);
    Ok(TableRow {
        epochs: side.curve.len(),
        model: dir,
        open_loop_ang_deg: ol.ang_deg_mean,
        open_loop_ang_deg_median: ol.ang_deg_median,
        open_loop_pos_mm: ol.pos_mm_mean,
        open_loop_pos_mm_median: ol.pos_mm_median,
        open_loop_runs: ol.windows,
        r_g: side.r_g,
        report_train_loss: report.map(|r| r.0),
        report_val_loss: report.map(|r| r.1),
        train_loss: last.map(|e| e.train_loss),
        train_seconds: side.train_seconds,
        train_transitions: side.train_transitions,
        val_loss: last.map(|e| e.val_loss),
        val_transitions: side.val_transitions,
    })
}

/// Both models of every object in `objects`.
pub fn table(objects: &[String], opts: &StageOptions, stop: &AtomicBool) -> Result<Table> {
    let data = assets::data_dir();
    stages::assets(&data)?;
    let mut out = BTreeMap::new();
    for o in objects {
        let mut m = BTreeMap::new();
        for kind in [ModelKind::Absolute, ModelKind::Residual] {
            m.insert(kind.to_string(), row(&data, o, kind, opts, stop)?);
        }
        out.insert(o.clone(), m);
    }
    Ok(Table { objects: out })
}

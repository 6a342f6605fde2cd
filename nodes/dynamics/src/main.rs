//! The `dynamics` node: loads one or two models (absolute, residual; the first is the default)
//! and serves `/dynamics/predict`. Setting the parameter `models` (a list of model directories)
//! loads them anew; a list that does not load is refused with the reason and the old models stay.
use anyhow::{anyhow, Result};
use clap::Parser;
use dynamics::node::Models;
use dynamics::Predictor;
use graph::service::PREDICT_BATCH;
use graph::{GraphNode, NodeConfig};
use nerfpush_msgs::{PredictBatchRequest, PredictBatchResponse};
use ros2_client::ParameterValue;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(name = "dynamics", about = "Learned SE(2) push dynamics: /dynamics/predict")]
struct Args {
    /// Model directories from `nerfpush dynamics train` (the first is the default).
    #[arg(long = "model", required = true)]
    models: Vec<PathBuf>,
}

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}

fn load(dirs: &[PathBuf]) -> Result<Models> {
    let mut models = Vec::new();
    for d in dirs {
        let (p, side) = Predictor::load(d)?;
        if models.iter().any(|(k, _)| *k == side.architecture.kind) {
            return Err(anyhow!("two {} models ({})", side.architecture.kind, d.display()));
        }
        tracing::info!("{}: {} model, hidden {:?}, r_g {:.4}, val loss {:.3e}", d.display(), side.architecture.kind, side.architecture.hidden, side.r_g, side.curve.last().map_or(f64::NAN, |e| e.val_loss));
        models.push((p.kind(), p));
    }
    Ok(Models { models })
}

fn run(args: Args) -> Result<()> {
    let mut models = load(&args.models)?;
    let stop = graph::process::stop_flag()?;
    let pending: Arc<Mutex<Option<Models>>> = Arc::new(Mutex::new(None));
    let pending_in = Arc::clone(&pending);
    let dirs: Vec<String> = args.models.iter().map(|p| p.display().to_string()).collect();
    let mut node = GraphNode::with_options(
        "dynamics",
        &NodeConfig::default(),
        ros2_client::NodeOptions::new().declare_parameter("models", ParameterValue::StringArray(dirs)).parameter_set_action(Box::new(move |name, value| {
            if name != "models" {
                return Ok(());
            }
            let ParameterValue::StringArray(v) = value else { return Err("models takes a list of model directories".into()) };
            if v.is_empty() {
                return Err("models needs at least one model directory".into());
            }
            let loaded = load(&v.iter().map(PathBuf::from).collect::<Vec<_>>()).map_err(|e| format!("{e:#}"))?;
            *pending_in.lock().unwrap() = Some(loaded);
            Ok(())
        })),
    )?;
    // The declared value ran the set action once: those models are loaded already (a value from
    // --ros-args is loaded and waits to replace them).
    if !node.overridden("models") {
        pending.lock().unwrap().take();
    }
    let server = node.server::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH)?;
    tracing::info!("dynamics ready: {} model(s)", models.models.len());
    while !stop.load(Ordering::Relaxed) {
        if let Some(m) = pending.lock().unwrap().take() {
            tracing::info!("models reloaded");
            models = m;
        }
        match server.receive_request() {
            Ok(Some((id, req))) => {
                let resp = models.answer(&req);
                if !resp.success {
                    tracing::info!("predict refused: {}", resp.message);
                }
                if let Err(e) = server.send_response(id, resp) {
                    tracing::warn!("sending the response: {e:?}");
                }
            }
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            // A request that does not decode is logged and dropped; the node keeps serving.
            Err(e) => tracing::warn!("bad request on /dynamics/predict: {e:?}"),
        }
    }
    Ok(())
}

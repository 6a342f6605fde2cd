//! The `dynamics` node: loads one or two models (absolute, residual; the first is the default)
//! and serves `/dynamics/predict`. Setting the parameter `models` (a list of model directories)
//! loads them anew; a list that does not load is refused with the reason and the old models stay.
use anyhow::Result;
use clap::Parser;
use dynamics::node::{Args, Models};
use graph::qos::default_qos;
use graph::service::PREDICT_BATCH;
use graph::{GraphNode, NodeConfig, Parameters};
use nerfpush_msgs::{
    PredictBatchEvent, PredictBatchRequest, PredictBatchResponse, ServiceEventInfo,
};
use ros2_client::ParameterValue;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

fn main() -> std::process::ExitCode {
    graph::logging::init();
    graph::process::exit_code(run(Args::parse_from(graph::ros_args::args())))
}

fn load(dirs: &[PathBuf]) -> Result<Models> {
    Models::load(dirs)
}

fn run(args: Args) -> Result<()> {
    let mut models = load(&args.models)?;
    let stop = graph::process::stop_flag()?;
    let dirs: Vec<String> = args
        .models
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let parameters =
        Parameters::new().settable("models", ParameterValue::StringArray(dirs), |value| {
            let ParameterValue::StringArray(v) = value else {
                return Err("models takes a list of model directories".to_string());
            };
            if v.is_empty() {
                return Err("models needs at least one model directory".into());
            }
            load(&v.iter().map(PathBuf::from).collect::<Vec<_>>()).map_err(|e| format!("{e:#}"))
        });
    let (mut node, changes) =
        GraphNode::with_parameters("dynamics", &NodeConfig::default(), parameters)?;
    let server = node.server::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH)?;
    let events = match args.service_events {
        true => Some(node.publisher_on::<PredictBatchEvent>(
            &format!("{}/_service_event", PREDICT_BATCH.name),
            default_qos(),
        )?),
        false => None,
    };
    tracing::info!("dynamics ready: {} model(s)", models.models.len());
    while !stop.load(Ordering::Relaxed) {
        if let Some(m) = changes.take::<Models>("models") {
            tracing::info!("models reloaded");
            models = m;
        }
        match server.receive_request() {
            Ok(Some((id, req))) => {
                let resp = models.answer(&req);
                if !resp.success {
                    tracing::info!("predict refused: {}", resp.message);
                }
                // The events go out after the response, off the caller's critical path.
                let event = events.as_ref().map(|_| (req, resp.clone()));
                if let Err(e) = server.send_response(id, resp) {
                    tracing::warn!("sending the response: {e:?}");
                }
                if let (Some(publisher), Some((req, resp))) = (&events, event) {
                    let info = |event_type| ServiceEventInfo {
                        event_type,
                        stamp: node.now(),
                        client_gid: *id.writer_gid.as_bytes(),
                        sequence_number: id.sequence_number,
                    };
                    let received = PredictBatchEvent {
                        info: info(ServiceEventInfo::REQUEST_RECEIVED),
                        request: vec![req],
                        response: Vec::new(),
                    };
                    let sent = PredictBatchEvent {
                        info: info(ServiceEventInfo::RESPONSE_SENT),
                        request: Vec::new(),
                        response: vec![resp],
                    };
                    for e in [received, sent] {
                        if let Err(e) = publisher.publish(e) {
                            tracing::warn!("publishing a service event: {e:?}");
                        }
                    }
                }
            }
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            // A request that does not decode is logged and dropped; the node keeps serving.
            Err(e) => tracing::warn!("bad request on /dynamics/predict: {e:?}"),
        }
    }
    Ok(())
}

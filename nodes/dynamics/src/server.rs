//! The dynamics node on DDS: the `models` parameter (setting it loads the listed model
//! directories; a list that does not load is refused with the reason and the old models stay),
//! `/dynamics/predict`, and its service events when asked for.
use crate::node::Models;
use crate::Result;
use graph::qos::default_qos;
use graph::service::PREDICT_BATCH;
use graph::{Changes, GraphNode, Next, Parameters, WaitSet};
use nerfpush_msgs::{
    PredictBatchEvent, PredictBatchRequest, PredictBatchResponse, ServiceEventInfo,
};
use ros2_client::service::Server;
use ros2_client::{ParameterValue, Publisher};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The node's parameter `models`, declared with the directories it started with.
pub fn parameters(dirs: &[PathBuf]) -> Parameters {
    let dirs = dirs.iter().map(|p| p.display().to_string()).collect();
    Parameters::new()
        .settable("models", ParameterValue::StringArray(dirs), |value| {
            let ParameterValue::StringArray(v) = value else {
                return Err("models takes a list of model directories".to_string());
            };
            if v.is_empty() {
                return Err("models needs at least one model directory".into());
            }
            Models::load(&v.iter().map(PathBuf::from).collect::<Vec<_>>())
                .map_err(|e| format!("{e:#}"))
        })
        .describe(
            "models",
            "the model directories /dynamics/predict serves (setting it loads them)",
            None,
        )
}

/// The most pairs the node takes from waiting requests to answer in one pass (a request larger
/// than this is still taken whole, alone).
const MAX_PAIRS_AT_ONCE: usize = 100_000;

/// `/dynamics/predict` and, with `service_events`, its `_service_event` topic.
pub struct PredictServer {
    server: Server<PredictBatchRequest, PredictBatchResponse>,
    events: Option<Publisher<PredictBatchEvent>>,
}

impl PredictServer {
    pub fn new(node: &mut GraphNode, service_events: bool) -> Result<PredictServer> {
        let server = node.server::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH)?;
        let events = match service_events {
            true => Some(node.publisher_on::<PredictBatchEvent>(
                &format!("{}/_service_event", PREDICT_BATCH.name),
                default_qos(),
            )?),
            false => None,
        };
        Ok(PredictServer { server, events })
    }

    /// Answers requests with `models` until `stop`, taking a new `models` value from `changes`
    /// between two requests.
    pub fn serve(
        &mut self,
        node: &GraphNode,
        mut models: Models,
        changes: &Changes,
        stop: &AtomicBool,
    ) -> Result<()> {
        let mut set = WaitSet::new()?;
        set.add(&mut self.server)?.add_changes(changes);
        graph::spin(&mut set, stop, || {
            if let Some(m) = changes.take::<Models>("models") {
                tracing::info!("models reloaded");
                models = m;
            }
            // Every request waiting now, answered together (one pass through each model).
            let mut batch = Vec::new();
            let mut pairs = 0;
            while pairs < MAX_PAIRS_AT_ONCE {
                match self.server.receive_request() {
                    Ok(Some((id, req))) => {
                        pairs += req.states.len();
                        batch.push((id, req));
                    }
                    Ok(None) => break,
                    // A request that does not decode is logged and dropped; the node keeps
                    // serving.
                    Err(e) => tracing::warn!("bad request on /dynamics/predict: {e:?}"),
                }
            }
            if batch.is_empty() {
                return Ok(Next::OnInput);
            }
            let resps = models.answer_many(&batch.iter().map(|(_, r)| r).collect::<Vec<_>>());
            let mut answered = Vec::new();
            for ((id, req), resp) in batch.into_iter().zip(resps) {
                if !resp.success {
                    tracing::info!("predict refused: {}", resp.message);
                }
                // The events go out after the responses, off the callers' critical path.
                if self.events.is_some() {
                    answered.push((id, req, resp.clone()));
                }
                if let Err(e) = self.server.send_response(id, resp) {
                    tracing::warn!("sending the response: {e:?}");
                }
            }
            if let Some(publisher) = &self.events {
                for (id, req, resp) in answered {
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
            // Another request may be there already.
            Ok(Next::Within(Duration::ZERO))
        })
    }
}

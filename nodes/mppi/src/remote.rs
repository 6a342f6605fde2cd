//! The graph path: `/dynamics/predict` as the model MPPI rolls out through. With the absolute
//! model every sampled action goes at once (it does not depend on the state); otherwise one step
//! of the horizon at a time. A batch travels as requests of at most [`CHUNK`] pairs, all sent
//! before the first answer is awaited: a request that large fits one UDP datagram, and the round
//! trips overlap.
use crate::controller::{Model, ModelError};
use graph::service::{ServiceClient, PREDICT_BATCH};
use graph::GraphNode;
use nerfpush_msgs::{PredictBatchRequest, PredictBatchResponse};
use planar::{Pose2, PushAction};
use std::time::Duration;

pub struct RemoteModel<'a> {
    pub node: &'a GraphNode,
    pub client: &'a ServiceClient<PredictBatchRequest, PredictBatchResponse>,
    /// "absolute" or "residual" (what the request asks the node for).
    pub model: String,
    pub timeout: Duration,
    /// Whether to ask for the tip head's probabilities (mppi's `tip_penalty` is on).
    pub with_tips: bool,
    /// The last step's tip probabilities, where they were asked for and the node's model has a
    /// tip head.
    pub tips: Vec<f32>,
}

/// Pairs per request: 1,000 pairs are a 48 kB request and a 24 kB response.
pub const CHUNK: usize = 1000;

pub fn client(
    node: &mut GraphNode,
) -> crate::Result<ServiceClient<PredictBatchRequest, PredictBatchResponse>> {
    Ok(node.client(PREDICT_BATCH)?)
}

impl Model for RemoteModel<'_> {
    fn step(
        &mut self,
        states: &[Pose2],
        actions: &[PushAction],
        next: &mut [Pose2],
    ) -> Result<(), ModelError> {
        // Every action from the origin (the absolute model's batch): the request needs no
        // states, and the node takes none to mean that.
        let from_origin = states.iter().all(|s| *s == Pose2::IDENTITY);
        let reqs: Vec<PredictBatchRequest> = states
            .chunks(CHUNK)
            .zip(actions.chunks(CHUNK))
            .map(|(s, a)| PredictBatchRequest {
                model: self.model.clone(),
                states: match from_origin {
                    true => Vec::new(),
                    false => s.iter().map(|s| (*s).into()).collect(),
                },
                actions: a.iter().map(|a| (*a).into()).collect(),
                with_tip_probabilities: self.with_tips,
            })
            .collect();
        let resps = self
            .client
            .call_many(self.node, reqs, self.timeout)
            .map_err(|e| ModelError(format!("{e:#}")))?;
        self.tips.clear();
        let with_tips = resps.iter().all(|r| !r.tip_probabilities.is_empty());
        for (resp, (n, s)) in resps
            .iter()
            .zip(next.chunks_mut(CHUNK).zip(states.chunks(CHUNK)))
        {
            if !resp.success {
                return Err(ModelError(format!(
                    "/dynamics/predict refused: {}",
                    resp.message
                )));
            }
            if resp.next_states.len() != s.len() {
                return Err(ModelError(format!(
                    "/dynamics/predict answered {} states for {}",
                    resp.next_states.len(),
                    s.len()
                )));
            }
            for (n, s) in n.iter_mut().zip(&resp.next_states) {
                *n = Pose2::from(s);
            }
            if with_tips {
                if resp.tip_probabilities.len() != s.len() {
                    return Err(ModelError(format!(
                        "/dynamics/predict answered {} tip probabilities for {} pairs",
                        resp.tip_probabilities.len(),
                        s.len()
                    )));
                }
                self.tips.extend(&resp.tip_probabilities);
            }
        }
        Ok(())
    }

    /// The node answers them with the last step's states (they depend on the actions alone).
    fn tip_probabilities(&mut self, actions: &[PushAction]) -> Option<&[f32]> {
        (!self.tips.is_empty() && self.tips.len() == actions.len()).then_some(&self.tips[..])
    }

    fn state_free(&self) -> bool {
        self.model == "absolute"
    }
}

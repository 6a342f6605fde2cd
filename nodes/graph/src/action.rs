//! ROS 2 actions of the graph: their table, and a goal server and a goal client over
//! ros2-client's action endpoints (`<name>/_action/send_goal`, `cancel_goal`, `get_result`,
//! `feedback`, `status`) that keep the protocol's bookkeeping: goal states, the status array,
//! cancel requests by id or time stamp, and result requests that wait until a goal ends.
//! Both are polled from the node's own loop, like the typed subscriptions.
use crate::node::GraphNode;
use crate::qos::{default_qos, latched_qos};
use crate::ros_args::NameKind;
use crate::service::{mapping_from_env, split_name, wait_for_service};
use crate::{Error, Result};
use nerfpush_msgs::RosMessage;
use ros2_client::action::{
    ActionClient, ActionClientQosPolicies, ActionServer, ActionServerQosPolicies,
    GetResultResponse, GoalId, GoalInfo, GoalStatusEnum, SendGoalResponse,
};
use ros2_client::action_msgs::{
    CancelGoalResponse, CancelGoalResponseEnum, GoalStatus, GoalStatusArray,
};
use ros2_client::builtin_interfaces::Time as RosTime;
use ros2_client::service::request_id::RmwRequestId;
use ros2_client::{ActionTypeName, Message};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// An action of the graph: its name and type (`pkg/action/T`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionSpec {
    pub name: &'static str,
    pub type_name: &'static str,
}

pub const PUSH_TO_GOAL: ActionSpec = ActionSpec {
    name: "/push_to_goal",
    type_name: "nerfpush_msgs/action/PushToGoal",
};

/// Every action of the graph.
pub const ACTIONS: &[ActionSpec] = &[PUSH_TO_GOAL];

fn action_type(spec: ActionSpec) -> Result<ActionTypeName> {
    match spec.type_name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "action", name] => Ok(ActionTypeName::new(pkg, name)),
        _ => Err(Error::Invalid(format!(
            "{:?} is not an action type pkg/action/T",
            spec.type_name
        ))),
    }
}

/// Checks that `G`, `R`, `F` are the goal, result and feedback of `spec`'s type.
fn check_types<G: RosMessage, R: RosMessage, F: RosMessage>(spec: ActionSpec) -> Result<()> {
    let want = |part: &str| format!("{}_{part}", spec.type_name);
    if G::TYPE_NAME != want("Goal")
        || R::TYPE_NAME != want("Result")
        || F::TYPE_NAME != want("Feedback")
    {
        return Err(Error::Invalid(format!(
            "action {} is {}, not ({}, {}, {})",
            spec.name,
            spec.type_name,
            G::TYPE_NAME,
            R::TYPE_NAME,
            F::TYPE_NAME
        )));
    }
    Ok(())
}

fn ros_time(t: nerfpush_msgs::Time) -> RosTime {
    RosTime::from_nanos(t.to_nanos())
}

/// The ends a goal may come to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalEnd {
    Succeeded,
    Aborted,
    Canceled,
}

impl GoalEnd {
    fn status(self) -> GoalStatusEnum {
        match self {
            GoalEnd::Succeeded => GoalStatusEnum::Succeeded,
            GoalEnd::Aborted => GoalStatusEnum::Aborted,
            GoalEnd::Canceled => GoalStatusEnum::Canceled,
        }
    }
}

fn terminal(s: GoalStatusEnum) -> bool {
    matches!(
        s,
        GoalStatusEnum::Succeeded | GoalStatusEnum::Aborted | GoalStatusEnum::Canceled
    )
}

/// What a client asked of the server since the last poll.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionRequest<G> {
    /// A new goal: answer it with [`GoalServer::accept`] or [`GoalServer::reject`].
    Goal { id: GoalId, goal: G },
    /// A client asked to cancel this goal (now CANCELING): end it with [`GoalServer::finish`]
    /// and [`GoalEnd::Canceled`].
    Cancel { id: GoalId },
}

struct GoalRecord<R> {
    stamp: RosTime,
    status: GoalStatusEnum,
    result: Option<R>,
    /// get_result requests that wait for the goal to end.
    waiting: Vec<RmwRequestId>,
}

/// How many ended goals keep their results for late get_result requests.
const KEEP_ENDED: usize = 64;

/// An action server polled from the node's loop.
pub struct GoalServer<G: Message + Clone, R: Message + Clone, F: Message> {
    inner: ActionServer<G, R, F>,
    name: String,
    goals: BTreeMap<GoalId, GoalRecord<R>>,
    /// Goal ids in the order they were accepted (oldest first), to forget old ended goals.
    order: Vec<GoalId>,
    unanswered: BTreeMap<GoalId, RmwRequestId>,
}

impl GraphNode {
    /// The server of an action of the table, its types checked against it.
    pub fn action_server<G, R, F>(&mut self, spec: ActionSpec) -> Result<GoalServer<G, R, F>>
    where
        G: RosMessage + Message,
        R: RosMessage + Message,
        F: RosMessage + Message,
    {
        check_types::<G, R, F>(spec)?;
        let qos = default_qos();
        let policies = ActionServerQosPolicies {
            goal_service: qos.clone(),
            result_service: qos.clone(),
            cancel_service: qos.clone(),
            feedback_publisher: qos,
            // As rcl_action's status default: transient local, so a late client sees the states.
            status_publisher: latched_qos(),
        };
        let name = split_name(&self.resolve(spec.name, NameKind::Topic)?)?;
        let inner = self
            .node
            .create_action_server::<G, R, F>(
                mapping_from_env(),
                &name,
                &action_type(spec)?,
                policies,
            )
            .map_err(|e| Error::Dds(format!("creating the action server {}: {e:?}", spec.name)))?;
        Ok(GoalServer {
            inner,
            name: spec.name.to_string(),
            goals: BTreeMap::new(),
            order: Vec::new(),
            unanswered: BTreeMap::new(),
        })
    }

    /// A client of an action of the table, its types checked against it.
    pub fn action_client<G, R, F>(&mut self, spec: ActionSpec) -> Result<GoalClient<G, R, F>>
    where
        G: RosMessage + Message,
        R: RosMessage + Message,
        F: RosMessage + Message,
    {
        check_types::<G, R, F>(spec)?;
        let qos = default_qos();
        let policies = ActionClientQosPolicies {
            goal_service: qos.clone(),
            result_service: qos.clone(),
            cancel_service: qos.clone(),
            feedback_subscription: qos,
            status_subscription: latched_qos(),
        };
        let name = split_name(&self.resolve(spec.name, NameKind::Topic)?)?;
        let inner = self
            .node
            .create_action_client::<G, R, F>(
                mapping_from_env(),
                &name,
                &action_type(spec)?,
                policies,
            )
            .map_err(|e| Error::Dds(format!("creating the action client {}: {e:?}", spec.name)))?;
        Ok(GoalClient {
            inner,
            name: spec.name.to_string(),
        })
    }
}

impl<
        G: Message + Clone + 'static,
        R: Message + Clone + Default + 'static,
        F: Message + 'static,
    > GoalServer<G, R, F>
{
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Wakes `set` when a client sends a goal, a cancel request or a result request.
    pub fn add_to(&mut self, set: &mut crate::WaitSet) -> Result<()> {
        set.add(self.inner.goal_server())?;
        set.add(self.inner.cancel_server())?;
        set.add(self.inner.result_server())?;
        Ok(())
    }

    /// The status of a goal this server knows.
    pub fn status(&self, id: &GoalId) -> Option<GoalStatusEnum> {
        self.goals.get(id).map(|g| g.status)
    }

    /// Takes what clients sent: new goals and cancel requests are returned; result requests are
    /// answered at once for ended or unknown goals and held for the others.
    pub fn poll(&mut self) -> Vec<ActionRequest<G>> {
        let mut out = Vec::new();
        loop {
            match self.inner.receive_goal() {
                Ok(Some((req, r))) => {
                    self.unanswered.insert(r.goal_id, req);
                    out.push(ActionRequest::Goal {
                        id: r.goal_id,
                        goal: r.goal,
                    });
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(action = %self.name, "dropped a malformed goal request: {e:?}");
                }
            }
        }
        loop {
            match self.inner.receive_cancel_request() {
                Ok(Some((req, cancel))) => {
                    // ros2-client keeps the request's goal_info crate-private; it is plain serde data.
                    let info = serde_json::to_value(&cancel).ok().and_then(|mut v| {
                        serde_json::from_value::<GoalInfo>(v["goal_info"].take()).ok()
                    });
                    let Some(info) = info else {
                        tracing::warn!(action = %self.name, "a cancel request that does not decode");
                        continue;
                    };
                    let (resp, canceled) = self.cancel(&info);
                    out.extend(canceled.into_iter().map(|id| ActionRequest::Cancel { id }));
                    if let Err(e) = self.inner.send_cancel_response(req, resp) {
                        tracing::warn!(action = %self.name, "sending a cancel response: {e:?}");
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(action = %self.name, "dropped a malformed cancel request: {e:?}")
                }
            }
        }
        loop {
            match self.inner.receive_result_request() {
                Ok(Some((req, r))) => match self.goals.get_mut(&r.goal_id) {
                    Some(g) if terminal(g.status) => {
                        let resp = GetResultResponse {
                            status: g.status,
                            result: g.result.clone().unwrap_or_default(),
                        };
                        if let Err(e) = self.inner.send_result(req, resp) {
                            tracing::warn!(action = %self.name, "sending a result: {e:?}");
                        }
                    }
                    Some(g) => g.waiting.push(req),
                    // As rcl_action answers for a goal it does not know: status UNKNOWN.
                    None => {
                        let _ = self.inner.send_result(
                            req,
                            GetResultResponse {
                                status: GoalStatusEnum::Unknown,
                                result: R::default(),
                            },
                        );
                    }
                },
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(action = %self.name, "dropped a malformed result request: {e:?}")
                }
            }
        }
        if !out.is_empty() {
            self.publish_status();
        }
        out
    }

    /// The goals a cancel request names (CancelGoal.srv's policy: by id, by stamp, or all) move to
    /// CANCELING.
    fn cancel(&mut self, info: &GoalInfo) -> (CancelGoalResponse, Vec<GoalId>) {
        let by_id = info.goal_id != GoalId::ZERO;
        let by_time = info.stamp != RosTime::ZERO;
        let before = |s: &RosTime| *s <= info.stamp;
        let mut named = 0;
        let mut canceling = Vec::new();
        for (id, g) in self.goals.iter_mut() {
            let hit = match (by_id, by_time) {
                (false, false) => true,
                (false, true) => before(&g.stamp),
                (true, false) => *id == info.goal_id,
                (true, true) => *id == info.goal_id || before(&g.stamp),
            };
            if !hit {
                continue;
            }
            named += 1;
            if matches!(
                g.status,
                GoalStatusEnum::Accepted | GoalStatusEnum::Executing
            ) {
                g.status = GoalStatusEnum::Canceling;
                canceling.push((*id, g.stamp));
            }
        }
        let return_code = if !canceling.is_empty() {
            CancelGoalResponseEnum::None
        } else if by_id && named == 0 {
            CancelGoalResponseEnum::UnknownGoal
        } else if named > 0 {
            CancelGoalResponseEnum::GoalTerminated
        } else {
            CancelGoalResponseEnum::Rejected
        };
        let goals_canceling = canceling
            .iter()
            .map(|(id, stamp)| GoalInfo {
                goal_id: *id,
                stamp: *stamp,
            })
            .collect();
        (
            CancelGoalResponse {
                return_code,
                goals_canceling,
            },
            canceling.into_iter().map(|(id, _)| id).collect(),
        )
    }

    fn answer_goal(&mut self, id: &GoalId, accepted: bool, stamp: RosTime) -> Result<()> {
        let req = self.unanswered.remove(id).ok_or_else(|| {
            Error::Invalid(format!(
                "{}: no goal request {id:?} is waiting for an answer",
                self.name
            ))
        })?;
        self.inner
            .send_goal_response(req, SendGoalResponse { accepted, stamp })
            .map_err(|e| Error::Dds(format!("{}: sending the goal response: {e:?}", self.name)))
    }

    /// Accepts a goal that [`Self::poll`] returned; it is EXECUTING from now on.
    pub fn accept(&mut self, id: &GoalId, now: nerfpush_msgs::Time) -> Result<()> {
        let stamp = ros_time(now);
        self.answer_goal(id, true, stamp)?;
        self.goals.insert(
            *id,
            GoalRecord {
                stamp,
                status: GoalStatusEnum::Executing,
                result: None,
                waiting: Vec::new(),
            },
        );
        self.order.push(*id);
        self.forget_old();
        self.publish_status();
        Ok(())
    }

    /// Rejects a goal that [`Self::poll`] returned.
    pub fn reject(&mut self, id: &GoalId, now: nerfpush_msgs::Time) -> Result<()> {
        self.answer_goal(id, false, ros_time(now))
    }

    pub fn feedback(&self, id: &GoalId, feedback: F) -> Result<()> {
        self.inner
            .send_feedback(*id, feedback)
            .map_err(|e| Error::Dds(format!("{}: publishing feedback: {e}", self.name)))
    }

    /// Ends a goal with its result; waiting and later get_result requests receive it.
    pub fn finish(&mut self, id: &GoalId, end: GoalEnd, result: R) -> Result<()> {
        let g = self
            .goals
            .get_mut(id)
            .ok_or_else(|| Error::Invalid(format!("{}: no goal {id:?}", self.name)))?;
        if terminal(g.status) {
            return Err(Error::Invalid(format!(
                "{}: goal {id:?} has ended already ({:?})",
                self.name, g.status
            )));
        }
        g.status = end.status();
        g.result = Some(result.clone());
        for req in std::mem::take(&mut g.waiting) {
            if let Err(e) = self.inner.send_result(
                req,
                GetResultResponse {
                    status: end.status(),
                    result: result.clone(),
                },
            ) {
                tracing::warn!(action = %self.name, "sending a result: {e:?}");
            }
        }
        self.publish_status();
        Ok(())
    }

    fn forget_old(&mut self) {
        while self
            .order
            .iter()
            .filter(|id| self.goals.get(*id).is_some_and(|g| terminal(g.status)))
            .count()
            > KEEP_ENDED
        {
            let Some(pos) = self
                .order
                .iter()
                .position(|id| self.goals.get(id).is_some_and(|g| terminal(g.status)))
            else {
                break;
            };
            let id = self.order.remove(pos);
            self.goals.remove(&id);
        }
    }

    fn publish_status(&self) {
        let status_list = self
            .order
            .iter()
            .filter_map(|id| {
                self.goals.get(id).map(|g| GoalStatus {
                    goal_info: GoalInfo {
                        goal_id: *id,
                        stamp: g.stamp,
                    },
                    status: g.status,
                })
            })
            .collect();
        if let Err(e) = self
            .inner
            .send_goal_statuses(GoalStatusArray { status_list })
        {
            tracing::warn!(action = %self.name, "publishing the goal statuses: {e:?}");
        }
    }
}

/// An action client with blocking calls.
pub struct GoalClient<G: Message + Clone, R: Message + Clone, F: Message> {
    inner: ActionClient<G, R, F>,
    name: String,
}

fn wait<T>(deadline: Instant, what: &str, mut f: impl FnMut() -> Result<Option<T>>) -> Result<T> {
    loop {
        if let Some(v) = f()? {
            return Ok(v);
        }
        if Instant::now() >= deadline {
            return Err(Error::Timeout(format!("{what}: no answer in time")));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

impl<G: Message + Clone + 'static, R: Message + Clone + 'static, F: Message + 'static>
    GoalClient<G, R, F>
{
    /// Waits until the action's send_goal, cancel_goal and get_result services are up.
    pub fn wait_for_server(&self, node: &GraphNode, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let left = || deadline.saturating_duration_since(Instant::now());
        wait_for_service(self.inner.goal_client(), node, left())
            && wait_for_service(self.inner.cancel_client(), node, left())
            && wait_for_service(self.inner.result_client(), node, left())
    }

    /// Sends a goal; `Ok((id, accepted))` once the server answered.
    pub fn send_goal(
        &self,
        node: &GraphNode,
        goal: G,
        timeout: Duration,
    ) -> Result<(GoalId, bool)> {
        let deadline = Instant::now() + timeout;
        if !self.wait_for_server(node, timeout) {
            return Err(Error::Timeout(format!(
                "no action server {} within {:.1} s",
                self.name,
                timeout.as_secs_f64()
            )));
        }
        let (req, id) = self
            .inner
            .send_goal(goal)
            .map_err(|e| Error::Dds(format!("{}: sending a goal: {e:?}", self.name)))?;
        let resp = wait(deadline, &format!("{} send_goal", self.name), || {
            self.inner
                .receive_goal_response(req)
                .map_err(|e| Error::Dds(format!("{e:?}")))
        })?;
        Ok((id, resp.accepted))
    }

    /// The next feedback for `id` already received, if any.
    pub fn feedback(&self, id: GoalId) -> Option<F> {
        self.inner.receive_feedback(id).ok().flatten()
    }

    /// Asks for a goal's result and waits for it (the server answers when the goal ends).
    pub fn result(&self, id: GoalId, timeout: Duration) -> Result<(GoalStatusEnum, R)> {
        let deadline = Instant::now() + timeout;
        let req = self
            .inner
            .request_result(id)
            .map_err(|e| Error::Dds(format!("{}: asking for a result: {e:?}", self.name)))?;
        wait(deadline, &format!("{} get_result", self.name), || {
            self.inner
                .receive_result(req)
                .map_err(|e| Error::Dds(format!("{e:?}")))
        })
    }

    /// Asks to cancel a goal and waits for the answer.
    pub fn cancel(&self, id: GoalId, timeout: Duration) -> Result<CancelGoalResponse> {
        let deadline = Instant::now() + timeout;
        let req = self
            .inner
            .cancel_goal(id)
            .map_err(|e| Error::Dds(format!("{}: sending a cancel request: {e:?}", self.name)))?;
        wait(deadline, &format!("{} cancel_goal", self.name), || {
            self.inner
                .receive_cancel_response(req)
                .map_err(|e| Error::Dds(format!("{e:?}")))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nerfpush_msgs::{PushToGoalFeedback, PushToGoalGoal, PushToGoalResult};

    #[test]
    fn action_types_are_checked_against_the_table() {
        assert!(
            check_types::<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>(PUSH_TO_GOAL)
                .is_ok()
        );
        assert!(
            check_types::<PushToGoalGoal, PushToGoalFeedback, PushToGoalResult>(PUSH_TO_GOAL)
                .is_err()
        );
        assert_eq!(action_type(PUSH_TO_GOAL).unwrap().type_name(), "PushToGoal");
    }
}

//! Services of the graph: their table (names and types, beside the topic table), typed servers and
//! clients that check a service's types against the table as publishers do, a blocking call with
//! a timeout, and the parameter client every node's `set_parameters` service answers.
use crate::error::system;
use crate::node::GraphNode;
use crate::qos::default_qos;
use crate::ros_args::NameKind;
use crate::{Error, Result};
use futures::FutureExt;
use nerfpush_msgs::RosMessage;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{Client, Message, Name, Server, ServiceMapping, ServiceTypeName};
use rustdds::mio1::{Events, Interest, Poll, Token};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A service of the graph: its name and its type (`pkg/srv/T`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSpec {
    pub name: &'static str,
    pub type_name: &'static str,
}

pub const GET_SURFACE: ServiceSpec = ServiceSpec {
    name: "/surface/get_surface",
    type_name: "nerfpush_msgs/srv/GetSurface",
};
pub const PREDICT_BATCH: ServiceSpec = ServiceSpec {
    name: "/dynamics/predict",
    type_name: "nerfpush_msgs/srv/PredictBatch",
};

/// Every service of the graph (besides each node's parameter services).
pub const SERVICES: &[ServiceSpec] = &[GET_SURFACE, PREDICT_BATCH];

/// The service mapping our peers expect: the Cyclone one when `RMW_IMPLEMENTATION` names
/// `rmw_cyclonedds_cpp`, else the enhanced one Fast DDS (Jazzy's default RMW) uses.
pub fn mapping_from_env() -> ServiceMapping {
    mapping_for(std::env::var("RMW_IMPLEMENTATION").ok().as_deref())
}

pub fn mapping_for(rmw: Option<&str>) -> ServiceMapping {
    match rmw.map(str::trim) {
        Some(r) if r.contains("cyclonedds") => ServiceMapping::Cyclone,
        _ => ServiceMapping::Enhanced,
    }
}

/// Splits `/a/b/c` into ros2-client's (namespace `/a/b`, base name `c`).
pub fn split_name(full: &str) -> Result<Name> {
    let full = if full.starts_with('/') {
        full.to_string()
    } else {
        format!("/{full}")
    };
    let (ns, base) = full
        .rsplit_once('/')
        .ok_or_else(|| Error::Invalid(format!("bad name {full:?}")))?;
    Name::new(if ns.is_empty() { "/" } else { ns }, base)
        .map_err(|e| Error::Invalid(format!("bad name {full:?}: {e:?}")))
}

/// `pkg/srv/T` -> ros2-client's service type name.
fn service_type(type_name: &str) -> Result<ServiceTypeName> {
    match type_name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "srv", name] => Ok(ServiceTypeName::new(pkg, name)),
        _ => Err(Error::Invalid(format!(
            "{type_name:?} is not a service type pkg/srv/T"
        ))),
    }
}

/// Checks that `Req`/`Resp` are the request and response of `spec`'s type.
fn check_types<Req: RosMessage + Message, Resp: RosMessage + Message>(
    spec: ServiceSpec,
) -> Result<()> {
    let (req, resp) = (
        format!("{}_Request", spec.type_name),
        format!("{}_Response", spec.type_name),
    );
    if Req::TYPE_NAME != req || Resp::TYPE_NAME != resp {
        return Err(Error::Invalid(format!(
            "service {} is {}, not ({}, {})",
            spec.name,
            spec.type_name,
            Req::TYPE_NAME,
            Resp::TYPE_NAME
        )));
    }
    Ok(())
}

/// A client with a blocking call.
pub struct ServiceClient<Req: Message, Resp: Message> {
    inner: Client<Req, Resp>,
    name: String,
    /// Wakes a call when a response arrives.
    responses: Mutex<(Poll, Events)>,
}

impl GraphNode {
    /// A client of a service of the table, its types checked against it.
    pub fn client<Req: RosMessage + Message, Resp: RosMessage + Message>(
        &mut self,
        spec: ServiceSpec,
    ) -> Result<ServiceClient<Req, Resp>> {
        check_types::<Req, Resp>(spec)?;
        self.client_on(spec.name, spec.type_name)
    }

    /// A client of any service: `name` and its type `pkg/srv/T`.
    pub fn client_on<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        name: &str,
        type_name: &str,
    ) -> Result<ServiceClient<Req, Resp>> {
        let qos = default_qos();
        let resolved = self.resolve(name, NameKind::Service)?;
        let mut inner = self
            .node
            .create_client::<Req, Resp>(
                mapping_from_env(),
                &split_name(&resolved)?,
                &service_type(type_name)?,
                qos.clone(),
                qos,
            )
            .map_err(|e| Error::Dds(format!("creating a client of {name}: {e:?}")))?;
        let poll = Poll::new().map_err(system("creating a poll"))?;
        poll.registry()
            .register(&mut inner, Token(0), Interest::READABLE)
            .map_err(system("registering a service client"))?;
        Ok(ServiceClient {
            inner,
            name: name.to_string(),
            responses: Mutex::new((poll, Events::with_capacity(4))),
        })
    }

    /// A server of a service of the table, its types checked against it.
    pub fn server<Req: RosMessage + Message, Resp: RosMessage + Message>(
        &mut self,
        spec: ServiceSpec,
    ) -> Result<Server<Req, Resp>> {
        check_types::<Req, Resp>(spec)?;
        let qos = default_qos();
        let resolved = self.resolve(spec.name, NameKind::Service)?;
        self.node
            .create_server::<Req, Resp>(
                mapping_from_env(),
                &split_name(&resolved)?,
                &service_type(spec.type_name)?,
                qos.clone(),
                qos,
            )
            .map_err(|e| Error::Dds(format!("creating the server of {}: {e:?}", spec.name)))
    }
}

impl<Req: Message + Clone + 'static, Resp: Message + 'static> ServiceClient<Req, Resp> {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn inner(&self) -> &Client<Req, Resp> {
        &self.inner
    }

    /// Blocks until a response may have arrived (edge-triggered: `receive_response` drains) or
    /// `timeout` passes.
    fn wait_response(&self, timeout: Duration) {
        let mut guard = self.responses.lock().unwrap();
        let (poll, events) = &mut *guard;
        let _ = poll.poll(events, Some(timeout));
    }

    /// Waits until a server of the service is matched (its request reader and response writer
    /// both), or `timeout` passes.
    pub fn wait_for_service(&self, node: &GraphNode, timeout: Duration) -> bool {
        wait_for_service(&self.inner, node, timeout)
    }

    /// Sends `req` once the service is up and waits for its response, `timeout` in all.
    ///
    /// A server's response writer may match this client's reader a moment after this client has
    /// matched the server's reader (discovery is not symmetric), and a response sent before then
    /// is lost; so the request is sent again after 0.5, 1, 2, ... s without an answer, and the
    /// first answer to any of the copies is taken. Calls must therefore be idempotent, as every
    /// service of the graph is.
    pub fn call(&self, node: &GraphNode, req: Req, timeout: Duration) -> Result<Resp> {
        let deadline = Instant::now() + timeout;
        if !self.wait_for_service(node, timeout) {
            return Err(Error::Timeout(format!(
                "no server of {} within {:.1} s",
                self.name,
                timeout.as_secs_f64()
            )));
        }
        let mut sent = Vec::new();
        let mut patience = Duration::from_millis(500);
        while Instant::now() < deadline {
            sent.push(
                self.inner.send_request(req.clone()).map_err(|e| {
                    Error::Dds(format!("sending a request to {}: {e:?}", self.name))
                })?,
            );
            let resend = (Instant::now() + patience).min(deadline);
            patience *= 2;
            while Instant::now() < resend {
                match self.inner.receive_response() {
                    Ok(Some((rid, resp))) if sent.contains(&rid) => return Ok(resp),
                    // A response to an earlier call that timed out: not ours.
                    Ok(Some(_)) => continue,
                    Ok(None) => {
                        self.wait_response(resend.saturating_duration_since(Instant::now()))
                    }
                    Err(e) => {
                        return Err(Error::Dds(format!(
                            "a malformed response from {}: {e:?}",
                            self.name
                        )))
                    }
                }
            }
        }
        Err(Error::Timeout(format!(
            "no response from {} within {:.1} s ({} requests sent)",
            self.name,
            timeout.as_secs_f64(),
            sent.len()
        )))
    }

    /// Sends every request at once and waits for all the responses (in the requests' order):
    /// the round trips overlap. A request unanswered for 0.5, 1, 2, ... s is sent again, as in
    /// [`Self::call`].
    pub fn call_many(
        &self,
        node: &GraphNode,
        reqs: Vec<Req>,
        timeout: Duration,
    ) -> Result<Vec<Resp>> {
        let deadline = Instant::now() + timeout;
        if !self.wait_for_service(node, timeout) {
            return Err(Error::Timeout(format!(
                "no server of {} within {:.1} s",
                self.name,
                timeout.as_secs_f64()
            )));
        }
        let send = |r: &Req| {
            self.inner
                .send_request(r.clone())
                .map_err(|e| Error::Dds(format!("sending a request to {}: {e:?}", self.name)))
        };
        // For each request: the ids of its copies, and when to send it again.
        let mut pending: Vec<(Vec<_>, Instant, Duration)> = Vec::with_capacity(reqs.len());
        for r in &reqs {
            pending.push((
                vec![send(r)?],
                Instant::now() + Duration::from_millis(500),
                Duration::from_millis(500),
            ));
        }
        let mut out: Vec<Option<Resp>> = (0..reqs.len()).map(|_| None).collect();
        let mut left = reqs.len();
        while left > 0 {
            match self.inner.receive_response() {
                Ok(Some((rid, resp))) => {
                    if let Some(k) = pending.iter().position(|(ids, ..)| ids.contains(&rid)) {
                        if out[k].is_none() {
                            out[k] = Some(resp);
                            left -= 1;
                        }
                    }
                }
                Ok(None) => {
                    let now = Instant::now();
                    if now >= deadline {
                        return Err(Error::Timeout(format!(
                            "{} of {} responses from {} missing after {:.1} s",
                            left,
                            reqs.len(),
                            self.name,
                            timeout.as_secs_f64()
                        )));
                    }
                    for (k, (ids, resend, patience)) in pending.iter_mut().enumerate() {
                        if out[k].is_none() && now >= *resend {
                            ids.push(send(&reqs[k])?);
                            *patience *= 2;
                            *resend = now + *patience;
                        }
                    }
                    let next = pending
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| out[*k].is_none())
                        .map(|(_, (_, resend, _))| *resend)
                        .min()
                        .unwrap_or(deadline)
                        .min(deadline);
                    self.wait_response(next.saturating_duration_since(Instant::now()));
                }
                Err(e) => {
                    return Err(Error::Dds(format!(
                        "a malformed response from {}: {e:?}",
                        self.name
                    )))
                }
            }
        }
        Ok(out
            .into_iter()
            .map(|r| r.expect("every response arrived"))
            .collect())
    }
}

/// Waits until `client` has matched a server's request reader and response writer, or `timeout`
/// passes.
pub fn wait_for_service<Req: Message + 'static, Resp: Message + 'static>(
    client: &Client<Req, Resp>,
    node: &GraphNode,
    timeout: Duration,
) -> bool {
    let deadline = Instant::now() + timeout;
    let mut wait = Box::pin(client.wait_for_service(&node.node));
    loop {
        if (&mut wait).now_or_never().is_some() {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A parameter value for [`set_parameter`].
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    DoubleArray(Vec<f64>),
}

fn raw_value(v: &ParamValue) -> raw::ParameterValue {
    let mut r = raw::ParameterValue {
        ptype: raw::ParameterType::NOT_SET,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    };
    match v {
        ParamValue::Bool(b) => (r.ptype, r.boolean_value) = (raw::ParameterType::BOOL, *b),
        ParamValue::Integer(i) => (r.ptype, r.int_value) = (raw::ParameterType::INTEGER, *i),
        ParamValue::Double(d) => (r.ptype, r.double_value) = (raw::ParameterType::DOUBLE, *d),
        ParamValue::String(s) => {
            (r.ptype, r.string_value) = (raw::ParameterType::STRING, s.clone())
        }
        ParamValue::DoubleArray(a) => {
            (r.ptype, r.double_array) = (raw::ParameterType::DOUBLE_ARRAY, a.clone())
        }
    }
    r
}

/// A client of node `target`'s `set_parameters` service (`target` is a fully qualified node
/// name, `/panda_sim`).
pub struct ParameterClient {
    client: ServiceClient<SetParametersRequest, SetParametersResponse>,
}

impl ParameterClient {
    pub fn new(node: &mut GraphNode, target: &str) -> Result<ParameterClient> {
        let name = format!("{}/set_parameters", target.trim_end_matches('/'));
        Ok(ParameterClient {
            client: node.client_on(&name, "rcl_interfaces/srv/SetParameters")?,
        })
    }

    /// Sets one parameter: `Ok(Ok(()))` when the node took it, `Ok(Err(reason))` when it
    /// refused it, `Err` when it did not answer.
    pub fn set(
        &self,
        node: &GraphNode,
        name: &str,
        value: &ParamValue,
        timeout: Duration,
    ) -> Result<Result<(), String>> {
        let req = SetParametersRequest {
            parameter: vec![raw::Parameter {
                name: name.to_string(),
                value: raw_value(value),
            }],
        };
        let resp = self.client.call(node, req, timeout)?;
        let r = resp.results.into_iter().next().ok_or_else(|| {
            Error::Invalid(format!("{} answered with no result", self.client.name()))
        })?;
        Ok(if r.successful { Ok(()) } else { Err(r.reason) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_split_into_namespace_and_base() {
        assert_eq!(
            split_name("/surface/get_surface").unwrap(),
            Name::new("/surface", "get_surface").unwrap()
        );
        assert_eq!(
            split_name("/panda_sim/set_parameters").unwrap(),
            Name::new("/panda_sim", "set_parameters").unwrap()
        );
        assert_eq!(split_name("/x").unwrap(), Name::new("/", "x").unwrap());
    }

    #[test]
    fn the_mapping_follows_the_rmw() {
        assert_eq!(mapping_for(None), ServiceMapping::Enhanced);
        assert_eq!(
            mapping_for(Some("rmw_fastrtps_cpp")),
            ServiceMapping::Enhanced
        );
        assert_eq!(
            mapping_for(Some("rmw_cyclonedds_cpp")),
            ServiceMapping::Cyclone
        );
    }

    #[test]
    fn service_types_are_checked_against_the_table() {
        use nerfpush_msgs::{
            GetSurfaceRequest, GetSurfaceResponse, PredictBatchRequest, PredictBatchResponse,
        };
        assert!(check_types::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE).is_ok());
        assert!(check_types::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH).is_ok());
        let e = check_types::<GetSurfaceRequest, GetSurfaceResponse>(PREDICT_BATCH).unwrap_err();
        assert!(format!("{e}").contains("/dynamics/predict"), "{e}");
    }
}

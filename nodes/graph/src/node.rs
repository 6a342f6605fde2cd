//! A ROS node on the graph's context: typed publishers and subscriptions that use the topic table,
//! malformed or non-finite samples logged and dropped, ROS time that follows `/clock` when
//! `use_sim_time` is set, and the process's `--ros-args` applied (name, namespace, remapped
//! names, parameter values), as rcl applies them to a ROS 2 node.
use crate::context::DdsSettings;
use crate::error::system;
use crate::parameters::{Changes, Parameters, Phase, PhaseHandle};
use crate::ros_args::{NameKind, RosArgs};
use crate::topics::TopicSpec;
use crate::{Error, Result};
use nerfpush_msgs::{RosMessage, Time};
use ros2_client::{
    Context, MessageInfo, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue,
    Publisher, QosProfile, Subscription,
};
use rustdds::mio1::{Events, Interest, Poll, Token};
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Options a node is started with (from its command line).
#[derive(Debug, Clone, Default)]
pub struct NodeConfig {
    pub use_sim_time: bool,
}

pub struct GraphNode {
    // Dropped in this order: the logs stop going to the node's /rosout writer, the node (its drop
    // tells the spinner to stop), our handle on the context, and then the spinner thread is
    // joined, whose readers go while its own handle keeps the participant up.
    _rosout: Option<crate::logging::RosoutSink>,
    pub node: Node,
    pub context: Context,
    _spinner: SpinnerThread,
    name: String,
    namespace: String,
    ros_args: RosArgs,
    overridden: BTreeSet<String>,
}

/// Announces rosidl's type hash with every reader and writer of a type nerfpush_msgs knows, in
/// the endpoint's USER_DATA as the rmw layers do (`typehash=RIHS01_...;`): where `ros2 topic
/// info -v` reads an endpoint's type hash. A service's request and response endpoints are left
/// without (rmw announces the service's hash there, not theirs).
pub fn announce_type_hashes(dp: &rustdds::DomainParticipant) {
    for (ros_type, hash) in nerfpush_msgs::type_hash::all_type_hashes() {
        if ros_type.ends_with("_Request") || ros_type.ends_with("_Response") {
            continue;
        }
        dp.set_type_user_data(
            &crate::topics::dds_type_name(ros_type),
            format!("typehash={hash};").into_bytes(),
        );
    }
}

/// The node's spinner thread, joined on drop (after the node has told it to stop).
struct SpinnerThread(Option<std::thread::JoinHandle<()>>);

impl Drop for SpinnerThread {
    fn drop(&mut self) {
        if let Some(h) = self.0.take() {
            let _ = h.join();
        }
    }
}

impl GraphNode {
    /// Creates ROS node `name` (in namespace `/`) on a context built from the environment, and
    /// starts its spinner (parameter services, `/clock` for sim time, graph updates). The
    /// process's `--ros-args` apply ([`crate::ros_args::global`]).
    pub fn new(name: &str, config: &NodeConfig) -> Result<GraphNode> {
        Self::with_options(name, config, NodeOptions::new())
    }

    pub fn with_context(context: Context, name: &str, config: &NodeConfig) -> Result<GraphNode> {
        Self::with_context_and_options(context, name, config, NodeOptions::new())
    }

    /// Like [`Self::new`], with the node's own parameters declared in `options`.
    pub fn with_options(
        name: &str,
        config: &NodeConfig,
        options: NodeOptions,
    ) -> Result<GraphNode> {
        let context = DdsSettings::from_env()?.context()?;
        Self::with_context_and_options(context, name, config, options)
    }

    pub fn with_context_and_options(
        context: Context,
        name: &str,
        config: &NodeConfig,
        options: NodeOptions,
    ) -> Result<GraphNode> {
        Self::with_ros_args(context, name, config, options, crate::ros_args::global())
    }

    /// Like [`Self::with_context_and_options`], with these ROS arguments rather than the
    /// process's: `__node`/`__ns` rename the node, remap rules apply to the names the topic,
    /// service and action helpers are given, and parameter values replace the declared ones
    /// (typed as declared; a name the node does not declare is an error, but for a wildcard
    /// section of a params file).
    pub fn with_ros_args(
        context: Context,
        name: &str,
        config: &NodeConfig,
        options: NodeOptions,
        ros_args: &RosArgs,
    ) -> Result<GraphNode> {
        Self::build(context, name, config, options, ros_args, None)
    }

    /// Like [`Self::new`], with the node's own parameters ([`Parameters`]): the changes the
    /// node's loop takes come back beside the node, the command line's values among them.
    pub fn with_parameters(
        name: &str,
        config: &NodeConfig,
        parameters: Parameters,
    ) -> Result<(GraphNode, Changes)> {
        let context = DdsSettings::from_env()?.context()?;
        Self::with_parameters_on(context, name, config, parameters, crate::ros_args::global())
    }

    /// [`Self::with_parameters`] on `context`, with these ROS arguments rather than the
    /// process's.
    pub fn with_parameters_on(
        context: Context,
        name: &str,
        config: &NodeConfig,
        parameters: Parameters,
        ros_args: &RosArgs,
    ) -> Result<(GraphNode, Changes)> {
        let (options, phase, changes) = parameters.into_options(NodeOptions::new());
        let node = Self::build(context, name, config, options, ros_args, Some(&phase))?;
        phase.set(Phase::Running);
        Ok((node, changes))
    }

    fn build(
        context: Context,
        name: &str,
        config: &NodeConfig,
        options: NodeOptions,
        ros_args: &RosArgs,
        phase: Option<&PhaseHandle>,
    ) -> Result<GraphNode> {
        let (namespace, name) = ros_args.node_identity("/", name);
        announce_type_hashes(&context.domain_participant());
        let options = options
            .enable_rosout(ros_args.rosout_logs())
            .declare_parameter("use_sim_time", ParameterValue::Boolean(config.use_sim_time));
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| Error::Invalid(format!("bad node name {namespace:?} {name:?}: {e:?}")))?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| Error::Dds(format!("creating node {name}: {e:?}")))?;
        if let Some(p) = phase {
            p.set(Phase::CommandLine);
        }
        let overridden = apply_overrides(&node, ros_args)?;
        let spinner = node
            .spinner()
            .map_err(|e| Error::Dds(format!("node spinner: {e:?}")))?;
        let keep = context.clone();
        let thread = std::thread::Builder::new()
            .name(format!("{name}-spin"))
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::warn!("node spinner stopped: {e:?}");
                }
                // The spinner's readers are gone now; the participant may go too.
                drop(keep);
            })
            .map_err(system("spawning the spinner thread"))?;
        let rosout = ros_args.rosout_logs().then(|| {
            crate::logging::rosout_sink(
                node.logging_handle(),
                crate::logging::logger_name(&namespace, &name),
            )
        });
        Ok(GraphNode {
            _rosout: rosout,
            node,
            context,
            _spinner: SpinnerThread(Some(thread)),
            name,
            namespace,
            ros_args: ros_args.clone(),
            overridden,
        })
    }

    /// The node's name (after a `__node` remap).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The node's namespace (`/` unless `__ns` says otherwise).
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    pub fn fully_qualified_name(&self) -> String {
        self.node.fully_qualified_name()
    }

    /// `name` as this node uses it: fully qualified in the node's namespace, then remapped.
    pub fn resolve(&self, name: &str, kind: NameKind) -> Result<String> {
        self.ros_args
            .resolve(name, kind, &self.namespace, &self.name)
            .map_err(Error::Invalid)
    }

    /// Whether the node was started with a value for parameter `name` (`-p`, `--params-file`).
    pub fn overridden(&self, name: &str) -> bool {
        self.overridden.contains(name)
    }

    /// The value of parameter `name`, as a `T`.
    pub fn parameter<T: FromParameter>(&self, name: &str) -> Result<T> {
        let v = self.node.get_parameter(name).ok_or_else(|| {
            Error::Invalid(format!(
                "node {} has no parameter {name}",
                self.fully_qualified_name()
            ))
        })?;
        T::from_parameter(&v).ok_or_else(|| {
            Error::Invalid(format!(
                "parameter {name} is {v:?}, not a {}",
                std::any::type_name::<T>()
            ))
        })
    }

    /// ROS time: sim time from `/clock` when `use_sim_time` is on, else the system clock.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.node.time_now().to_nanos())
    }

    /// Whether [`Self::now`] follows `/clock`.
    pub fn use_sim_time(&self) -> bool {
        matches!(
            self.node.get_parameter("use_sim_time"),
            Some(ParameterValue::Boolean(true))
        )
    }

    fn topic<M: RosMessage>(
        &mut self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<(rustdds::Topic, String)> {
        let (pkg, ty) = M::package_and_name();
        let resolved = self.resolve(name, NameKind::Topic)?;
        let topic_name = Name::parse(&resolved)
            .map_err(|e| Error::Invalid(format!("bad topic name {resolved:?}: {e:?}")))?;
        let topic = self
            .node
            .create_topic(&topic_name, message_type_name::<M>(pkg, ty), qos)
            .map_err(|e| Error::Dds(format!("creating topic {resolved}: {e:?}")))?;
        Ok((topic, resolved))
    }

    /// A publisher on a topic of the table, with the table's QoS.
    pub fn publisher<M: RosMessage>(&mut self, spec: TopicSpec) -> Result<Publisher<M>> {
        check_type::<M>(spec)?;
        self.publisher_on(spec.name, spec.qos())
    }

    pub fn publisher_on<M: RosMessage>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>> {
        let (topic, resolved) = self.topic::<M>(name, &qos)?;
        self.node
            .create_publisher(&topic, Some(qos))
            .map_err(|e| Error::Dds(format!("publisher on {resolved}: {e:?}")))
    }

    /// A subscription on a topic of the table, with the table's QoS.
    pub fn subscription<M: RosMessage>(&mut self, spec: TopicSpec) -> Result<TypedSubscription<M>> {
        check_type::<M>(spec)?;
        self.subscription_on(spec.name, spec.qos())
    }

    pub fn subscription_on<M: RosMessage>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<TypedSubscription<M>> {
        let (topic, resolved) = self.topic::<M>(name, &qos)?;
        let inner: Subscription<M> = self
            .node
            .create_subscription(&topic, Some(qos))
            .map_err(|e| Error::Dds(format!("subscription on {resolved}: {e:?}")))?;
        TypedSubscription::new(inner, &resolved)
    }
}

/// Sets the node's parameters to the values its ROS arguments give them, typed as declared.
/// Returns the names set.
fn apply_overrides(node: &Node, ros_args: &RosArgs) -> Result<BTreeSet<String>> {
    let fqn = node.fully_qualified_name();
    let mut set = BTreeSet::new();
    for o in ros_args.overrides_for(&fqn) {
        let declared = match node.get_parameter(&o.name) {
            Some(v) => v,
            None if node.allow_undeclared_parameters() => ParameterValue::NotSet,
            None if o.strict => {
                let mut names = node.list_parameters();
                names.sort();
                return Err(Error::Invalid(format!(
                    "node {fqn} has no parameter {:?} ({} sets it); its parameters are {}",
                    o.name,
                    o.origin,
                    names.join(", ")
                )));
            }
            None => {
                tracing::debug!(
                    "{}: {fqn} has no parameter {:?}; left for other nodes",
                    o.origin,
                    o.name
                );
                continue;
            }
        };
        let value = crate::ros_args::typed_value(&o, &declared)
            .map_err(|e| Error::Invalid(format!("node {fqn}: {e}")))?;
        node.set_parameter(&o.name, value).map_err(|e| {
            Error::Invalid(format!("node {fqn}: {} refused {}: {e}", o.name, o.origin))
        })?;
        set.insert(o.name);
    }
    Ok(set)
}

/// Parameter values as Rust values, for [`GraphNode::parameter`].
pub trait FromParameter: Sized {
    fn from_parameter(v: &ParameterValue) -> Option<Self>;
}

macro_rules! from_parameter {
    ($($t:ty => $variant:ident),* $(,)?) => {$(
        impl FromParameter for $t {
            fn from_parameter(v: &ParameterValue) -> Option<Self> {
                match v {
                    ParameterValue::$variant(x) => Some(x.clone()),
                    _ => None,
                }
            }
        }
    )*};
}

from_parameter!(bool => Boolean, i64 => Integer, f64 => Double, String => String, Vec<bool> => BooleanArray, Vec<i64> => IntegerArray, Vec<f64> => DoubleArray, Vec<String> => StringArray);

/// The DDS type name of a topic's type: `pkg::msg::dds_::T_`, or `pkg::srv::dds_::S_Event_` for
/// a type rosidl derives from a service.
fn message_type_name<M: RosMessage>(pkg: &str, ty: &str) -> MessageTypeName {
    match M::TYPE_NAME.split('/').nth(1) {
        Some(kind) if kind != "msg" => MessageTypeName::new_prefix(pkg, ty, kind.to_string()),
        _ => MessageTypeName::new(pkg, ty),
    }
}

fn check_type<M: RosMessage>(spec: TopicSpec) -> Result<()> {
    if spec.type_name != M::TYPE_NAME {
        return Err(Error::Invalid(format!(
            "topic {} carries {}, not {}",
            spec.name,
            spec.type_name,
            M::TYPE_NAME
        )));
    }
    Ok(())
}

/// A subscription that hands out only well-formed samples with finite numbers; the others are
/// logged (with the reason) and counted.
pub struct TypedSubscription<M: RosMessage> {
    inner: Subscription<M>,
    topic: String,
    /// [`Self::recv_timeout`]'s own poll, made on its first call; `None` once the subscription
    /// is in a [`crate::WaitSet`] (a reader registers with one poll at a time).
    waiting: Waiting,
    dropped: AtomicU64,
}

enum Waiting {
    NotYet,
    Own(Poll, Events),
    InSet,
}

impl<M: RosMessage> TypedSubscription<M> {
    fn new(inner: Subscription<M>, topic: &str) -> Result<Self> {
        Ok(TypedSubscription {
            inner,
            topic: topic.to_string(),
            waiting: Waiting::NotYet,
            dropped: AtomicU64::new(0),
        })
    }

    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Samples dropped as malformed or invalid so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The next valid sample already received, if any.
    pub fn try_take(&self) -> Option<(M, MessageInfo)> {
        loop {
            match self.inner.take() {
                Ok(Some((msg, info))) => match msg.validate() {
                    Ok(()) => return Some((msg, info)),
                    Err(e) => {
                        self.dropped.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(topic = %self.topic, "dropped a {} sample: {e}", M::TYPE_NAME);
                    }
                },
                Ok(None) => return None,
                Err(e) => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(topic = %self.topic, "dropped a malformed {} sample: {e:?}", M::TYPE_NAME);
                }
            }
        }
    }

    /// The next sample already received that decodes, with what validation found: for nodes
    /// that answer an invalid request (a refusal with the reason) rather than drop it.
    pub fn try_take_checked(
        &self,
    ) -> Option<(M, MessageInfo, Result<(), nerfpush_msgs::InvalidField>)> {
        loop {
            match self.inner.take() {
                Ok(Some((msg, info))) => {
                    let check = msg.validate();
                    if let Err(e) = &check {
                        self.dropped.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(topic = %self.topic, "an invalid {} sample: {e}", M::TYPE_NAME);
                    }
                    return Some((msg, info, check));
                }
                Ok(None) => return None,
                Err(e) => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(topic = %self.topic, "dropped a malformed {} sample: {e:?}", M::TYPE_NAME);
                }
            }
        }
    }

    /// Waits up to `timeout` for the next valid sample.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Option<(M, MessageInfo)> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_take() {
                return Some(s);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            let wait = left.min(Duration::from_millis(50));
            if matches!(self.waiting, Waiting::NotYet) {
                self.waiting = match Poll::new().and_then(|poll| {
                    poll.registry()
                        .register(&mut self.inner, Token(0), Interest::READABLE)?;
                    Ok(poll)
                }) {
                    Ok(poll) => Waiting::Own(poll, Events::with_capacity(4)),
                    Err(e) => {
                        tracing::warn!(topic = %self.topic, "no poll for the subscription: {e}");
                        Waiting::InSet
                    }
                };
            }
            match &mut self.waiting {
                // Edge-triggered: wake on new data, or re-check at least every 50 ms.
                Waiting::Own(poll, events) => {
                    let _ = poll.poll(events, Some(wait));
                }
                // Its news wakes the set, not this call: look again every millisecond.
                Waiting::NotYet | Waiting::InSet => {
                    std::thread::sleep(wait.min(Duration::from_millis(1)))
                }
            }
        }
    }
}

/// A subscription in a [`crate::WaitSet`] wakes it on new samples.
impl<M: RosMessage> rustdds::mio1::event::Source for TypedSubscription<M> {
    fn register(
        &mut self,
        registry: &rustdds::mio1::Registry,
        token: Token,
        interests: Interest,
    ) -> std::io::Result<()> {
        if let Waiting::Own(poll, _) = &self.waiting {
            poll.registry().deregister(&mut self.inner)?;
        }
        self.waiting = Waiting::InSet;
        self.inner.register(registry, token, interests)
    }

    fn reregister(
        &mut self,
        registry: &rustdds::mio1::Registry,
        token: Token,
        interests: Interest,
    ) -> std::io::Result<()> {
        self.inner.reregister(registry, token, interests)
    }

    fn deregister(&mut self, registry: &rustdds::mio1::Registry) -> std::io::Result<()> {
        self.inner.deregister(registry)
    }
}

/// Waits until `publisher` has at least `n` matched subscriptions, or `timeout` passes.
pub fn wait_for_subscribers<M: serde::Serialize>(
    node: &GraphNode,
    publisher: &Publisher<M>,
    n: usize,
    timeout: Duration,
) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if publisher.get_subscription_count(&node.node) >= n {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

//! `nerfpush launch`: the graph from a launch description (`launch_scripts/graph.yaml`), one
//! process per node, each started once the one before it is ready (a topic's first message, a
//! service or an action up, a subscription seen), logs prefixed with the node's name, the run
//! recorded to `bags/<run>/`, and everything stopped cleanly on Ctrl-C or when one node dies,
//! saying which.
use crate::procs::Procs;
use crate::stages::{self, StageOptions};
use crate::{Error, Result};
use clap::Args;
use graph::{DdsSettings, GraphNode, NodeConfig};
use nerfpush_msgs::{PushToGoalFeedback, PushToGoalGoal, PushToGoalResult};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// When a node counts as ready: one of `topic`, `service`, `action` or `subscribes`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReadyEntry {
    pub topic: Option<String>,
    pub service: Option<String>,
    pub action: Option<String>,
    pub subscribes: Option<String>,
}

impl ReadyEntry {
    pub fn condition(&self, node: &str) -> Result<Ready> {
        match (&self.topic, &self.service, &self.action, &self.subscribes) {
            (Some(t), None, None, None) => Ok(Ready::Topic(t.clone())),
            (None, Some(s), None, None) => Ok(Ready::Service(s.clone())),
            (None, None, Some(a), None) => Ok(Ready::Action(a.clone())),
            (None, None, None, Some(t)) => Ok(Ready::Subscribes(t.clone())),
            _ => Err(Error::Invalid(format!(
                "{node}: ready takes exactly one of topic, service, action, subscribes"
            ))),
        }
    }
}

/// When a node counts as ready.
#[derive(Debug, Clone, PartialEq)]
pub enum Ready {
    /// A first message on this topic of the table (latched or periodic).
    Topic(String),
    /// This service of the table is up.
    Service(String),
    /// This action of the table is up.
    Action(String),
    /// Some reader of this topic has been discovered.
    Subscribes(String),
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeEntry {
    pub name: String,
    pub executable: String,
    #[serde(default)]
    pub arguments: Vec<String>,
    pub ready: ReadyEntry,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchDescription {
    pub nodes: Vec<NodeEntry>,
}

/// The launch description shipped with the project.
pub fn default_description() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_scripts/graph.yaml")
}

impl LaunchDescription {
    pub fn load(path: &Path) -> Result<LaunchDescription> {
        let d: LaunchDescription = graph::config::load(path)?;
        for n in &d.nodes {
            n.ready.condition(&n.name)?;
        }
        Ok(d)
    }

    /// The arguments with `{name}` replaced from `vars`; an unknown name is an error.
    pub fn arguments(entry: &NodeEntry, vars: &BTreeMap<String, String>) -> Result<Vec<String>> {
        entry
            .arguments
            .iter()
            .map(|a| {
                let mut out = a.clone();
                while let Some(start) = out.find('{') {
                    let end = out[start..].find('}').map(|e| start + e).ok_or_else(|| {
                        Error::Invalid(format!("{}: unclosed {{ in {a:?}", entry.name))
                    })?;
                    let key = &out[start + 1..end];
                    let v = vars.get(key).ok_or_else(|| {
                        Error::Invalid(format!(
                            "{}: {{{key}}} is not known (known: {})",
                            entry.name,
                            vars.keys().cloned().collect::<Vec<_>>().join(", ")
                        ))
                    })?;
                    out.replace_range(start..=end, v);
                }
                Ok(out)
            })
            .collect()
    }
}

/// A running graph.
pub struct Graph {
    pub procs: Procs,
    pub node: GraphNode,
    pub bag: PathBuf,
}

fn wait_ready(
    node: &mut GraphNode,
    ready: &Ready,
    procs: &mut Procs,
    name: &str,
    stop: &AtomicBool,
    timeout: Duration,
) -> Result<()> {
    let deadline = Instant::now() + timeout;
    let check_alive = |procs: &mut Procs| -> Result<()> {
        if let Some((n, s)) = procs.dead() {
            return Err(Error::Process(format!(
                "{n} exited ({s}) before the graph was ready"
            )));
        }
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted(format!(
                "interrupted while starting {name}"
            )));
        }
        if Instant::now() > deadline {
            return Err(Error::Timeout(format!(
                "{name} was not ready within {:.0} s ({ready:?})",
                timeout.as_secs_f64()
            )));
        }
        Ok(())
    };
    match ready {
        Ready::Topic(t) => {
            let spec = graph::topics::lookup(t).ok_or_else(|| {
                Error::Invalid(format!(
                    "{name}: ready on {t}, which is not a topic of the table"
                ))
            })?;
            let sub = graph::raw::RawReader::new(node, t, spec.type_name, &spec.qos())?;
            loop {
                if sub.take().is_some() {
                    return Ok(());
                }
                check_alive(procs)?;
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        Ready::Service(s) => {
            let spec = graph::service::SERVICES
                .iter()
                .find(|x| x.name == s)
                .ok_or_else(|| {
                    Error::Invalid(format!("{name}: {s} is not a service of the table"))
                })?;
            let up = match spec.type_name {
                "nerfpush_msgs/srv/GetSurface" => {
                    let c = node.client::<nerfpush_msgs::GetSurfaceRequest, nerfpush_msgs::GetSurfaceResponse>(*spec)?;
                    Box::new(move |n: &GraphNode| c.wait_for_service(n, Duration::from_millis(50)))
                        as Box<dyn Fn(&GraphNode) -> bool>
                }
                _ => {
                    let c = node.client::<nerfpush_msgs::PredictBatchRequest, nerfpush_msgs::PredictBatchResponse>(*spec)?;
                    Box::new(move |n: &GraphNode| c.wait_for_service(n, Duration::from_millis(50)))
                }
            };
            while !up(node) {
                check_alive(procs)?;
            }
            Ok(())
        }
        Ready::Action(a) => {
            let spec = graph::action::ACTIONS
                .iter()
                .find(|x| x.name == a)
                .ok_or_else(|| {
                    Error::Invalid(format!("{name}: {a} is not an action of the table"))
                })?;
            let c =
                node.action_client::<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>(*spec)?;
            while !c.wait_for_server(node, Duration::from_millis(50)) {
                check_alive(procs)?;
            }
            Ok(())
        }
        Ready::Subscribes(t) => {
            let dds = graph::topics::dds_topic_name(t);
            loop {
                if node
                    .context
                    .domain_participant()
                    .discovered_readers()
                    .iter()
                    .any(|r| r.subscription_topic_data.topic_name() == &dds)
                {
                    return Ok(());
                }
                check_alive(procs)?;
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
}

impl Graph {
    /// Starts every node of `desc` in order, each once the last is ready.
    pub fn start(
        desc: &LaunchDescription,
        vars: &BTreeMap<String, String>,
        bag: PathBuf,
        stop: &AtomicBool,
    ) -> Result<Graph> {
        Graph::start_on(desc, vars, bag, stop, None)
    }

    /// As [`Graph::start`], on ROS domain `domain` (the nodes' `ROS_DOMAIN_ID`) when given.
    pub fn start_on(
        desc: &LaunchDescription,
        vars: &BTreeMap<String, String>,
        bag: PathBuf,
        stop: &AtomicBool,
        domain: Option<u16>,
    ) -> Result<Graph> {
        let mut procs = Procs::new();
        let settings = DdsSettings::from_env()?;
        let settings = DdsSettings {
            domain_id: domain.unwrap_or(settings.domain_id),
            ..settings
        };
        let mut node =
            GraphNode::with_context(settings.context()?, "launch", &NodeConfig::default())?;
        let env = [("ROS_DOMAIN_ID".to_string(), settings.domain_id.to_string())];
        let mut launched = Vec::new();
        for entry in &desc.nodes {
            let args = LaunchDescription::arguments(entry, vars)?;
            launched.push(serde_json::json!({"name": entry.name, "executable": entry.executable, "arguments": args}));
            let t0 = Instant::now();
            procs.spawn(&entry.name, &entry.executable, &args, &env)?;
            wait_ready(
                &mut node,
                &entry.ready.condition(&entry.name)?,
                &mut procs,
                &entry.name,
                stop,
                Duration::from_secs(300),
            )?;
            eprintln!(
                "launch: {} ready in {:.1} s",
                entry.name,
                t0.elapsed().as_secs_f64()
            );
        }
        // What ran, beside the bag (the recorder made its directory): `nerfpush replay-check`
        // replays each node with its own arguments.
        let record = serde_json::json!({"nodes": launched, "variables": vars});
        let path = bag.join("launch.json");
        if let Err(e) = std::fs::write(&path, serde_json::to_string_pretty(&record)? + "\n") {
            eprintln!("launch: could not write {}: {e}", path.display());
        }
        Ok(Graph { procs, node, bag })
    }

    /// Waits until Ctrl-C (`Ok`) or a node dies (`Err` naming it), then stops the others, the
    /// recorder last so it keeps what they sent.
    pub fn wait(&mut self, stop: &AtomicBool) -> Result<()> {
        loop {
            if stop.load(Ordering::Relaxed) {
                return self.stop();
            }
            if let Some((name, status)) = self.procs.dead() {
                eprintln!("launch: {name} exited ({status}); stopping the others");
                self.stop()?;
                return Err(Error::Process(format!("{name} exited ({status})")));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Stops every node: the recorder last.
    pub fn stop(&mut self) -> Result<()> {
        for name in [
            "mppi",
            "action_sampler",
            "dynamics",
            "panda_sim",
            "surface_server",
        ] {
            self.procs.stop_matching(name, Duration::from_secs(10))?;
        }
        self.procs.stop_all(Duration::from_secs(20))
    }
}

/// The launch options `launch`, `run` and `eval` share (the object comes separately).
#[derive(Args, Debug, Clone)]
pub struct LaunchOptions {
    /// The launch description (default: launch_scripts/graph.yaml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where the run's bag goes: <bag-dir>/<run>/.
    #[arg(long, default_value = "bags")]
    pub bag_dir: PathBuf,
    /// The object's start pose x,y,theta.
    #[arg(long, default_value = "0.5,0,0", allow_hyphen_values = true)]
    pub start: String,
    /// panda_sim's real-time factor (0: pushes as fast as it can).
    #[arg(long, default_value_t = 0.0)]
    pub real_time_factor: f64,
    /// NeRF training time when the object's NeRF is missing (s).
    #[arg(long, default_value_t = crate::stages::StageOptions::default().nerf_seconds)]
    pub nerf_seconds: f64,
    /// Pushes to collect when the object's push data is missing.
    #[arg(long, default_value_t = crate::stages::StageOptions::default().pushes)]
    pub pushes: usize,
    /// Use this NeRF model instead of the cached stage's: DIR for every object, or
    /// OBJECT=DIR[,OBJECT=DIR...] for some.
    #[arg(long)]
    pub nerf_model: Option<String>,
    /// Use this dynamics model instead of the cached stage's: DIR, or OBJECT=DIR[,...].
    #[arg(long)]
    pub dynamics_model: Option<String>,
}

impl LaunchOptions {
    /// These options for `object`.
    pub fn for_object(&self, object: &str) -> LaunchArgs {
        LaunchArgs {
            object: object.to_string(),
            options: self.clone(),
        }
    }
}

/// `nerfpush launch`: an object and the launch options.
#[derive(Args, Debug, Clone)]
pub struct LaunchArgs {
    #[arg(long)]
    pub object: String,
    #[command(flatten)]
    pub options: LaunchOptions,
}

/// The model of `object` in a `--nerf-model`/`--dynamics-model` value: DIR (every object's), or
/// a list OBJECT=DIR,OBJECT=DIR (objects not named use the cached stage).
pub fn model_for(spec: &Option<String>, object: &str, flag: &str) -> Result<Option<PathBuf>> {
    let Some(spec) = spec else { return Ok(None) };
    fn named(s: &str) -> Option<(&str, &str)> {
        s.split_once('=')
            .filter(|(o, _)| !o.is_empty() && !o.contains('/'))
    }
    if named(spec).is_none() {
        return Ok(Some(PathBuf::from(spec)));
    }
    for part in spec.split(',') {
        let (o, dir) = named(part).ok_or_else(|| {
            Error::Invalid(format!("{flag} {spec:?}: {part:?} is not OBJECT=DIR"))
        })?;
        if o == object {
            return Ok(Some(PathBuf::from(dir)));
        }
    }
    Ok(None)
}

/// The stages the graph needs (made if missing) and the description's variables.
pub fn prepare(
    a: &LaunchArgs,
    run: &str,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(LaunchDescription, BTreeMap<String, String>, PathBuf)> {
    let data = assets::data_dir();
    stages::assets(&data)?;
    let info = assets::ObjectInfo::load(&data, &a.object)?;
    let o = &a.options;
    let opts = StageOptions {
        nerf_seconds: o.nerf_seconds,
        pushes: o.pushes,
        ..StageOptions::default()
    };
    let nerf = match model_for(&o.nerf_model, &a.object, "--nerf-model")? {
        Some(m) => m,
        None => stages::nerf(&data, &a.object, &opts, stop)?,
    };
    let model = match model_for(&o.dynamics_model, &a.object, "--dynamics-model")? {
        Some(m) => m,
        None => stages::dynamics(&data, &a.object, dynamics::ModelKind::Absolute, &opts, stop)?,
    };
    let desc_path = o.config.clone().unwrap_or_else(default_description);
    let desc = LaunchDescription::load(&desc_path).map_err(|cause| Error::Description {
        path: desc_path.clone(),
        cause: Box::new(cause),
    })?;
    let bag = o.bag_dir.join(run);
    if bag.exists() {
        return Err(Error::Invalid(format!("{} exists", bag.display())));
    }
    std::fs::create_dir_all(&o.bag_dir)?;
    let abs = |p: &Path| {
        std::fs::canonicalize(p)
            .unwrap_or_else(|_| p.to_path_buf())
            .display()
            .to_string()
    };
    let vars: BTreeMap<String, String> = [
        ("object", a.object.clone()),
        ("start", o.start.clone()),
        ("nerf_model", abs(&nerf)),
        ("dynamics_model", abs(&model)),
        ("push_z", info.push_z_m.to_string()),
        ("bag", bag.display().to_string()),
        ("real_time_factor", o.real_time_factor.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    Ok((desc, vars, bag))
}

/// A run's name: the object and the wall time.
pub fn run_name(prefix: &str) -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!("{prefix}_{secs}")
}

pub fn launch(a: LaunchArgs) -> Result<()> {
    let stop = graph::process::stop_flag()?;
    let (desc, vars, bag) = prepare(&a, &run_name(&format!("launch_{}", a.object)), &stop)?;
    let mut g = Graph::start(&desc, &vars, bag.clone(), &stop)?;
    eprintln!(
        "launch: the graph is up, recording to {}; Ctrl-C stops it",
        bag.display()
    );
    g.wait(&stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_description_loads_and_fills_its_arguments() {
        let d = LaunchDescription::load(&default_description()).unwrap();
        let names: Vec<&str> = d.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "surface_server",
                "panda_sim",
                "action_sampler",
                "dynamics",
                "mppi",
                "recorder"
            ]
        );
        let vars: BTreeMap<String, String> = [
            ("object", "cube"),
            ("start", "0.5,0,0"),
            ("nerf_model", "N"),
            ("dynamics_model", "D"),
            ("push_z", "0.05"),
            ("bag", "B"),
            ("real_time_factor", "0"),
        ]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        assert_eq!(
            LaunchDescription::arguments(&d.nodes[0], &vars).unwrap(),
            ["--model", "N"]
        );
        assert_eq!(
            d.nodes[4].ready.condition("mppi").unwrap(),
            Ready::Action("/push_to_goal".into())
        );
        let mut missing = vars.clone();
        missing.remove("bag");
        let e = LaunchDescription::arguments(&d.nodes[5], &missing)
            .unwrap_err()
            .to_string();
        assert!(e.contains("{bag}"), "{e}");
        let two = ReadyEntry {
            topic: Some("/a".into()),
            service: Some("/b".into()),
            action: None,
            subscribes: None,
        };
        assert!(two.condition("x").is_err());
    }
}

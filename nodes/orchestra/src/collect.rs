//! The report's random push trajectories (`nerfpush collect`) through real nodes. Each of W
//! workers is its own ROS domain with a surface_server (the object's NeRF), a panda_sim, an
//! action_sampler in explore mode and a recorder writing `BAG/worker_<k>/`; training reads the
//! worker bags together. Stopping (the push count reached, Ctrl-C, or a node dying) turns
//! exploring off, lets the last results arrive, and closes every bag cleanly.
use crate::procs::Procs;
use crate::{Error, Result};
use graph::service::{ParamValue, ParameterClient};
use graph::topics::PUSH_RESULT;
use graph::{DdsSettings, GraphNode, NodeConfig, TypedSubscription};
use nerfpush_msgs::PushResult;
use ros2_client::qos::History;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// What to collect: `object`'s pushes into the new bag directory `out`.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectConfig {
    pub object: String,
    /// Pushes to carry out (refusals do not count).
    pub pushes: usize,
    /// Pushes per random trajectory (the object is reset between them).
    pub trajectory_length: u32,
    pub workers: usize,
    /// The bag directory to create (one bag per worker inside); it must not exist.
    pub out: PathBuf,
    /// The object's NeRF (default: data/nerf/<object>/model).
    pub model: Option<PathBuf>,
    pub seed: u64,
    /// The sampler's check of the finger's descent against the NeRF.
    pub squeeze_check: bool,
    /// The sampler's push height per push from the NeRF (`action_sampler --height-search`).
    pub height_search: bool,
    /// A dynamics model directory whose tip head vets the sampler's pushes
    /// (`action_sampler --tip-model`), and the probability from which it refuses one.
    pub tip_model: Option<PathBuf>,
    pub tip_limit: f64,
    /// Worker k runs in ROS domain base + k (default: ROS_DOMAIN_ID + 1).
    pub domain_base: Option<u16>,
}

impl Default for CollectConfig {
    /// The report's collection: 5,000 pushes in trajectories of 10, on two workers.
    fn default() -> Self {
        CollectConfig {
            object: String::new(),
            pushes: 5000,
            trajectory_length: 10,
            workers: 2,
            out: PathBuf::new(),
            model: None,
            seed: 1,
            squeeze_check: true,
            height_search: false,
            tip_model: None,
            tip_limit: 0.2,
            domain_base: None,
        }
    }
}

/// What a collection did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CollectReport {
    pub object: String,
    pub workers: usize,
    pub pushes: usize,
    /// From the start to the end of the wait for the pushes under way (3 s after the last was
    /// asked for).
    pub wall_s: f64,
    /// From the start to the last carried-out push's result: the time the pushes took.
    pub collecting_s: f64,
    /// `pushes` over `collecting_s` (over `wall_s` it counted the fixed 3 s wait at the end too,
    /// a tenth of a 600-push collection).
    pub pushes_per_s: f64,
    /// Results by outcome name, refusals included.
    pub outcomes: BTreeMap<String, usize>,
    /// Squeezed pushes (the hand came down on the object) over pushes carried out.
    pub squeeze_rate: f64,
    /// Pushes that tipped the object (lifted or tilted more than 0.1 rad) over pushes carried out.
    pub tilt_rate: f64,
    pub squeeze_check: bool,
    pub bags: Vec<PathBuf>,
    pub stopped_by: String,
}

/// The default model directory of an object's NeRF.
pub fn default_model(data: &Path, object: &str) -> PathBuf {
    data.join("nerf").join(object).join("model")
}

struct Worker {
    domain: u16,
    node: GraphNode,
    results: TypedSubscription<PushResult>,
    sampler: ParameterClient,
}

/// Readers of DDS topic `topic` that other participants have.
fn remote_readers(node: &GraphNode, topic: &str) -> usize {
    node.context
        .domain_participant()
        .discovered_readers()
        .iter()
        .filter(|r| r.subscription_topic_data.topic_name() == topic)
        .count()
}

pub fn collect(a: &CollectConfig, stop: &std::sync::atomic::AtomicBool) -> Result<CollectReport> {
    if a.pushes == 0 || a.workers == 0 {
        return Err(Error::Invalid(
            "--pushes and --workers must be at least 1".to_string(),
        ));
    }
    if a.out.exists() {
        return Err(Error::Invalid(format!(
            "{} exists: collect writes a new bag directory",
            a.out.display()
        )));
    }
    let data = assets::data_dir();
    let info = assets::ObjectInfo::load(&data, &a.object)?;
    let model = a
        .model
        .clone()
        .unwrap_or_else(|| default_model(&data, &a.object));
    if !model.join("model.json").exists() {
        return Err(Error::Invalid(format!(
            "no NeRF model in {} (train one: nerfpush nerf render --object {o} --out data/nerf/{o}/dataset && nerfpush nerf train --data data/nerf/{o}/dataset --out {m})",
            model.display(),
            o = a.object,
            m = model.display()
        )));
    }
    std::fs::create_dir_all(&a.out).map_err(|cause| Error::Io {
        what: "creating".into(),
        path: a.out.clone(),
        cause,
    })?;
    let base = match a.domain_base {
        Some(b) => b,
        None => DdsSettings::from_env()?.domain_id + 1,
    };
    if base as usize + a.workers > 233 {
        return Err(Error::Invalid(format!(
            "domains {base}..{} are not all ROS domains (0..=232)",
            base as usize + a.workers - 1
        )));
    }
    let mut procs = Procs::new();
    let mut workers = Vec::new();
    let mut bags = Vec::new();
    for k in 0..a.workers {
        let domain = base + k as u16;
        let env = vec![
            ("ROS_DOMAIN_ID".to_string(), domain.to_string()),
            (
                "RUST_LOG".to_string(),
                std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
            ),
        ];
        let bag = a.out.join(format!("worker_{k}"));
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        procs.spawn(
            &format!("recorder_{k}"),
            "recorder",
            &s(&[
                "-o",
                bag.to_str().unwrap(),
                "/push/result",
                "/push/command",
                "/surface/contour",
            ]),
            &env,
        )?;
        procs.spawn(
            &format!("surface_server_{k}"),
            "surface_server",
            &s(&["--model", model.to_str().unwrap()]),
            &env,
        )?;
        procs.spawn(
            &format!("panda_sim_{k}"),
            "panda_sim",
            &s(&[
                "--object",
                &a.object,
                "--real-time-factor",
                "0",
                "--clock-hz",
                "10",
                "--joint-states-hz",
                "0",
                "--tf-hz",
                "0",
                "--pose-hz",
                "10",
            ]),
            &env,
        )?;
        let mut sampler_args = s(&[
            "--push-z",
            &info.push_z_m.to_string(),
            "--seed",
            &(a.seed * 1000 + k as u64).to_string(),
            "--trajectory-length",
            &a.trajectory_length.to_string(),
            "--first-push-id",
            &(k as u64 * 1_000_000_000 + 1).to_string(),
            "--squeeze-check",
            &a.squeeze_check.to_string(),
            "--height-search",
            &a.height_search.to_string(),
        ]);
        if let Some(m) = &a.tip_model {
            sampler_args.extend(s(&[
                "--tip-model",
                &std::fs::canonicalize(m)
                    .unwrap_or_else(|_| m.clone())
                    .display()
                    .to_string(),
                "--tip-limit",
                &a.tip_limit.to_string(),
            ]));
        }
        procs.spawn(
            &format!("action_sampler_{k}"),
            "action_sampler",
            &sampler_args,
            &env,
        )?;
        let ctx = DdsSettings {
            domain_id: domain,
            ..DdsSettings::from_env()?
        }
        .context()?;
        let mut node = GraphNode::with_context(ctx, "collect", &NodeConfig::default())?;
        let deep = PUSH_RESULT
            .qos()
            .history(History::KeepLast { depth: 10_000 });
        let results = node.subscription_on::<PushResult>(PUSH_RESULT.name, deep)?;
        let sampler = ParameterClient::new(&mut node, "/action_sampler")?;
        workers.push(Worker {
            domain,
            node,
            results,
            sampler,
        });
        bags.push(bag);
    }

    // Ready: each recorder and sampler reads /push/result and the recorder holds the contour.
    let deadline = Instant::now() + Duration::from_secs(180);
    for w in &workers {
        while remote_readers(&w.node, "rt/push/result") < 2
            || remote_readers(&w.node, "rt/surface/contour") < 1
        {
            if let Some((name, status)) = procs.dead() {
                return Err(Error::Process(format!(
                    "{name} exited ({status}) before the collection started"
                )));
            }
            if Instant::now() > deadline || stop.load(Ordering::Relaxed) {
                return Err(Error::Timeout(format!(
                    "worker in domain {} was not ready within 180 s: /push/result has {} of the 2 readers it needs (the recorder's, action_sampler's), /surface/contour {} of 1 (the recorder's)",
                    w.domain,
                    remote_readers(&w.node, "rt/push/result"),
                    remote_readers(&w.node, "rt/surface/contour"),
                )));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    // The recorder subscribes a little after it discovers a topic.
    std::thread::sleep(Duration::from_millis(500));
    for w in &workers {
        match w.sampler.set(
            &w.node,
            "explore",
            &ParamValue::Bool(true),
            Duration::from_secs(60),
        )? {
            Ok(()) => {}
            Err(reason) => {
                return Err(Error::Refused(format!(
                    "the sampler in domain {} refused explore: {reason}",
                    w.domain
                )))
            }
        }
    }

    let t0 = Instant::now();
    let bar = indicatif::ProgressBar::new(a.pushes as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} {bar:40} {pos}/{len} pushes, {per_sec}, {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("collect {}", a.object));
    let mut report = CollectReport {
        object: a.object.clone(),
        workers: a.workers,
        squeeze_check: a.squeeze_check,
        bags: bags.clone(),
        ..Default::default()
    };
    let mut done = 0usize;
    let mut last = t0;
    let count = |w: &mut Worker, report: &mut CollectReport| {
        let mut n = 0;
        while let Some((r, _)) = w.results.try_take() {
            *report
                .outcomes
                .entry(PushResult::outcome_name(r.outcome).to_string())
                .or_default() += 1;
            if r.outcome != PushResult::OUTCOME_REFUSED {
                n += 1;
            }
        }
        n
    };
    report.stopped_by = loop {
        for w in workers.iter_mut() {
            let n = count(w, &mut report);
            if n > 0 {
                (done, last) = (done + n, Instant::now());
            }
        }
        bar.set_position(done.min(a.pushes) as u64);
        if done >= a.pushes {
            break "push count".into();
        }
        if stop.load(Ordering::Relaxed) {
            break "interrupted".into();
        }
        if let Some((name, status)) = procs.dead() {
            break format!("{name} exited ({status})");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    for w in &workers {
        if let Err(e) = w.sampler.set(
            &w.node,
            "explore",
            &ParamValue::Bool(false),
            Duration::from_secs(5),
        ) {
            tracing::warn!("turning explore off in domain {}: {e:#}", w.domain);
        }
    }
    // The pushes under way finish and reach the recorders.
    let settle = Instant::now() + Duration::from_secs(3);
    while Instant::now() < settle {
        for w in workers.iter_mut() {
            let n = count(w, &mut report);
            if n > 0 {
                (done, last) = (done + n, Instant::now());
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bar.finish_and_clear();
    report.wall_s = t0.elapsed().as_secs_f64();
    report.collecting_s = (last - t0).as_secs_f64();
    report.pushes = done;
    report.pushes_per_s = done as f64 / report.collecting_s.max(1e-9);
    let rate = |k: &str| report.outcomes.get(k).copied().unwrap_or(0) as f64 / done.max(1) as f64;
    report.squeeze_rate = rate("squeezed");
    report.tilt_rate = rate("tilted");
    // Recorders first, so they take everything the others sent.
    procs.stop_matching("recorder", Duration::from_secs(20))?;
    procs.stop_all(Duration::from_secs(10))?;
    if report.stopped_by != "push count" && report.stopped_by != "interrupted" {
        return Err(Error::Process(format!(
            "collection stopped early: {} (the bags hold {} pushes)",
            report.stopped_by, done
        )));
    }
    Ok(report)
}

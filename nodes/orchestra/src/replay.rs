//! `nerfpush replay-check BAG --node mppi|action_sampler|dynamics`: a node's recorded inputs fed
//! through its library, its outputs checked against the recording. The node's command line comes
//! from the run's `launch.json` (written by `nerfpush launch`/`run`/`eval` beside the bag) or
//! after `--`, so the replay runs with the settings the node ran with.
//!
//! - mppi: the node's own `Controller` (its seed, model and settings) is driven with the recorded
//!   inputs: each episode's goal and budget (`/mppi/status`), the first pose it planned from, the
//!   recorded `/push/result` of each push and the `/surface/contour`s; every `/push/request` it
//!   makes must be the recorded one, action and planned-from pose (to 1e-9; MPPI is seeded), and
//!   where it ends an episode the node did not, that is a mismatch. Its tuning set while it ran
//!   (`/parameter_events`) is applied where the node applied it.
//! - action_sampler: every `/push/request` is grounded again on the NeRF's slices (computed in
//!   process from the model surface_server served, with the requests action_sampler sends it)
//!   and the object's recorded poses, its checks as `/parameter_events` set them; the
//!   `/push/command` (or the refusal on `/push/result`) must be the recorded one.
//! - dynamics: every `/dynamics/predict` call recorded (its service events, which rosbag2 records
//!   as `/dynamics/predict/_service_event`) is answered again by the model and must give the
//!   recorded next states.
use crate::{Error, Result};
use clap::{Args, Parser, ValueEnum};
use graph::bag::BagReader;
use mppi::Source;
use nerfpush_msgs::{
    cdr, ControllerStatus, ParameterEvent, PolygonStamped, Pose2D, PredictBatchEvent, PushCommand,
    PushRequest, PushResult, RosMessage, Time,
};
use planar::{Pose2, PushAction};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    Mppi,
    #[value(name = "action_sampler")]
    ActionSampler,
    Dynamics,
}

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The run's bag directory.
    pub bag: PathBuf,
    #[arg(long, value_enum)]
    pub node: NodeKind,
    /// The NeRF model surface_server served (action_sampler; default: from launch.json).
    #[arg(long)]
    pub nerf_model: Option<PathBuf>,
    /// One JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// The node's own arguments, instead of launch.json's.
    #[arg(last = true)]
    pub node_args: Vec<String>,
}

#[derive(Debug, Deserialize)]
struct LaunchRecord {
    nodes: Vec<LaunchedNode>,
}

#[derive(Debug, Deserialize)]
struct LaunchedNode {
    name: String,
    arguments: Vec<String>,
}

/// `launch.json` beside the bag: each node's arguments as launched.
fn launched(bag: &Path, node: &str) -> Result<Vec<String>> {
    let path = bag.join("launch.json");
    let text = std::fs::read_to_string(&path).map_err(|cause| Error::System {
        what: format!(
            "reading {} (give the node's arguments after --)",
            path.display()
        ),
        cause,
    })?;
    let rec: LaunchRecord = serde_json::from_str(&text).map_err(|cause| Error::Parse {
        what: format!("{} is not a launch record", path.display()),
        cause,
    })?;
    rec.nodes
        .into_iter()
        .find(|n| n.name == node)
        .map(|n| n.arguments)
        .ok_or_else(|| Error::Invalid(format!("{} has no node {node}", path.display())))
}

/// The node's arguments (after `--`, or launch.json's), without ROS arguments, for its parser.
fn node_argv(a: &ReplayArgs, node: &str) -> Result<Vec<String>> {
    Ok(node_args(a, node)?.0)
}

/// [`node_argv`] and the node's ROS arguments.
fn node_args(a: &ReplayArgs, node: &str) -> Result<(Vec<String>, graph::ros_args::RosArgs)> {
    let args = if a.node_args.is_empty() {
        launched(&a.bag, node)?
    } else {
        a.node_args.clone()
    };
    let (plain, ros) =
        graph::ros_args::split(std::iter::once(node.into()).chain(args.iter().map(Into::into)))
            .map_err(|cause| Error::RosArgs {
                what: format!("{node}'s arguments"),
                cause,
            })?;
    let plain = plain
        .into_iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    Ok((plain, ros))
}

/// A bag's messages of one topic and type, decoded, with their log times.
fn read<M: RosMessage + for<'de> Deserialize<'de>>(
    r: &BagReader,
    topic: &str,
) -> Result<Vec<(i64, M)>> {
    let ids: Vec<u16> = r
        .channels()
        .filter(|c| c.topic == topic && c.type_name == M::TYPE_NAME)
        .map(|c| c.id)
        .collect();
    if ids.is_empty() {
        if let Some(c) = r.channels().find(|c| c.topic == topic) {
            return Err(Error::Invalid(format!(
                "{topic} is {} in the bag, not {} (a bag recorded by an older nerfpush?)",
                c.type_name,
                M::TYPE_NAME
            )));
        }
    }
    let mut out = Vec::new();
    for m in r.messages().filter(|m| ids.contains(&m.channel_id)) {
        out.push((
            m.log_time,
            cdr::from_cdr::<M>(m.data).map_err(|cause| Error::Decode {
                what: format!("{topic} at {} ns", m.log_time),
                cause,
            })?,
        ));
    }
    Ok(out)
}

/// What a check found.
#[derive(Debug, Default, serde::Serialize)]
pub struct Report {
    pub node: String,
    pub checked: usize,
    pub mismatches: usize,
    /// The first few mismatches, in words.
    pub first: Vec<String>,
    pub max_abs_diff: f64,
}

impl Report {
    fn new(node: &str) -> Report {
        Report {
            node: node.into(),
            ..Default::default()
        }
    }

    /// One output checked: equal within `tol`, or a mismatch.
    fn compare(&mut self, what: &str, recorded: &[f64], replayed: &[f64], tol: f64) {
        let d = recorded
            .iter()
            .zip(replayed)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let d = if recorded.len() != replayed.len() || d.is_nan() {
            f64::INFINITY
        } else {
            d
        };
        self.max_abs_diff = self.max_abs_diff.max(d);
        if d > tol {
            self.mismatch(format!(
                "{what}: recorded {recorded:?}, replayed {replayed:?}"
            ));
        } else {
            self.checked += 1;
        }
    }

    fn mismatch(&mut self, why: String) {
        self.checked += 1;
        self.mismatches += 1;
        if self.first.len() < 5 {
            self.first.push(why);
        }
    }
}

fn command_vec(c: &PushCommand) -> Vec<f64> {
    vec![
        c.contact_point.x,
        c.contact_point.y,
        c.contact_point.z,
        c.contact_point_object.x,
        c.contact_point_object.y,
        c.direction,
        c.length_m,
        c.descent_offset_m,
    ]
}

/// MPPI: every request it sent, planned again in order.
pub fn check_mppi(bag: &Path, argv: Vec<String>, ros: &graph::ros_args::RosArgs) -> Result<Report> {
    let args = mppi::cli::Args::try_parse_from(&argv).map_err(|cause| Error::Cli {
        what: format!("mppi's arguments {argv:?}"),
        cause,
    })?;
    let mut resolved = args.resolve()?;
    mppi::tuning::apply_overrides(ros, "/mppi", &mut resolved.mppi, &mut resolved.episode)
        .map_err(|e| Error::Invalid(format!("mppi's ROS arguments: {e}")))?;
    let mut model: Box<dyn mppi::Model> = match resolved.local {
        Some(p) => Box::new(p),
        None => return Err(Error::Invalid("mppi ran with --remote: replay it with the model the dynamics node served, `-- --model DIR` and its other arguments".to_string())),
    };
    let r = BagReader::open(bag)?;
    // Each episode's goal and push budget, from its statuses.
    let episodes: HashMap<u64, (Pose2, u32)> = read::<ControllerStatus>(&r, "/mppi/status")?
        .into_iter()
        .filter(|(_, s)| s.episode_id > 0)
        .map(|(_, s)| (s.episode_id, (Pose2::from(&s.goal), s.max_pushes)))
        .collect();
    let requests: Vec<(i64, PushRequest)> = read::<PushRequest>(&r, "/push/request")?
        .into_iter()
        .filter(|(_, c)| c.source == "mppi")
        .collect();
    if requests.is_empty() {
        return Err(Error::Invalid(format!(
            "{} has no /push/request from mppi",
            bag.display()
        )));
    }
    // The node takes each /surface/contour as it comes (the latched one as it starts, then any
    // republished at the same height with more points): before each request, the ones recorded
    // before it.
    let contours = read::<PolygonStamped>(&r, "/surface/contour")?;
    let mut next_contour = 0;
    // The node's tuning set while it ran (`ros2 param set /mppi ...`, or `--ros-args -p` as it
    // started), applied as the node applied it: before the plans made after it.
    let tunings: Vec<(i64, mppi::tuning::Tuning)> =
        read::<ParameterEvent>(&r, "/parameter_events")?
            .into_iter()
            .filter(|(_, e)| e.node.rsplit('/').next() == Some("mppi"))
            .flat_map(|(t, e)| {
                e.changed_parameters
                    .into_iter()
                    .filter(|p| mppi::tuning::SETTABLE.contains(&p.name.as_str()))
                    .filter_map(move |p| {
                        mppi::tuning::parse(&p.name, &mppi::tuning::from_msg(&p.value))
                            .ok()
                            .map(|tuning| (t, tuning))
                    })
            })
            .collect();
    let mut next_tuning = 0;
    // How each request ended (refused by the sampler or the simulator, or carried out): the
    // controller is told, as the node was.
    let results: HashMap<u64, PushResult> = read::<PushResult>(&r, "/push/result")?
        .into_iter()
        .map(|(_, p)| (p.push_id, p))
        .collect();
    // The node's own controller, fed the recorded goals, first poses and results: what it
    // requests next must be what the node requested.
    let mut controller = mppi::Controller::new(mppi::Mppi::new(resolved.mppi), resolved.episode);
    let mut report = Report::new("mppi");
    let mut episode = None;
    let mut pending: Result<PushRequest, String> = Err(String::new());
    for (i, (t, req)) in requests.iter().enumerate() {
        while next_contour < contours.len() && contours[next_contour].0 <= *t {
            controller.mppi.set_contour(Some(
                &planar::Contour::try_from(&contours[next_contour].1.polygon)
                    .map_err(|cause| Error::Contour { cause })?,
            ));
            next_contour += 1;
        }
        while next_tuning < tunings.len() && tunings[next_tuning].0 <= *t {
            controller.retune(tunings[next_tuning].1);
            next_tuning += 1;
        }
        let what = format!("push {} (episode {})", req.push_id, req.trajectory_id);
        if episode != Some(req.trajectory_id) {
            let (goal, max_pushes) = *episodes.get(&req.trajectory_id).ok_or_else(|| {
                Error::Invalid(format!(
                    "push {}: no /mppi/status of its episode {}",
                    req.push_id, req.trajectory_id
                ))
            })?;
            let limits = mppi::EpisodeConfig {
                max_pushes,
                position_tolerance_m: 0.0,
                angle_tolerance_rad: 0.0,
                ..Default::default()
            };
            let stamp = Time::default();
            let started = controller.start(goal, limits, Source::Topic, model.as_mut(), stamp);
            // The episode's first push is planned from the first pose heard after the goal (a
            // refused goal ends the episode at once).
            pending = match request_in(started) {
                Ok(r) => Ok(r),
                Err(ended) if !ended.is_empty() => Err(ended),
                Err(_) => {
                    let heard = Pose2::from(&req.object_pose);
                    request_in(controller.on_pose(heard, model.as_mut(), Time::default()))
                }
            };
            episode = Some(req.trajectory_id);
        }
        let mine = match std::mem::replace(&mut pending, Err(String::new())) {
            Ok(mine) => mine,
            Err(why) => {
                report.mismatch(format!("{what}: the replayed controller sent none ({why})"));
                continue;
            }
        };
        report.compare(&what, &request_vec(req), &request_vec(&mine), 1e-9);
        let Some(result) = results.get(&req.push_id) else {
            if i + 1 == requests.len() {
                break;
            }
            return Err(Error::Invalid(format!(
                "push {}: the recording has no /push/result for it",
                req.push_id
            )));
        };
        // Answered under the replayed controller's own push id.
        let result = PushResult {
            push_id: mine.push_id,
            ..result.clone()
        };
        pending = request_in(controller.on_result(&result, model.as_mut(), Time::default()));
    }
    Ok(report)
}

/// The request among a controller's outputs, or why there is none (an episode's end, in its
/// status's words; empty when it waits).
fn request_in(outputs: Vec<mppi::Output>) -> Result<PushRequest, String> {
    let mut ended = String::new();
    for o in outputs {
        match o {
            mppi::Output::Request(r) => return Ok(r),
            mppi::Output::Finished(_, r) => {
                ended = format!(
                    "its episode ended {}: {}",
                    ControllerStatus::state_name(r.state),
                    r.reason
                )
            }
            _ => {}
        }
    }
    Err(ended)
}

/// What a request asks for: the action and the pose it was planned from.
fn request_vec(r: &PushRequest) -> Vec<f64> {
    let a = PushAction::from(&r.action);
    vec![
        a.phi,
        a.theta,
        a.length_fraction,
        r.object_pose.x,
        r.object_pose.y,
        r.object_pose.theta,
    ]
}

/// action_sampler: every request grounded again on the NeRF's slices.
pub fn check_action_sampler(bag: &Path, argv: Vec<String>, nerf_model: &Path) -> Result<Report> {
    use action_sampler::{Output, Sampler};
    let args = action_sampler::cli::Args::try_parse_from(&argv).map_err(|cause| Error::Cli {
        what: format!("action_sampler's arguments {argv:?}"),
        cause,
    })?;
    if args.explore {
        return Err(Error::Invalid(
            "action_sampler explored (random pushes of its own): only requests are replayed"
                .to_string(),
        ));
    }
    let (nerf, _) = nerf::Nerf::load(nerf_model, &candle_core::Device::Cpu).map_err(|cause| {
        Error::NerfModel {
            path: nerf_model.to_path_buf(),
            cause: Box::new(cause),
        }
    })?;
    let (contour, overhang) = action_sampler::cli::fetch_surface(
        |req| Ok(surface_server::node::answer(&nerf, &req, Time::default())),
        &args,
    )?;
    let mut cfg = args.sampler_config();
    cfg.tip = args.tip_veto()?;
    let mut sampler = Sampler::new(cfg);
    sampler.set_surface(contour, Some(overhang));
    let r = BagReader::open(bag)?;
    let poses = read::<Pose2D>(&r, "/object/pose2d")?;
    let requests = read::<PushRequest>(&r, "/push/request")?;
    let commands: HashMap<u64, PushCommand> = read::<PushCommand>(&r, "/push/command")?
        .into_iter()
        .map(|(_, c)| (c.push_id, c))
        .collect();
    let refusals: HashMap<u64, PushResult> = read::<PushResult>(&r, "/push/result")?
        .into_iter()
        .map(|(_, p)| p)
        .filter(|p| p.outcome == PushResult::OUTCOME_REFUSED)
        .map(|p| (p.push_id, p))
        .collect();
    if requests.is_empty() {
        return Err(Error::Invalid(format!(
            "{} has no /push/request",
            bag.display()
        )));
    }
    // Its checks set while it ran (`ros2 param set /action_sampler ...`), applied where it did.
    let checks: Vec<(i64, nerfpush_msgs::Parameter)> =
        read::<ParameterEvent>(&r, "/parameter_events")?
            .into_iter()
            .filter(|(_, e)| e.node.rsplit('/').next() == Some("action_sampler"))
            .flat_map(|(t, e)| e.changed_parameters.into_iter().map(move |p| (t, p)))
            .collect();
    let mut next_check = 0;
    let mut report = Report::new("action_sampler");
    let mut next_pose = 0;
    for (t, req) in &requests {
        // The poses the node had heard by the time the request came.
        while next_pose < poses.len() && poses[next_pose].0 <= *t {
            sampler.set_pose(Pose2::from(&poses[next_pose].1));
            next_pose += 1;
        }
        while next_check < checks.len() && checks[next_check].0 <= *t {
            let p = &checks[next_check].1;
            let c = sampler.config().clone();
            match p.name.as_str() {
                "squeeze_check" => sampler.set_squeeze_check(p.value.bool_value, args.max_approach),
                "stale_position_m" => sampler.set_stale(p.value.double_value, c.stale_angle_rad),
                "stale_angle_rad" => sampler.set_stale(c.stale_position_m, p.value.double_value),
                "tip_limit" => sampler.set_tip_limit(p.value.double_value),
                _ => {}
            }
            next_check += 1;
        }
        let what = format!("push {}", req.push_id);
        match (
            sampler.on_request(req, Time::default()),
            commands.get(&req.push_id),
            refusals.get(&req.push_id),
        ) {
            (Output::Command(c), Some(rec), _) => {
                report.compare(&what, &command_vec(rec), &command_vec(&c), 1e-9)
            }
            (Output::Refusal(p), None, Some(rec)) => {
                if p.reason != rec.reason {
                    report.mismatch(format!(
                        "{what}: refused as recorded, but \"{}\" instead of \"{}\"",
                        p.reason, rec.reason
                    ));
                } else {
                    report.checked += 1;
                }
            }
            (Output::Command(_), None, Some(rec)) => report.mismatch(format!(
                "{what}: grounded now, refused in the recording ({})",
                rec.reason
            )),
            (Output::Refusal(p), Some(_), _) => report.mismatch(format!(
                "{what}: refused now ({}), grounded in the recording",
                p.reason
            )),
            (_, None, None) => report.mismatch(format!(
                "{what}: the recording has neither its command nor its refusal"
            )),
            (other, ..) => report.mismatch(format!("{what}: replayed as {other:?}")),
        }
    }
    Ok(report)
}

/// dynamics: every recorded `/dynamics/predict` call answered again.
pub fn check_dynamics(bag: &Path, argv: Vec<String>) -> Result<Report> {
    let args = dynamics::node::Args::try_parse_from(&argv).map_err(|cause| Error::Cli {
        what: format!("dynamics' arguments {argv:?}"),
        cause,
    })?;
    let mut models = dynamics::node::Models::load(&args.models)?;
    let r = BagReader::open(bag)?;
    let events = read::<PredictBatchEvent>(&r, "/dynamics/predict/_service_event")?;
    let mut requests = HashMap::new();
    let mut report = Report::new("dynamics");
    for (_, e) in events {
        let key = (e.info.client_gid, e.info.sequence_number);
        if let Some(req) = e.request.into_iter().next() {
            requests.insert(key, req);
        }
        if let Some(resp) = e.response.into_iter().next() {
            let Some(req) = requests.remove(&key) else {
                report.mismatch(format!("call {}: a response without its request", key.1));
                continue;
            };
            let again = models.answer(&req);
            let flat = |s: &[Pose2D]| {
                s.iter()
                    .flat_map(|p| [p.x, p.y, p.theta])
                    .collect::<Vec<f64>>()
            };
            if again.success != resp.success {
                report.mismatch(format!(
                    "call {}: success {} now, {} recorded ({})",
                    key.1, again.success, resp.success, resp.message
                ));
                continue;
            }
            report.compare(
                &format!("call {} ({} states)", key.1, req.states.len()),
                &flat(&resp.next_states),
                &flat(&again.next_states),
                1e-9,
            );
        }
    }
    if report.checked == 0 {
        return Err(Error::Invalid(format!("{} has no recorded /dynamics/predict calls (mppi rolled out in process; run it with --remote to go through the dynamics node)", bag.display())));
    }
    Ok(report)
}

/// The check `a` asks for, on its bag.
pub fn check(a: &ReplayArgs) -> Result<Report> {
    Ok(match a.node {
        NodeKind::Mppi => {
            let (argv, ros) = node_args(a, "mppi")?;
            check_mppi(&a.bag, argv, &ros)?
        }
        NodeKind::ActionSampler => {
            let nerf = match &a.nerf_model {
                Some(m) => m.clone(),
                None => {
                    let argv = launched(&a.bag, "surface_server")?;
                    let i = argv.iter().position(|x| x == "--model").ok_or_else(|| {
                        Error::Invalid(
                            "surface_server's launch arguments have no --model: give --nerf-model"
                                .to_string(),
                        )
                    })?;
                    PathBuf::from(argv.get(i + 1).ok_or_else(|| {
                        Error::Invalid("surface_server's --model has no value".to_string())
                    })?)
                }
            };
            check_action_sampler(&a.bag, node_argv(a, "action_sampler")?, &nerf)?
        }
        NodeKind::Dynamics => check_dynamics(&a.bag, node_argv(a, "dynamics")?)?,
    })
}

//! The action_sampler node's logic, without DDS: requests in, commands or refusals out; in explore
//! mode, one random push per result, trajectory after trajectory.
use crate::descent::Overhang;
use crate::explore::{Explorer, Step};
use crate::plan::{command, plan, PlanParams};
use nerfpush_msgs::{Header, PushCommand, PushRequest, PushResult, Time};
use planar::{Contour, Pose2, PushAction};
use std::collections::VecDeque;

pub const SOURCE: &str = "action_sampler";

#[derive(Debug, Clone, PartialEq)]
pub struct SamplerConfig {
    pub plan: PlanParams,
    /// Draw random actions, one per result, in trajectories of this length.
    pub explore: bool,
    pub seed: u64,
    pub trajectory_length: u32,
    pub first_push_id: u64,
    /// A request planned from a pose farther than this from the object's last known pose is
    /// refused as stale (m, rad).
    pub stale_position_m: f64,
    pub stale_angle_rad: f64,
    /// Refuse pushes a tip head gives this probability or more of tipping the object.
    pub tip: Option<TipVeto>,
}

/// A tip head ([`dynamics::TipHead`], learned from earlier pushes) and the probability from
/// which its pushes are refused.
#[derive(Debug, Clone, PartialEq)]
pub struct TipVeto {
    pub head: dynamics::TipHead,
    pub limit: f64,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            plan: PlanParams::default(),
            explore: false,
            seed: 1,
            trajectory_length: 10,
            first_push_id: 1,
            stale_position_m: 0.02,
            stale_angle_rad: 0.1,
            tip: None,
        }
    }
}

/// What the node sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// On `/push/command`.
    Command(PushCommand),
    /// A refusal, on `/push/result`.
    Refusal(PushResult),
    /// Put the object at `pose` (panda_sim's `object_reset_pose`), then call
    /// [`Sampler::reset_done`].
    Reset { pose: Pose2, trajectory_id: u64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Waiting {
    Nothing,
    Result(u64),
    Reset,
}

pub struct Sampler {
    cfg: SamplerConfig,
    contour: Option<Contour>,
    overhang: Option<Overhang>,
    pose: Option<Pose2>,
    explorer: Option<Explorer>,
    waiting: Waiting,
    /// Push ids this node refused itself: their echo on /push/result is not a result to wait for.
    refused: VecDeque<u64>,
}

/// A refusal of `cmd`, planned from `pose`, with the reason.
pub fn refusal(cmd: PushCommand, pose: &Pose2, reason: String, stamp: Time) -> PushResult {
    PushResult {
        header: Header::new(stamp, "world"),
        push_id: cmd.push_id,
        command: cmd,
        pose_before: (*pose).into(),
        pose_after: (*pose).into(),
        outcome: PushResult::OUTCOME_REFUSED,
        reason,
        ..Default::default()
    }
}

impl Sampler {
    pub fn new(cfg: SamplerConfig) -> Sampler {
        let explorer = cfg
            .explore
            .then(|| Explorer::new(cfg.seed, cfg.trajectory_length, cfg.first_push_id));
        Sampler {
            cfg,
            contour: None,
            overhang: None,
            pose: None,
            explorer,
            waiting: Waiting::Nothing,
            refused: VecDeque::new(),
        }
    }

    pub fn config(&self) -> &SamplerConfig {
        &self.cfg
    }

    /// The object's contour at push height and its slices above (object frame).
    pub fn set_surface(&mut self, contour: Contour, overhang: Option<Overhang>) {
        self.contour = Some(contour);
        self.overhang = overhang;
    }

    pub fn has_surface(&self) -> bool {
        self.contour.is_some()
    }

    pub fn set_pose(&mut self, pose: Pose2) {
        if pose.is_finite() {
            self.pose = Some(pose);
        }
    }

    pub fn exploring(&self) -> bool {
        self.explorer.is_some()
    }

    /// Switches explore mode on or off (on: a new explorer from the seed).
    pub fn set_explore(&mut self, on: bool) {
        if on && self.explorer.is_none() {
            self.explorer = Some(Explorer::new(
                self.cfg.seed,
                self.cfg.trajectory_length,
                self.cfg.first_push_id,
            ));
        } else if !on {
            self.explorer = None;
        }
        self.cfg.explore = on;
    }

    /// Turns the finger's descent check against the NeRF on (with `max_approach_m`) or off, for
    /// the next request.
    pub fn set_squeeze_check(&mut self, on: bool, max_approach_m: f64) {
        self.cfg.plan.check = crate::descent::DescentCheck::when(on, max_approach_m);
    }

    /// How far a request's planned-from pose may be from the object's last known pose before
    /// it is refused as stale (m, rad), for the next request.
    pub fn set_stale(&mut self, position_m: f64, angle_rad: f64) {
        self.cfg.stale_position_m = position_m;
        self.cfg.stale_angle_rad = angle_rad;
    }

    /// The tip veto's limit from the next push on (the `tip_limit` parameter); nothing without
    /// a tip head.
    pub fn set_tip_limit(&mut self, limit: f64) {
        if let Some(t) = &mut self.cfg.tip {
            t.limit = limit;
        }
    }

    fn refuse(&mut self, cmd: PushCommand, pose: &Pose2, reason: String, stamp: Time) -> Output {
        self.refused.push_back(cmd.push_id);
        while self.refused.len() > 64 {
            self.refused.pop_front();
        }
        Output::Refusal(refusal(cmd, pose, reason, stamp))
    }

    fn plan_command(
        &mut self,
        push_id: u64,
        source: &str,
        trajectory_id: u64,
        action: &PushAction,
        pose: &Pose2,
        stamp: Time,
    ) -> Output {
        let unplanned = PushCommand {
            push_id,
            source: source.to_string(),
            action: (*action).into(),
            object_pose: (*pose).into(),
            trajectory_id,
            ..Default::default()
        };
        let Some(contour) = &self.contour else {
            return self.refuse(
                unplanned,
                pose,
                "no contour from surface_server yet".into(),
                stamp,
            );
        };
        if let Some(t) = &self.cfg.tip {
            let p = t.head.probabilities(std::slice::from_ref(action))[0] as f64;
            if p >= t.limit {
                let reason = format!(
                    "the push would tip the object: its tip head gives {p:.2}, not under tip_limit {:.2}",
                    t.limit
                );
                return self.refuse(unplanned, pose, reason, stamp);
            }
        }
        match plan(
            action,
            pose,
            contour,
            self.overhang.as_ref(),
            &self.cfg.plan,
        ) {
            Ok(planned) => Output::Command(command(
                push_id,
                source,
                trajectory_id,
                action,
                pose,
                &planned,
                stamp,
            )),
            Err(reason) => self.refuse(unplanned, pose, reason, stamp),
        }
    }

    /// A `/push/request`: its action and planned-from pose, grounded into a command or refused.
    pub fn on_request(&mut self, req: &PushRequest, stamp: Time) -> Output {
        let pose = Pose2::from(&req.object_pose);
        let action = PushAction::from(&req.action);
        if self.explorer.is_some() {
            return self.refuse(req.ungrounded(), &pose, "action_sampler is exploring (parameter explore is true); requests wait until it is off".into(), stamp);
        }
        if let Some(now) = self.pose {
            if now.distance(&pose) > self.cfg.stale_position_m
                || now.angle_distance(&pose) > self.cfg.stale_angle_rad
            {
                let reason = format!("the request was planned from ({:.3}, {:.3}, {:.3}) but the object is at ({:.3}, {:.3}, {:.3}): stale", pose.x, pose.y, pose.theta, now.x, now.y, now.theta);
                // The refusal reports where the object is: the requester plans its next push
                // from there.
                return self.refuse(req.ungrounded(), &now, reason, stamp);
            }
        }
        let source = if req.source.is_empty() {
            SOURCE
        } else {
            req.source.as_str()
        };
        let source = source.to_string();
        self.plan_command(
            req.push_id,
            &source,
            req.trajectory_id,
            &action,
            &pose,
            stamp,
        )
    }

    /// A `/push/result`. In explore mode the result of the push waited for moves on to the next
    /// step.
    pub fn on_result(&mut self, r: &PushResult, stamp: Time) -> Vec<Output> {
        if let Some(k) = self.refused.iter().position(|id| *id == r.push_id) {
            // Our own refusal, heard back.
            self.refused.remove(k);
            return Vec::new();
        }
        if r.outcome != PushResult::OUTCOME_REFUSED {
            self.set_pose(Pose2::from(&r.pose_after));
        }
        if self.waiting != Waiting::Result(r.push_id) {
            return Vec::new();
        }
        self.waiting = Waiting::Nothing;
        if let Some(e) = &mut self.explorer {
            match r.outcome {
                PushResult::OUTCOME_REFUSED => {}
                // Off the table: the next step puts it back.
                PushResult::OUTCOME_OFF_TABLE => {
                    e.pushed();
                    self.pose = Some(Pose2::new(f64::MAX, f64::MAX, 0.0));
                }
                _ => e.pushed(),
            }
        }
        self.tick(stamp)
    }

    /// The object was put where [`Output::Reset`] asked.
    pub fn reset_done(&mut self, pose: Pose2, stamp: Time) -> Vec<Output> {
        self.pose = Some(pose);
        if self.waiting == Waiting::Reset {
            self.waiting = Waiting::Nothing;
        }
        self.tick(stamp)
    }

    /// In explore mode, the next step once nothing is outstanding and the surface and pose are
    /// known. Refusals of its own are followed by the next step at once.
    pub fn tick(&mut self, stamp: Time) -> Vec<Output> {
        let mut out = Vec::new();
        for _ in 0..100 {
            let (Some(pose), true, Waiting::Nothing) =
                (self.pose, self.contour.is_some(), self.waiting)
            else {
                break;
            };
            let Some(e) = &mut self.explorer else { break };
            match e.next(&pose) {
                Step::Reset {
                    pose,
                    trajectory_id,
                } => {
                    self.waiting = Waiting::Reset;
                    out.push(Output::Reset {
                        pose,
                        trajectory_id,
                    });
                    break;
                }
                Step::Push {
                    push_id,
                    trajectory_id,
                    action,
                } => {
                    let o = self.plan_command(
                        push_id,
                        SOURCE,
                        trajectory_id,
                        &action,
                        &pose,
                        stamp.clone(),
                    );
                    let sent = matches!(o, Output::Command(_));
                    out.push(o);
                    if sent {
                        self.waiting = Waiting::Result(push_id);
                        break;
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descent::{slice_heights, Slice};

    fn square(h: f64) -> Contour {
        let n = 16;
        let mut p = Vec::new();
        for side in 0..4 {
            for k in 0..n {
                let t = -h + 2.0 * h * k as f64 / n as f64;
                p.push(match side {
                    0 => [t, -h],
                    1 => [h, t],
                    2 => [-t, h],
                    _ => [-h, -t],
                });
            }
        }
        Contour::new(p).unwrap()
    }

    fn cube_sampler(cfg: SamplerConfig) -> Sampler {
        let mut s = Sampler::new(cfg);
        let slices = slice_heights(0.05, &planar::PANDA_HAND, 0.005, 0.1)
            .into_iter()
            .map(|z| Slice {
                z_m: z,
                loops: vec![square(0.05)],
            })
            .collect();
        s.set_surface(
            square(0.05),
            Some(Overhang {
                push_z_m: 0.05,
                slices,
                body: None,
            }),
        );
        s.set_pose(Pose2::new(0.5, 0.0, 0.0));
        s
    }

    fn request(id: u64, action: PushAction, pose: Pose2) -> PushRequest {
        PushRequest {
            push_id: id,
            source: "mppi".into(),
            action: action.into(),
            object_pose: pose.into(),
            ..Default::default()
        }
    }

    #[test]
    fn a_request_is_grounded_on_the_contour_at_its_pose() {
        let mut s = cube_sampler(SamplerConfig::default());
        let Output::Command(c) = s.on_request(
            &request(
                7,
                PushAction::new(std::f64::consts::PI, 0.0, 0.5),
                Pose2::new(0.5, 0.0, 0.0),
            ),
            Time::default(),
        ) else {
            panic!()
        };
        assert_eq!((c.push_id, c.source.as_str()), (7, "mppi"));
        assert!(
            (c.contact_point.x - 0.45).abs() < 1e-9 && c.contact_point.y.abs() < 1e-9,
            "{c:?}"
        );
        assert!(c.direction.abs() < 1e-9 && (c.length_m - 0.05).abs() < 1e-12);
        // At half height the palm's lowest 13 mm reach the cube: it comes down their reach
        // (19.8 mm, not the palm's full 31.7) and the standoff behind the contact.
        assert!(
            (c.descent_offset_m - (0.0198 + planar::PANDA_HAND.standoff_m)).abs() < 1e-12,
            "{}",
            c.descent_offset_m
        );
        assert_eq!(c.contact_point.z, 0.05);
    }

    #[test]
    fn bad_and_stale_requests_are_refused_with_the_reason() {
        let mut s = cube_sampler(SamplerConfig::default());
        let Output::Refusal(r) = s.on_request(
            &request(8, PushAction::new(0.0, 3.0, 0.5), Pose2::new(0.5, 0.0, 0.0)),
            Time::default(),
        ) else {
            panic!()
        };
        assert_eq!((r.push_id, r.outcome), (8, PushResult::OUTCOME_REFUSED));
        assert!(r.reason.contains("theta"), "{}", r.reason);
        let Output::Refusal(r) = s.on_request(
            &request(9, PushAction::new(0.0, 0.0, 0.5), Pose2::new(0.6, 0.0, 0.0)),
            Time::default(),
        ) else {
            panic!()
        };
        assert!(r.reason.contains("stale"), "{}", r.reason);
        assert_eq!(
            Pose2::from(&r.pose_after),
            Pose2::new(0.5, 0.0, 0.0),
            "a stale request's refusal reports where the object is"
        );
        // The echo of a refusal is no result.
        assert!(s.on_result(&r, Time::default()).is_empty());
        // With the tolerance set wider (the stale_position_m parameter), the same request is
        // grounded from the pose it was planned from.
        s.set_stale(0.2, 0.1);
        let out = s.on_request(
            &request(
                11,
                PushAction::new(0.0, 0.0, 0.5),
                Pose2::new(0.6, 0.0, 0.0),
            ),
            Time::default(),
        );
        assert!(matches!(out, Output::Command(_)), "{out:?}");
        let mut empty = Sampler::new(SamplerConfig::default());
        let Output::Refusal(r) = empty.on_request(
            &request(
                10,
                PushAction::new(0.0, 0.0, 0.5),
                Pose2::new(0.5, 0.0, 0.0),
            ),
            Time::default(),
        ) else {
            panic!()
        };
        assert!(r.reason.contains("no contour"), "{}", r.reason);
    }

    #[test]
    fn a_push_the_tip_head_expects_to_tip_is_refused_with_the_reason() {
        // A head trained on pushes that tipped when they went along the object's +x.
        let ts: Vec<dynamics::data::Transition> = (0..1500)
            .map(|k| {
                let u = [(k % 37) as f64 / 37.0, (k % 11) as f64 / 11.0, 0.5];
                let a = PushAction::from_unit(u);
                dynamics::data::Transition {
                    trajectory: (0, k as u64 / 10),
                    push_id: k as u64,
                    before: Pose2::IDENTITY,
                    action: a,
                    after: Pose2::IDENTITY,
                    tipped: (a.phi + std::f64::consts::PI + a.theta).cos() > 0.7,
                }
            })
            .collect();
        let cfg = dynamics::TrainConfig {
            epochs: 80,
            learning_rate: 1e-2,
            ..dynamics::TrainConfig::default()
        };
        let stop = std::sync::atomic::AtomicBool::new(false);
        let (head, _) = dynamics::tip::train_tip(&ts, &[], &cfg, &stop).unwrap();
        let mut s = cube_sampler(SamplerConfig {
            tip: Some(TipVeto { head, limit: 0.5 }),
            ..SamplerConfig::default()
        });
        let at = Pose2::new(0.5, 0.0, 0.0);
        // From the -x face straight along +x: refused. From the +x face along -x: grounded.
        let Output::Refusal(r) = s.on_request(
            &request(3, PushAction::new(std::f64::consts::PI, 0.0, 0.5), at),
            Time::default(),
        ) else {
            panic!("a tipping push was grounded")
        };
        assert!(
            r.reason.contains("would tip") && r.reason.contains("tip_limit 0.50"),
            "{}",
            r.reason
        );
        let out = s.on_request(
            &request(4, PushAction::new(0.0, 0.0, 0.5), at),
            Time::default(),
        );
        assert!(matches!(out, Output::Command(_)), "{out:?}");
        // With the limit at 1 nothing is refused.
        s.set_tip_limit(1.0);
        let out = s.on_request(
            &request(5, PushAction::new(std::f64::consts::PI, 0.0, 0.5), at),
            Time::default(),
        );
        assert!(matches!(out, Output::Command(_)), "{out:?}");
    }

    #[test]
    fn explore_mode_resets_then_pushes_once_per_result() {
        let mut s = cube_sampler(SamplerConfig {
            explore: true,
            trajectory_length: 3,
            ..SamplerConfig::default()
        });
        let out = s.tick(Time::default());
        let [Output::Reset {
            pose,
            trajectory_id: 1,
        }] = out.as_slice()
        else {
            panic!("{out:?}")
        };
        let out = s.reset_done(*pose, Time::default());
        let Some(Output::Command(c)) = out.last() else {
            panic!("{out:?}")
        };
        assert_eq!(c.trajectory_id, 1);
        assert!(s.tick(Time::default()).is_empty(), "one push at a time");
        let result = PushResult {
            push_id: c.push_id,
            command: c.clone(),
            pose_before: c.object_pose.clone(),
            pose_after: c.object_pose.clone(),
            ..Default::default()
        };
        let out = s.on_result(&result, Time::default());
        assert!(
            matches!(out.last(), Some(Output::Command(n)) if n.push_id == c.push_id + 1 || n.push_id > c.push_id),
            "{out:?}"
        );
        // Requests wait while it explores.
        let Output::Refusal(r) = s.on_request(
            &request(99, PushAction::new(0.0, 0.0, 0.5), *pose),
            Time::default(),
        ) else {
            panic!()
        };
        assert!(r.reason.contains("exploring"), "{}", r.reason);
    }
}

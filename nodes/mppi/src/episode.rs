//! An episode: one goal pursued push by push. A goal that is not finite, off the table or outside
//! the workspace is refused with the reason; a running one plans a push from the object's pose,
//! sends it as a request, waits for its result, and ends when the object is within tolerance
//! (succeeded), when the push budget is spent (failed), or when it is canceled or replaced.
use crate::controller::{Model, Mppi};
use nerfpush_msgs::{
    ControllerStatus, Header, PushRequest, PushResult, PushToGoalFeedback, PushToGoalResult, Time,
};
use planar::{Pose2, PushAction};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeConfig {
    pub max_pushes: u32,
    pub position_tolerance_m: f64,
    pub angle_tolerance_rad: f64,
    /// Refused pushes in a row before the episode fails.
    pub max_refusals: u32,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            max_pushes: 30,
            position_tolerance_m: 0.02,
            angle_tolerance_rad: 0.1,
            max_refusals: 10,
        }
    }
}

impl EpisodeConfig {
    /// Whether an episode at `pose` after `pushes` pushes and `refusals` refusals in a row ends
    /// here: SUCCEEDED within the tolerances, FAILED at the push budget or the refusal limit, with
    /// the reason; `None` while it goes on. The controller and the oracle planner both end their
    /// episodes by it.
    pub fn verdict(
        &self,
        pose: &Pose2,
        goal: &Pose2,
        pushes: u32,
        refusals: u32,
    ) -> Option<(u8, String)> {
        if pose.distance(goal) <= self.position_tolerance_m
            && pose.angle_distance(goal) <= self.angle_tolerance_rad
        {
            let reason = format!(
                "within {} m and {} rad after {pushes} pushes",
                self.position_tolerance_m, self.angle_tolerance_rad
            );
            return Some((ControllerStatus::SUCCEEDED, reason));
        }
        if pushes >= self.max_pushes {
            let reason = format!(
                "not within tolerance after {pushes} pushes ({:.3} m, {:.3} rad away)",
                pose.distance(goal),
                pose.angle_distance(goal)
            );
            return Some((ControllerStatus::FAILED, reason));
        }
        if refusals >= self.max_refusals {
            return Some((
                ControllerStatus::FAILED,
                format!("{refusals} pushes in a row were refused"),
            ));
        }
        None
    }
}

/// Where a goal came from: `/goal_pose`, or the action (its goal id's bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Topic,
    Action([u8; 16]),
}

/// What the controller sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// On `/push/request`.
    Request(PushRequest),
    /// On `/mppi/status`.
    Status(ControllerStatus),
    /// The action's feedback.
    Feedback(Source, PushToGoalFeedback),
    /// The episode of `source` ended.
    Finished(Source, PushToGoalResult),
}

#[derive(Debug, Clone)]
struct Episode {
    id: u64,
    source: Source,
    goal: Pose2,
    cfg: EpisodeConfig,
    pushes_used: u32,
    refusals: u32,
    waiting: Option<u64>,
    pose: Option<Pose2>,
}

/// Refuses a goal that is not where an object can rest ([`planar::check_placement`]).
pub fn check_goal(goal: &Pose2) -> Result<(), String> {
    planar::check_placement(goal).map_err(|e| format!("the goal {e}"))
}

pub struct Controller {
    pub mppi: Mppi,
    defaults: EpisodeConfig,
    episode: Option<Episode>,
    episodes: u64,
    next_push_id: u64,
    /// The last ended episode's status, kept for `/mppi/status`.
    last: Option<ControllerStatus>,
    pose: Option<Pose2>,
}

impl Controller {
    pub fn new(mppi: Mppi, defaults: EpisodeConfig) -> Controller {
        Controller {
            mppi,
            defaults,
            episode: None,
            episodes: 0,
            next_push_id: 1,
            last: None,
            pose: None,
        }
    }

    pub fn running(&self) -> bool {
        self.episode.is_some()
    }

    /// The episode settings a goal without its own limits gets.
    pub fn defaults(&self) -> &EpisodeConfig {
        &self.defaults
    }

    /// A setting changed while the node runs ([`crate::tuning`]): MPPI's from its next update,
    /// the episode's from the next episode (a running one keeps the limits it started with).
    pub fn retune(&mut self, t: crate::tuning::Tuning) {
        let mut cfg = self.mppi.config().clone();
        t.apply(&mut cfg, &mut self.defaults);
        self.mppi.reconfigure(cfg);
    }

    fn status_of(&self, e: &Episode, state: u8, reason: &str, stamp: Time) -> ControllerStatus {
        let pose = e.pose.or(self.pose).unwrap_or_default();
        ControllerStatus {
            header: Header::new(stamp, "world"),
            episode_id: e.id,
            goal: e.goal.into(),
            pose: pose.into(),
            position_error_m: pose.distance(&e.goal),
            angle_error_rad: planar::wrap_angle(pose.theta - e.goal.theta),
            pushes_used: e.pushes_used,
            max_pushes: e.cfg.max_pushes,
            state,
            reason: reason.to_string(),
        }
    }

    /// The current status (IDLE before any goal).
    pub fn status(&self, stamp: Time) -> ControllerStatus {
        match (&self.episode, &self.last) {
            (Some(e), _) => self.status_of(e, ControllerStatus::RUNNING, "", stamp),
            (None, Some(s)) => ControllerStatus {
                header: Header::new(stamp, "world"),
                ..s.clone()
            },
            (None, None) => ControllerStatus {
                header: Header::new(stamp, "world"),
                state: ControllerStatus::IDLE,
                ..Default::default()
            },
        }
    }

    fn finish(&mut self, state: u8, reason: String, stamp: Time) -> Vec<Output> {
        let Some(e) = self.episode.take() else {
            return Vec::new();
        };
        let s = self.status_of(&e, state, &reason, stamp);
        self.last = Some(s.clone());
        let result = PushToGoalResult {
            state,
            reason,
            final_pose: s.pose.clone(),
            position_error_m: s.position_error_m,
            angle_error_rad: s.angle_error_rad,
            pushes_used: s.pushes_used,
        };
        vec![Output::Status(s), Output::Finished(e.source, result)]
    }

    /// A new goal: the running episode (if any) ends as replaced; the new one starts, or is
    /// refused with the reason. Zero limits take the defaults.
    pub fn start(
        &mut self,
        goal: Pose2,
        limits: EpisodeConfig,
        source: Source,
        model: &mut dyn Model,
        stamp: Time,
    ) -> Vec<Output> {
        let mut out = self.finish(
            ControllerStatus::CANCELED,
            "replaced by a new goal".into(),
            stamp.clone(),
        );
        self.episodes += 1;
        let d = &self.defaults;
        let cfg = EpisodeConfig {
            max_pushes: if limits.max_pushes > 0 {
                limits.max_pushes
            } else {
                d.max_pushes
            },
            position_tolerance_m: if limits.position_tolerance_m > 0.0 {
                limits.position_tolerance_m
            } else {
                d.position_tolerance_m
            },
            angle_tolerance_rad: if limits.angle_tolerance_rad > 0.0 {
                limits.angle_tolerance_rad
            } else {
                d.angle_tolerance_rad
            },
            max_refusals: d.max_refusals,
        };
        // The first push is planned from the first pose heard after the goal, not from one heard
        // before it: a goal sent right after a reset starts from where the reset put the object,
        // however late the pose before it was taken.
        let e = Episode {
            id: self.episodes,
            source,
            goal,
            cfg: cfg.clone(),
            pushes_used: 0,
            refusals: 0,
            waiting: None,
            pose: None,
        };
        let bad_limits =
            !(cfg.position_tolerance_m.is_finite() && cfg.angle_tolerance_rad.is_finite());
        let check = if bad_limits {
            Err("the tolerances are not finite".to_string())
        } else {
            check_goal(&goal)
        };
        if let Err(reason) = check {
            self.episode = Some(e);
            out.extend(self.finish(ControllerStatus::REFUSED, reason, stamp));
            return out;
        }
        self.mppi.reset(&goal);
        self.episode = Some(e);
        out.push(Output::Status(self.status(stamp.clone())));
        out.extend(self.next(model, stamp));
        out
    }

    /// Cancels the running episode of `source`.
    pub fn cancel(&mut self, source: Source, stamp: Time) -> Vec<Output> {
        if self.episode.as_ref().is_some_and(|e| e.source == source) {
            return self.finish(ControllerStatus::CANCELED, "canceled".into(), stamp);
        }
        Vec::new()
    }

    /// The object's pose from `/object/pose2d`: a running episode that waits for none starts
    /// planning from it.
    pub fn on_pose(&mut self, pose: Pose2, model: &mut dyn Model, stamp: Time) -> Vec<Output> {
        if !pose.is_finite() {
            return Vec::new();
        }
        self.pose = Some(pose);
        match &mut self.episode {
            Some(e) if e.waiting.is_none() && e.pose.is_none() => {
                e.pose = Some(pose);
                self.next(model, stamp)
            }
            _ => Vec::new(),
        }
    }

    /// A `/push/result`: the one waited for moves the episode on.
    pub fn on_result(&mut self, r: &PushResult, model: &mut dyn Model, stamp: Time) -> Vec<Output> {
        let Some(e) = &mut self.episode else {
            return Vec::new();
        };
        if e.waiting != Some(r.push_id) {
            return Vec::new();
        }
        e.waiting = None;
        if r.outcome == PushResult::OUTCOME_REFUSED {
            e.refusals += 1;
            tracing::info!("push {} refused: {}", r.push_id, r.reason);
            // Nothing moved; the next push is planned from the pose the refusal reports (where
            // panda_sim's settled world has the object, or where action_sampler last knew it),
            // unlike the refused one. Not from the newest pose heard: whether a periodic
            // /object/pose2d came between the last result and this one is timing, and its pose
            // may differ from the result's in the last bits, which sent the plans apart (seed
            // 2026, clamp trials 34, 38 and 39 differed between two runs, each first after a
            // refusal).
            let p = Pose2::from(&r.pose_after);
            e.pose = if p.is_finite() { Some(p) } else { self.pose };
            self.mppi.refused(PushAction::from(&r.command.action));
        } else {
            self.mppi.moved();
            e.refusals = 0;
            e.pushes_used += 1;
            let p = Pose2::from(&r.pose_after);
            e.pose = Some(p);
            self.pose = Some(p);
        }
        if r.outcome == PushResult::OUTCOME_OFF_TABLE {
            return self.finish(
                ControllerStatus::FAILED,
                "the object left the table".into(),
                stamp,
            );
        }
        let e = self.episode.as_ref().unwrap();
        let s = self.status_of(e, ControllerStatus::RUNNING, "", stamp.clone());
        let fb = PushToGoalFeedback {
            pose: s.pose.clone(),
            position_error_m: s.position_error_m,
            angle_error_rad: s.angle_error_rad,
            pushes_used: s.pushes_used,
        };
        let mut out = vec![Output::Feedback(e.source, fb), Output::Status(s)];
        out.extend(self.next(model, stamp));
        out
    }

    /// Ends the episode at the tolerance or the budget, or plans and requests the next push.
    fn next(&mut self, model: &mut dyn Model, stamp: Time) -> Vec<Output> {
        let Some(e) = &self.episode else {
            return Vec::new();
        };
        let Some(pose) = e.pose else {
            return Vec::new();
        };
        if let Some((state, reason)) = e.cfg.verdict(&pose, &e.goal, e.pushes_used, e.refusals) {
            return self.finish(state, reason, stamp);
        }
        let goal = e.goal;
        match self.mppi.command(model, &pose, &goal) {
            Ok(plan) => {
                let id = self.next_push_id;
                self.next_push_id += 1;
                let e = self.episode.as_mut().unwrap();
                e.waiting = Some(id);
                let req = PushRequest {
                    header: Header::new(stamp, "world"),
                    push_id: id,
                    source: "mppi".into(),
                    action: plan.action.into(),
                    object_pose: pose.into(),
                    trajectory_id: e.id,
                };
                vec![Output::Request(req)]
            }
            Err(reason) => self.finish(
                ControllerStatus::FAILED,
                format!("planning failed: {reason}"),
                stamp,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::MppiConfig;

    struct Law;
    impl Model for Law {
        fn step(
            &mut self,
            states: &[Pose2],
            actions: &[planar::PushAction],
            next: &mut [Pose2],
        ) -> Result<(), crate::ModelError> {
            for ((s, a), n) in states.iter().zip(actions).zip(next.iter_mut()) {
                let dir = a.phi + std::f64::consts::PI + a.theta;
                let d = 0.08 * a.length_fraction;
                *n = s.compose(&Pose2::new(
                    d * dir.cos(),
                    d * dir.sin(),
                    0.5 * a.theta * a.length_fraction,
                ));
            }
            Ok(())
        }
        fn state_free(&self) -> bool {
            true
        }
    }

    fn result_of(req: &PushRequest, outcome: u8) -> PushResult {
        let mut next = [Pose2::IDENTITY];
        Law.step(
            &[Pose2::from(&req.object_pose)],
            &[planar::PushAction::from(&req.action)],
            &mut next,
        )
        .unwrap();
        let after = if outcome == PushResult::OUTCOME_OK {
            next[0]
        } else {
            Pose2::from(&req.object_pose)
        };
        PushResult {
            push_id: req.push_id,
            command: req.ungrounded(),
            pose_before: req.object_pose.clone(),
            pose_after: after.into(),
            outcome,
            ..Default::default()
        }
    }

    fn controller() -> Controller {
        Controller::new(
            Mppi::new(MppiConfig {
                samples: 300,
                ..MppiConfig::default()
            }),
            EpisodeConfig::default(),
        )
    }

    #[test]
    fn an_episode_requests_pushes_until_the_goal_is_reached() {
        let mut c = controller();
        assert_eq!(c.status(Time::default()).state, ControllerStatus::IDLE);
        let mut out = c.start(
            Pose2::new(0.62, 0.08, 0.5),
            EpisodeConfig {
                max_pushes: 0,
                position_tolerance_m: 0.0,
                angle_tolerance_rad: 0.0,
                max_refusals: 0,
            },
            Source::Topic,
            &mut Law,
            Time::default(),
        );
        // No pose yet: it waits for one.
        assert!(!out.iter().any(|o| matches!(o, Output::Request(_))));
        out = c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
        for _ in 0..40 {
            let Some(Output::Request(req)) = out
                .iter()
                .find(|o| matches!(o, Output::Request(_)))
                .cloned()
            else {
                break;
            };
            out = c.on_result(
                &result_of(&req, PushResult::OUTCOME_OK),
                &mut Law,
                Time::default(),
            );
        }
        let Some(Output::Finished(Source::Topic, r)) = out
            .iter()
            .find(|o| matches!(o, Output::Finished(..)))
            .cloned()
        else {
            panic!("{out:?}")
        };
        assert_eq!(r.state, ControllerStatus::SUCCEEDED, "{}", r.reason);
        assert!(
            r.position_error_m <= 0.02 && r.angle_error_rad.abs() <= 0.1 && r.pushes_used <= 30,
            "{r:?}"
        );
        assert_eq!(c.status(Time::default()).state, ControllerStatus::SUCCEEDED);
    }

    /// Lockstep: the first push is planned from the first pose after the goal (a pose heard before
    /// it may predate a reset), and an episode's pushes do not depend on the episodes before it.
    #[test]
    fn an_episode_plans_from_the_first_pose_after_its_goal_and_alike_after_other_episodes() {
        let goal = Pose2::new(0.6, 0.05, 0.3);
        let first_request = |c: &mut Controller| {
            c.on_pose(Pose2::new(0.45, -0.1, 1.0), &mut Law, Time::default());
            let out = c.start(
                goal,
                EpisodeConfig::default(),
                Source::Topic,
                &mut Law,
                Time::default(),
            );
            assert!(
                !out.iter().any(|o| matches!(o, Output::Request(_))),
                "planned from a pose heard before the goal: {out:?}"
            );
            let out = c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
            let Some(Output::Request(req)) =
                out.into_iter().find(|o| matches!(o, Output::Request(_)))
            else {
                panic!("no request")
            };
            assert_eq!(Pose2::from(&req.object_pose), Pose2::new(0.5, 0.0, 0.0));
            req.action
        };
        let fresh = first_request(&mut controller());
        let mut used = controller();
        for g in [Pose2::new(0.55, -0.05, 0.0), Pose2::new(0.62, 0.1, -0.4)] {
            used.start(
                g,
                EpisodeConfig::default(),
                Source::Topic,
                &mut Law,
                Time::default(),
            );
            let out = used.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
            let Some(Output::Request(req)) =
                out.into_iter().find(|o| matches!(o, Output::Request(_)))
            else {
                panic!("no request")
            };
            used.on_result(
                &result_of(&req, PushResult::OUTCOME_OK),
                &mut Law,
                Time::default(),
            );
        }
        assert_eq!(
            first_request(&mut used),
            fresh,
            "the same goal from the same pose planned otherwise after two other episodes"
        );
    }

    #[test]
    fn bad_goals_are_refused_and_a_new_goal_replaces_the_old() {
        let mut c = controller();
        c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
        for (goal, why) in [
            (Pose2::new(f64::NAN, 0.0, 0.0), "not finite"),
            (Pose2::new(5.0, 0.0, 0.0), "off the table"),
            (Pose2::new(0.2, 0.0, 0.0), "out of reach"),
        ] {
            let out = c.start(
                goal,
                EpisodeConfig::default(),
                Source::Topic,
                &mut Law,
                Time::default(),
            );
            let Some(Output::Finished(_, r)) = out.last() else {
                panic!("{out:?}")
            };
            assert_eq!(r.state, ControllerStatus::REFUSED);
            assert!(r.reason.contains(why), "{}", r.reason);
        }
        let a = Source::Action([1; 16]);
        c.start(
            Pose2::new(0.6, 0.0, 0.0),
            EpisodeConfig::default(),
            a,
            &mut Law,
            Time::default(),
        );
        let out = c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
        assert!(out.iter().any(|o| matches!(o, Output::Request(_))));
        let out = c.start(
            Pose2::new(0.55, 0.1, 0.0),
            EpisodeConfig::default(),
            Source::Topic,
            &mut Law,
            Time::default(),
        );
        let Some(Output::Finished(s, r)) = out.iter().find(|o| matches!(o, Output::Finished(..)))
        else {
            panic!("{out:?}")
        };
        assert_eq!(
            (*s, r.state, r.reason.as_str()),
            (a, ControllerStatus::CANCELED, "replaced by a new goal")
        );
        let out = c.cancel(Source::Topic, Time::default());
        assert!(
            matches!(out.last(), Some(Output::Finished(Source::Topic, r)) if r.state == ControllerStatus::CANCELED)
        );
    }

    #[test]
    fn after_a_refusal_the_next_push_is_planned_from_the_pose_the_refusal_reports() {
        let mut c = controller();
        c.start(
            Pose2::new(0.6, 0.05, 0.3),
            EpisodeConfig::default(),
            Source::Topic,
            &mut Law,
            Time::default(),
        );
        let out = c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
        let Some(Output::Request(first)) = out
            .iter()
            .find(|o| matches!(o, Output::Request(_)))
            .cloned()
        else {
            panic!("{out:?}")
        };
        assert_eq!(Pose2::from(&first.object_pose), Pose2::new(0.5, 0.0, 0.0));
        // The object was put elsewhere meanwhile; the sampler refuses the stale request and
        // reports where it knows the object to be. A pose heard in between changes nothing.
        c.on_pose(Pose2::new(0.5, 0.0, 1e-12), &mut Law, Time::default());
        let refusal = PushResult {
            pose_after: Pose2::new(0.55, -0.02, 0.1).into(),
            ..result_of(&first, PushResult::OUTCOME_REFUSED)
        };
        let out = c.on_result(&refusal, &mut Law, Time::default());
        let Some(Output::Request(second)) = out
            .iter()
            .find(|o| matches!(o, Output::Request(_)))
            .cloned()
        else {
            panic!("{out:?}")
        };
        assert_eq!(
            Pose2::from(&second.object_pose),
            Pose2::new(0.55, -0.02, 0.1)
        );
    }

    #[test]
    fn the_budget_and_refusals_end_an_episode() {
        let mut c = Controller::new(
            Mppi::new(MppiConfig {
                samples: 50,
                ..MppiConfig::default()
            }),
            EpisodeConfig {
                max_pushes: 2,
                max_refusals: 3,
                ..EpisodeConfig::default()
            },
        );
        c.start(
            Pose2::new(0.75, 0.3, 3.0),
            EpisodeConfig::default(),
            Source::Topic,
            &mut Law,
            Time::default(),
        );
        let mut out = c.on_pose(Pose2::new(0.5, 0.0, 0.0), &mut Law, Time::default());
        let mut refused = 0;
        loop {
            if let Some(Output::Finished(_, r)) =
                out.iter().find(|o| matches!(o, Output::Finished(..)))
            {
                assert_eq!(r.state, ControllerStatus::FAILED);
                assert!(
                    r.reason.contains("refused") || r.reason.contains("after 2 pushes"),
                    "{}",
                    r.reason
                );
                break;
            }
            let Some(Output::Request(req)) = out
                .iter()
                .find(|o| matches!(o, Output::Request(_)))
                .cloned()
            else {
                panic!("{out:?}")
            };
            let outcome = if refused < 3 {
                PushResult::OUTCOME_REFUSED
            } else {
                PushResult::OUTCOME_OK
            };
            refused += 1;
            out = c.on_result(&result_of(&req, outcome), &mut Law, Time::default());
        }
    }
}

//! The report's data collection: random push trajectories. Each push is a uniformly drawn
//! (phi, theta, l); a trajectory ends after its length, or when the object leaves the workspace,
//! and the next starts from a random pose in the workspace. Seeded, so a run replays.
use planar::{Pose2, PushAction, Workspace, OBJECT_WORKSPACE};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A uniformly drawn action of the report's ranges.
pub fn random_action(rng: &mut impl Rng) -> PushAction {
    PushAction::from_unit([
        rng.random::<f64>(),
        rng.random::<f64>(),
        rng.random::<f64>(),
    ])
}

#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Put the object here and start trajectory `trajectory_id`.
    Reset { pose: Pose2, trajectory_id: u64 },
    /// Push with `action`.
    Push {
        push_id: u64,
        trajectory_id: u64,
        action: PushAction,
    },
}

pub struct Explorer {
    rng: StdRng,
    trajectory_length: u32,
    /// The object must stay in here; outside it the trajectory ends.
    keep_in: Workspace,
    /// Trajectories start in here.
    start_in: Workspace,
    trajectory_id: u64,
    pushes: u32,
    next_push_id: u64,
}

impl Explorer {
    /// Push ids start at `first_push_id` (several explorers can share a bag).
    pub fn new(seed: u64, trajectory_length: u32, first_push_id: u64) -> Explorer {
        Explorer {
            rng: StdRng::seed_from_u64(seed),
            trajectory_length: trajectory_length.max(1),
            keep_in: OBJECT_WORKSPACE.shrunk(0.03),
            start_in: OBJECT_WORKSPACE.shrunk(0.12),
            trajectory_id: 0,
            pushes: 0,
            next_push_id: first_push_id,
        }
    }

    pub fn trajectory_id(&self) -> u64 {
        self.trajectory_id
    }

    /// What to do with the object at `pose`: start a new trajectory (the first one, a full one,
    /// or one whose object left the workspace), or push.
    pub fn next(&mut self, pose: &Pose2) -> Step {
        if self.trajectory_id == 0
            || self.pushes >= self.trajectory_length
            || !self.keep_in.contains(pose.x, pose.y)
        {
            self.trajectory_id += 1;
            self.pushes = 0;
            let s = self.start_in;
            let pose = Pose2::new(
                self.rng.random_range(s.x[0]..s.x[1]),
                self.rng.random_range(s.y[0]..s.y[1]),
                self.rng
                    .random_range(-std::f64::consts::PI..std::f64::consts::PI),
            );
            return Step::Reset {
                pose,
                trajectory_id: self.trajectory_id,
            };
        }
        let push_id = self.next_push_id;
        self.next_push_id += 1;
        Step::Push {
            push_id,
            trajectory_id: self.trajectory_id,
            action: random_action(&mut self.rng),
        }
    }

    /// A push of the trajectory was carried out (refused ones do not count).
    pub fn pushed(&mut self) {
        self.pushes += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_start_anew_when_full_or_out_of_the_workspace() {
        let mut e = Explorer::new(3, 2, 100);
        let Step::Reset {
            pose,
            trajectory_id: 1,
        } = e.next(&Pose2::IDENTITY)
        else {
            panic!("the first step is a reset")
        };
        assert!(
            OBJECT_WORKSPACE.shrunk(0.12).contains(pose.x, pose.y),
            "{pose:?}"
        );
        for id in [100, 101] {
            let Step::Push {
                push_id,
                trajectory_id: 1,
                action,
            } = e.next(&pose)
            else {
                panic!()
            };
            assert_eq!(push_id, id);
            assert!(action.check().is_ok());
            e.pushed();
        }
        assert!(
            matches!(
                e.next(&pose),
                Step::Reset {
                    trajectory_id: 2,
                    ..
                }
            ),
            "two pushes make a full trajectory"
        );
        assert!(matches!(
            e.next(&pose),
            Step::Push {
                push_id: 102,
                trajectory_id: 2,
                ..
            }
        ));
        assert!(
            matches!(
                e.next(&Pose2::new(0.9, 0.0, 0.0)),
                Step::Reset {
                    trajectory_id: 3,
                    ..
                }
            ),
            "off the workspace"
        );
        // The same seed replays.
        let (mut a, mut b) = (Explorer::new(9, 5, 0), Explorer::new(9, 5, 0));
        for _ in 0..20 {
            assert_eq!(a.next(&pose), b.next(&pose));
        }
    }

    #[test]
    fn random_actions_cover_the_ranges() {
        let mut rng = StdRng::seed_from_u64(1);
        let a: Vec<PushAction> = (0..2000).map(|_| random_action(&mut rng)).collect();
        let phi_max = a.iter().map(|a| a.phi).fold(f64::MIN, f64::max);
        let theta_min = a.iter().map(|a| a.theta).fold(f64::MAX, f64::min);
        assert!(phi_max > 3.0 && theta_min < -1.5, "{phi_max} {theta_min}");
        assert!(a.iter().all(|a| a.check().is_ok()));
    }
}

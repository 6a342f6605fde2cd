//! The oracle planner of `nerfpush eval --planner oracle`, in process on the cube: it reaches a
//! near goal, each push starting where the last ended, and the same trial gives the same pushes
//! whatever world ran before it.
mod common;
use orchestra::oracle::{trial, Surface};
use panda_sim::world::{World, WorldConfig};
use planar::Pose2;

#[test]
fn the_oracle_reaches_a_near_goal_and_repeats_itself() {
    let surface = Surface::from_nerf(
        common::small_cube_nerf(),
        &["action_sampler".into(), "--push-z".into(), "0.05".into()],
    )
    .unwrap();
    let cfg = WorldConfig::from_assets(&common::data(), "cube").unwrap();
    let mut world = World::new(&cfg).unwrap();
    let (start, goal) = (Pose2::new(0.5, 0.0, 0.0), Pose2::new(0.57, 0.04, 0.3));
    let t = trial(
        &mut world, &cfg, &surface, 16, 3, "cube", 0, start, goal, 15,
    )
    .unwrap();
    assert!(t.success, "{t:?}");
    assert!(
        t.final_pos_err_m <= 0.02 && t.final_ang_err_rad <= 0.1,
        "{t:?}"
    );
    assert_eq!(
        t.pushes as usize,
        t.push_log.iter().filter(|p| p.outcome != "refused").count()
    );
    for w in t.push_log.windows(2) {
        assert_eq!(
            w[0].pose_after, w[1].pose_before,
            "a push did not start where the one before it ended"
        );
    }
    // Another trial in the same world first, then this one again: the same pushes to the bit.
    trial(
        &mut world,
        &cfg,
        &surface,
        16,
        3,
        "cube",
        1,
        Pose2::new(0.55, -0.05, 1.0),
        Pose2::new(0.5, 0.0, 0.5),
        3,
    )
    .unwrap();
    let again = trial(
        &mut world, &cfg, &surface, 16, 3, "cube", 0, start, goal, 15,
    )
    .unwrap();
    assert_eq!(again.push_log, t.push_log);
    assert_eq!(
        (again.final_pose, again.state.clone()),
        (t.final_pose, t.state.clone())
    );
}

//! The rapier world with the real Panda and the objects from `nerfpush assets`.
use panda_sim::push::{self, Outcome, PushParams, PushSpec};
use panda_sim::world::{World, WorldConfig};
use std::path::PathBuf;

fn data() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::var_os("NERFPUSH_DATA").map(PathBuf::from).unwrap_or_else(|| root.join("data"))
}

fn world(object: &str) -> World {
    World::new(&WorldConfig::from_assets(&data(), object).unwrap()).unwrap()
}

fn cube_push() -> PushSpec {
    PushSpec { contact: [0.45, 0.0], direction: 0.0, length: 0.05, push_z: 0.05 }
}

#[test]
fn arm_and_object_hold_still() {
    let mut w = world("cube");
    let tip0 = w.tip_position();
    let obj0 = w.object_pose2d();
    for _ in 0..240 {
        w.step();
    }
    let tip = w.tip_position();
    let drift = ((tip[0] - tip0[0]).powi(2) + (tip[1] - tip0[1]).powi(2) + (tip[2] - tip0[2]).powi(2)).sqrt();
    assert!(drift < 1e-3, "tip drifted {drift} m");
    let obj = w.object_pose2d();
    assert!((obj[0] - obj0[0]).abs() < 1e-3 && (obj[1] - obj0[1]).abs() < 1e-3, "{obj:?}");
}

#[test]
fn a_5cm_push_moves_the_cube_3_to_5cm_along_the_push() {
    let mut w = world("cube");
    let r = push::execute(&mut w, &cube_push(), &PushParams::default(), &mut |_| {});
    eprintln!("{r:?}");
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    assert!(r.contact && !r.squeezed);
    let dx = r.after[0] - r.before[0];
    assert!((0.03..=0.05).contains(&dx), "moved {dx} m");
    assert!((r.after[1] - r.before[1]).abs() < 0.01);
    assert!(r.max_tracking_error_m <= 0.002, "tracking error {} m", r.max_tracking_error_m);
}

#[test]
fn pushes_are_deterministic() {
    let run = || {
        let mut w = world("cube");
        let spec = PushSpec { direction: 0.3, ..cube_push() };
        push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        push::execute(&mut w, &PushSpec { contact: [0.52, -0.06], direction: 1.5, length: 0.03, push_z: 0.05 }, &PushParams::default(), &mut |_| {});
        w.state_hash()
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_pushes_are_refused_and_nothing_moves() {
    let mut w = world("cube");
    let hash = w.state_hash();
    for (spec, why) in [
        (PushSpec { contact: [f64::NAN, 0.0], ..cube_push() }, "invalid numbers"),
        (PushSpec { contact: [1.2, 0.0], ..cube_push() }, "outside the workspace"),
        (PushSpec { length: 0.5, ..cube_push() }, "push length"),
        (PushSpec { contact: [0.88, 0.44], direction: 0.7, ..cube_push() }, "unreachable"),
    ] {
        let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        assert_eq!(r.outcome, Outcome::Refused, "{spec:?}");
        assert!(r.reason.contains(why), "{}", r.reason);
    }
    assert_eq!(w.state_hash(), hash);
}

#[test]
fn a_push_that_misses_reports_no_contact() {
    let mut w = world("cube");
    let r = push::execute(&mut w, &PushSpec { contact: [0.45, 0.2], ..cube_push() }, &PushParams::default(), &mut |_| {});
    assert_eq!(r.outcome, Outcome::NoContact, "{r:?}");
}

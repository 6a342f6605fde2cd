//! The rapier world with the real Panda and the objects from `nerfpush assets`.
use panda_sim::push::{self, Outcome, PushParams, PushSpec};
use panda_sim::world::{World, WorldConfig};
use std::path::PathBuf;

fn data() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("data"))
}

fn world(object: &str) -> World {
    World::new(&WorldConfig::from_assets(&data(), object).unwrap()).unwrap()
}

fn cube_push() -> PushSpec {
    PushSpec {
        contact: [0.45, 0.0],
        direction: 0.0,
        length: 0.05,
        push_z: 0.05,
        descent_offset: 0.0,
    }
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
    let drift =
        ((tip[0] - tip0[0]).powi(2) + (tip[1] - tip0[1]).powi(2) + (tip[2] - tip0[2]).powi(2))
            .sqrt();
    assert!(drift < 1e-3, "tip drifted {drift} m");
    let obj = w.object_pose2d();
    assert!(
        (obj.x - obj0.x).abs() < 1e-3 && (obj.y - obj0.y).abs() < 1e-3,
        "{obj:?}"
    );
}

#[test]
fn a_5cm_push_moves_the_cube_3_to_5cm_along_the_push() {
    let mut w = world("cube");
    let r = push::execute(&mut w, &cube_push(), &PushParams::default(), &mut |_| {});
    eprintln!("{r:?}");
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    assert!(r.contact && !r.squeezed);
    let dx = r.after.x - r.before.x;
    assert!((0.03..=0.05).contains(&dx), "moved {dx} m");
    assert!((r.after.y - r.before.y).abs() < 0.01);
    assert!(
        r.max_tracking_error_m <= 0.002,
        "tracking error {} m",
        r.max_tracking_error_m
    );
}

#[test]
fn pushes_are_deterministic() {
    let run = || {
        let mut w = world("cube");
        let spec = PushSpec {
            direction: 0.3,
            ..cube_push()
        };
        push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        push::execute(
            &mut w,
            &PushSpec {
                contact: [0.52, -0.06],
                direction: 1.5,
                length: 0.03,
                push_z: 0.05,
                descent_offset: 0.0,
            },
            &PushParams::default(),
            &mut |_| {},
        );
        w.state_hash()
    };
    let h = run();
    eprintln!("state hash after the scripted pushes: {h:#018x}");
    assert_eq!(h, run());
    // The same bits on every machine and build profile (enhanced-determinism, one thread): a
    // change here is a change of the simulation, to be made on purpose.
    assert_eq!(
        h, GOLDEN_PUSH_HASH,
        "the scripted pushes ended in another state: {h:#018x}"
    );
}

// Changed on purpose: by issue 11 (was 0x433162faa4397002: the finger travels above the object's
// top, turns to the push's yaw as it travels, the hand may push with either side), then by the
// predictive contacts' reach, 5 mm instead of rapier's 2 cm (was 0x2336a162026f1ad2), then by
// Coulomb friction at every contact point instead of rapier's twist-friction model, under which
// a face resting on the table could not turn (was 0x192d4289888dbdb3), then by contact points
// found again every step instead of recycled while a pair moved less than 5 cm (issue 22; was
// 0xaff9be1da24f2f71).
const GOLDEN_PUSH_HASH: u64 = 0xcab75d3cf37bb5eb;

#[test]
fn bad_pushes_are_refused_and_nothing_moves() {
    let mut w = world("cube");
    let hash = w.state_hash();
    for (spec, why) in [
        (
            PushSpec {
                contact: [f64::NAN, 0.0],
                ..cube_push()
            },
            "invalid numbers",
        ),
        (
            PushSpec {
                contact: [1.2, 0.0],
                ..cube_push()
            },
            "outside the workspace",
        ),
        (
            PushSpec {
                length: 0.5,
                ..cube_push()
            },
            "push length",
        ),
        (
            PushSpec {
                contact: [0.88, 0.44],
                direction: 0.7,
                ..cube_push()
            },
            "unreachable",
        ),
        (
            PushSpec {
                descent_offset: -0.01,
                ..cube_push()
            },
            "descent offset",
        ),
        (
            PushSpec {
                descent_offset: 0.01,
                ..cube_push()
            },
            "less than the pusher's reach",
        ),
        (
            PushSpec {
                descent_offset: f64::INFINITY,
                ..cube_push()
            },
            "invalid numbers",
        ),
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
    let r = push::execute(
        &mut w,
        &PushSpec {
            contact: [0.45, 0.2],
            ..cube_push()
        },
        &PushParams::default(),
        &mut |_| {},
    );
    assert_eq!(r.outcome, Outcome::NoContact, "{r:?}");
}

#[test]
fn the_arm_is_seven_joints_and_keeps_the_urdf_mass() {
    let mut w = world("cube");
    w.step();
    assert_eq!(w.arm_dofs(), 7);
    let urdf = rapier3d_urdf::urdf_rs::read_file(
        data().join("robots/panda_description/urdf/panda_local.urdf"),
    )
    .unwrap();
    let urdf_mass: f64 = urdf
        .links
        .iter()
        .filter(|l| l.name != "panda_link0")
        .map(|l| l.inertial.mass.value)
        .sum();
    let sim_mass = w.arm_mass();
    assert!(
        (sim_mass - urdf_mass).abs() < 1e-4,
        "{sim_mass} vs {urdf_mass}"
    );
    // The hand and both fingers collide as the pusher; link 7's own shape does not touch the table.
    assert!(
        w.hand_shape_count() >= 9,
        "{} hand colliders",
        w.hand_shape_count()
    );
}

/// Every object rests flat on its convex parts and moves along a 5 cm push from one side.
#[test]
fn every_object_rests_as_its_mesh_does_and_moves_along_a_push() {
    use std::f64::consts::FRAC_PI_2;
    for (name, contact, direction, z) in [
        ("clamp", [0.45, 0.0], 0.0, None),
        ("link6", [0.5, 0.06], -FRAC_PI_2, None),
        ("link7", [0.45, 0.0], 0.0, None::<f64>),
    ] {
        let mut w = world(name);
        for _ in 0..120 {
            w.step();
        }
        let (p, _) = w.object_pose();
        assert!(
            w.object_tilt() < 0.02,
            "{name} rests tilted {} rad",
            w.object_tilt()
        );
        assert!(
            (p[2] - w.object_com_height()).abs() < 1e-3,
            "{name} rests at z {} (COM height {})",
            p[2],
            w.object_com_height()
        );
        let spec = PushSpec {
            contact,
            direction,
            length: 0.05,
            push_z: z.unwrap_or(w.object_push_z()),
            descent_offset: 0.0,
        };
        let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        eprintln!("{name}: {r:?}");
        // Pushed by the fingers above half height, the clamp and link6 rock by about 0.1 rad
        // and settle flat again: tipped, and moved as a push moves them.
        assert!(
            matches!(r.outcome, Outcome::Ok | Outcome::Tilted),
            "{name}: {:?} {}",
            r.outcome,
            r.reason
        );
        let (d, n) = (
            [direction.cos(), direction.sin()],
            [-direction.sin(), direction.cos()],
        );
        let moved = [r.after.x - r.before.x, r.after.y - r.before.y];
        let along = moved[0] * d[0] + moved[1] * d[1];
        let across = moved[0] * n[0] + moved[1] * n[1];
        assert!(
            (0.01..=0.06).contains(&along),
            "{name} moved {along} m along the push"
        );
        assert!(
            across.abs() < 0.02,
            "{name} moved {across} m across the push"
        );
        assert!(
            r.max_tracking_error_m <= 0.002,
            "{name}: tracking error {} m",
            r.max_tracking_error_m
        );
    }
}

/// The world runs without rapier's continuous collision detection: its sweeps, which the thin
/// convex parts of the clamp and link7 set off while they move, change no push.
#[test]
fn continuous_collision_detection_changes_no_push() {
    for (name, contact, direction) in [("clamp", [0.45, 0.0], 0.0), ("link7", [0.45, 0.0], 0.0)] {
        let mut cfg = WorldConfig::from_assets(&data(), name).unwrap();
        assert!(!cfg.ccd, "CCD is off by default");
        let mut plain = World::new(&cfg).unwrap();
        cfg.ccd = true;
        let mut swept = World::new(&cfg).unwrap();
        for w in [&mut plain, &mut swept] {
            assert!(push::settle(w, push::MAX_SETTLE_S, &mut |_| {}));
        }
        let mut sweeps = 0;
        for (length, z) in [(0.05, swept.object_push_z()), (0.03, 0.012)] {
            let spec = PushSpec {
                contact,
                direction,
                length,
                push_z: z,
                descent_offset: 0.0,
            };
            let a = push::execute(&mut plain, &spec, &PushParams::default(), &mut |_| {});
            let b = push::execute(&mut swept, &spec, &PushParams::default(), &mut |w| {
                sweeps += w.object_ccd_active() as usize;
            });
            assert_eq!(a.outcome, b.outcome, "{name}");
            assert_eq!(
                (a.after.x, a.after.y, a.after.theta),
                (b.after.x, b.after.y, b.after.theta),
                "{name}"
            );
            assert_eq!(plain.object_pose(), swept.object_pose(), "{name}");
        }
        assert!(
            sweeps > 0,
            "{name}: the object never moved fast enough for a sweep"
        );
        eprintln!("{name}: CCD active in {sweeps} steps, the same pushes");
    }
}

/// A contact point deep inside the cube's outline puts the pre-contact point on its top face:
/// the finger comes down on the cube, and the push says so.
#[test]
fn a_finger_that_lands_on_the_object_is_reported_squeezed() {
    let mut w = world("cube");
    let spec = PushSpec {
        contact: [0.49, 0.0],
        ..cube_push()
    };
    let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
    assert_eq!(r.outcome, Outcome::Squeezed, "{r:?}");
    assert!(
        r.squeezed && r.reason.contains("before reaching push height"),
        "{}",
        r.reason
    );
}

/// The top view puts the object where the world has it, and the push's path behind it.
#[test]
fn the_snapshot_shows_the_object_where_it_is() {
    use panda_sim::snapshot::{draw, to_px, Overlay, OBJECT, TABLE};
    let mut w = world("cube");
    w.reset_object(0.6, -0.2, 0.3);
    let img = draw(&w, &Overlay::default());
    let px = |x: f64, y: f64| {
        let (u, v) = to_px(x, y);
        img.get_pixel(u as u32, v as u32).0
    };
    assert_eq!(px(0.6, -0.2), OBJECT.0);
    assert_eq!(px(0.6, -0.2 + 0.045), OBJECT.0, "inside the turned cube");
    assert_eq!(px(0.6, 0.2), TABLE.0);
    assert_eq!(
        px(0.5, 0.0),
        TABLE.0,
        "the object is no longer at its default pose"
    );
}

/// /joint_states names every movable joint of the URDF (robot_state_publisher needs them all
/// to place the links), the fingers held closed.
#[test]
fn joint_states_cover_every_movable_urdf_joint() {
    let w = world("cube");
    let js = panda_sim::node::joint_state(&w, Default::default());
    let urdf = rapier3d_urdf::urdf_rs::read_file(
        data().join("robots/panda_description/urdf/panda_local.urdf"),
    )
    .unwrap();
    for j in urdf
        .joints
        .iter()
        .filter(|j| j.joint_type != rapier3d_urdf::urdf_rs::JointType::Fixed)
    {
        assert!(
            js.name.contains(&j.name),
            "{} missing from {:?}",
            j.name,
            js.name
        );
    }
    assert_eq!(js.name.len(), js.position.len());
    assert_eq!(&js.position[7..], &[0.0, 0.0]);
}

/// Issue 11: the arm's multibody fell asleep after about two idle seconds, and new joint targets
/// did not wake it, so a push sent then never moved the finger.
#[test]
fn a_push_after_the_world_fell_asleep_moves_the_arm() {
    let mut w = world("cube");
    assert!(
        push::settle(&mut w, push::MAX_SETTLE_S, &mut |_| {}),
        "the world never came to rest"
    );
    assert!(w.at_rest());
    let hash = w.state_hash();
    for _ in 0..2400 {
        w.step();
    }
    assert_eq!(w.state_hash(), hash, "a world at rest changed while idle");
    let r = push::execute(&mut w, &cube_push(), &PushParams::default(), &mut |_| {});
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    assert!((0.03..=0.05).contains(&(r.after.x - r.before.x)), "{r:?}");
}

/// From a world at rest a push gives the same bits however long the world idled before it.
#[test]
fn idle_time_before_a_settled_push_changes_nothing() {
    let run = |idle: usize| {
        let mut w = world("cube");
        for _ in 0..idle {
            w.step();
        }
        push::settle(&mut w, push::MAX_SETTLE_S, &mut |_| {});
        push::execute(&mut w, &cube_push(), &PushParams::default(), &mut |_| {});
        w.state_hash()
    };
    let h = run(0);
    assert_eq!(run(30), h);
    assert_eq!(run(3000), h);
}

/// A copy taken between pushes (or in the middle of one) goes on exactly as the original: the
/// oracle planner tries its candidate pushes in copies.
#[test]
fn a_copy_of_the_world_goes_on_as_the_original() {
    let mut w = world("cube");
    push::execute(
        &mut w,
        &PushSpec {
            direction: 0.3,
            ..cube_push()
        },
        &PushParams::default(),
        &mut |_| {},
    );
    let second = PushSpec {
        contact: [0.52, -0.06],
        direction: 1.5,
        length: 0.03,
        push_z: 0.05,
        descent_offset: 0.0,
    };
    let mut copy = w.clone();
    assert_eq!(copy.state_hash(), w.state_hash());
    let (a, b) = (
        push::execute(&mut w, &second, &PushParams::default(), &mut |_| {}),
        push::execute(&mut copy, &second, &PushParams::default(), &mut |_| {}),
    );
    assert_eq!(a, b);
    assert_eq!(copy.state_hash(), w.state_hash());
    assert_eq!(
        w.state_hash(),
        GOLDEN_PUSH_HASH,
        "the original, copied from, ended elsewhere"
    );
    // Mid-push: a copy taken while the arm and the cube move.
    let mut w = world("cube");
    for _ in 0..5 {
        w.step();
    }
    w.command_tip([0.4, 0.0, 0.2]);
    for _ in 0..50 {
        w.step();
    }
    let mut copy = w.clone();
    for _ in 0..200 {
        w.step();
        copy.step();
    }
    assert_eq!(copy.state_hash(), w.state_hash());
    assert_eq!(copy.tip_position(), w.tip_position());
}

/// The hand pushes alike with either side: its reach ahead and behind agree.
#[test]
fn the_hand_reaches_as_far_with_either_side() {
    let w = world("cube");
    let (ahead, behind) = (w.measure_pusher_reach(1.0), w.measure_pusher_reach(-1.0));
    assert!((ahead - behind).abs() < 1e-3, "{ahead} vs {behind}");
    assert_eq!(w.pusher_reach(), ahead.max(behind));
}

/// Pushes towards the base need joint 7 past its limit with one side of the hand; the other side
/// reaches them (they were refused as unreachable from the ready pose).
#[test]
fn pushes_towards_the_base_are_reachable() {
    use std::f64::consts::PI;
    for k in 0..24 {
        let direction = -PI + k as f64 * PI / 12.0;
        let mut w = world("cube");
        let (c, s) = (direction.cos(), direction.sin());
        // The face of the cube that faces away from the push.
        let spec = PushSpec {
            contact: [0.5 - 0.05 * c, -0.05 * s],
            direction,
            length: 0.03,
            push_z: 0.05,
            descent_offset: 0.0,
        };
        let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
        assert_ne!(
            r.outcome,
            Outcome::Refused,
            "direction {direction:.2}: {}",
            r.reason
        );
        assert!(r.contact, "direction {direction:.2}: {r:?}");
    }
}

/// Between pushes the finger travels above the object: a push from the far side after one from
/// the near side does not sweep the hand across the cube.
#[test]
fn the_finger_travels_above_the_object_between_pushes() {
    use std::f64::consts::PI;
    let mut w = world("cube");
    let first = push::execute(&mut w, &cube_push(), &PushParams::default(), &mut |_| {});
    assert_eq!(first.outcome, Outcome::Ok, "{}", first.reason);
    let x = first.after.x;
    let back = PushSpec {
        contact: [x + 0.05, 0.0],
        direction: PI,
        length: 0.03,
        push_z: 0.05,
        descent_offset: 0.0,
    };
    let mut lowest_over_cube = f64::INFINITY;
    let r = push::execute(&mut w, &back, &PushParams::default(), &mut |w| {
        let t = w.tip_position();
        if (t[0] - x).abs() < 0.05 && t[1].abs() < 0.05 {
            lowest_over_cube = lowest_over_cube.min(t[2]);
        }
    });
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    assert!(
        lowest_over_cube > w.object_height() + 0.02,
        "the finger passed {lowest_over_cube} m over the cube"
    );
}

/// The planner's model of the pusher (planar::PANDA_HAND) holds the simulated hand: its reach, and
/// each collision shape, with either side of the hand forward, inside one of its boxes.
#[test]
fn hand_lies_inside_the_shared_pusher_model() {
    let w = world("cube");
    let model = &planar::PANDA_HAND;
    assert!(
        (model.reach_m - w.pusher_reach()).abs() < 5e-4 && model.reach_m >= w.pusher_reach(),
        "model reach {} vs {}",
        model.reach_m,
        w.pusher_reach()
    );
    assert_eq!(model.standoff_m, PushParams::default().standoff_m);
    let boxes = w.hand_boxes();
    for (k, b) in boxes.iter().enumerate() {
        if b.top_m - b.bottom_m > 0.05 {
            // The palm, a hull that narrows towards its bottom: its shape at each height, not
            // its bounding box, lies inside the model's palm bands there.
            palm_lies_inside_the_model_bands(&w, k, b);
            continue;
        }
        for flip in [1.0, -1.0] {
            let (x, y) = if flip > 0.0 {
                (b.x, b.y)
            } else {
                ([-b.x[1], -b.x[0]], [-b.y[1], -b.y[0]])
            };
            let inside = model.boxes.iter().any(|m| {
                m.x[0] <= x[0]
                    && x[1] <= m.x[1]
                    && m.y[0] <= y[0]
                    && y[1] <= m.y[1]
                    && m.bottom_m <= b.bottom_m
                    && b.top_m <= m.top_m
            });
            assert!(
                inside,
                "hand shape {b:?} (flipped {}) is outside the model {:?}",
                flip < 0.0,
                model.boxes
            );
        }
    }
}

/// Hand shape `k` (bounding box `b`), measured every millimetre of height and every 5 mm across:
/// ahead of the tip and behind it, it reaches no farther than the model's palm band at that
/// height, and within each band it comes within 1 mm of the band's front (the model is tight).
fn palm_lies_inside_the_model_bands(w: &World, k: usize, b: &planar::PusherBox) {
    let model = &planar::PANDA_HAND;
    let bands: Vec<&planar::PusherBox> = (0..model.boxes.len())
        .filter(|&i| model.names[i] == "palm")
        .map(|i| &model.boxes[i])
        .collect();
    let mut reached = vec![0.0_f64; bands.len()];
    let mut h = b.bottom_m;
    while h <= b.top_m {
        for j in 0..=42 {
            let y = -0.105 + 0.005 * j as f64;
            for sign in [1.0, -1.0] {
                let Some(front) = w.hand_front_at(k, h, y, sign) else {
                    continue;
                };
                let band = bands
                    .iter()
                    .position(|m| m.bottom_m <= h && h < m.top_m)
                    .unwrap_or_else(|| panic!("the palm at {h} m above the tip is in no band"));
                let m = bands[band];
                assert!(
                    front <= m.x[1] && m.y[0] <= y && y <= m.y[1],
                    "the palm reaches {front} m ahead (sign {sign}) at {h} m above the tip, \
                     y {y}: outside its band {m:?}"
                );
                reached[band] = reached[band].max(front);
            }
        }
        h += 0.001;
    }
    for (m, r) in bands.iter().zip(&reached) {
        assert!(
            m.x[1] - r < 1e-3,
            "the palm reaches only {r} m ahead within its band {m:?}"
        );
    }
}

/// A descent offset moves only where the finger comes down: the push still ends where it would.
#[test]
fn a_push_with_a_descent_offset_comes_down_farther_back() {
    let mut lowest_x = f64::INFINITY;
    let mut w = world("cube");
    let offset = w.pusher_reach() + PushParams::default().standoff_m + 0.05;
    let r = push::execute(
        &mut w,
        &PushSpec {
            descent_offset: offset,
            ..cube_push()
        },
        &PushParams::default(),
        &mut |w| {
            let t = w.tip_position();
            if t[2] < 0.06 {
                lowest_x = lowest_x.min(t[0]);
            }
        },
    );
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    let back = 0.45 - w.pusher_reach() - PushParams::default().standoff_m - 0.05;
    assert!(
        (lowest_x - back).abs() < 2e-3,
        "the finger came down at x {lowest_x}, not {back}"
    );
    assert!((0.03..=0.05).contains(&(r.after.x - r.before.x)), "{r:?}");
}

/// Under the palm (the cube's push height) only the fingers push: the push still moves the cube
/// its length from the contact.
#[test]
fn under_the_palm_the_fingers_push_the_cube_its_length() {
    let mut w = world("cube");
    let fingers = w.pusher_reach_at(w.object_push_z());
    assert!(
        fingers < 0.02 && (fingers - 0.011).abs() < 1e-3,
        "fingers reach {fingers}"
    );
    assert_eq!(
        w.pusher_reach_at(0.05),
        w.pusher_reach(),
        "at half height the palm reaches the cube"
    );
    assert!(
        (planar::PANDA_HAND.reach_at(w.object_push_z(), w.object_height()) - fingers).abs() < 1e-3,
        "the shared model agrees"
    );
    let spec = PushSpec {
        push_z: w.object_push_z(),
        ..cube_push()
    };
    let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |_| {});
    assert_eq!(r.outcome, Outcome::Ok, "{}", r.reason);
    let moved = r.after.x - r.before.x;
    assert!(
        (0.045..=0.052).contains(&moved),
        "a 5 cm push from the contact moved the cube {moved} m"
    );
}

/// The part of `planar::PANDA_HAND` the simulated hand shape `b` (in the tip frame, from
/// `World::hand_boxes`) belongs to: the palm (the one shape taller than 5 cm, which the model
/// cuts into bands), or, of the model's boxes that hold it (either side forward, the model being
/// symmetric), the one whose front it reaches.
fn model_part(b: &planar::PusherBox) -> &'static str {
    let model = &planar::PANDA_HAND;
    if b.top_m - b.bottom_m > 0.05 {
        return "palm";
    }
    let (front, side) = (
        b.x[0].abs().max(b.x[1].abs()),
        b.y[0].abs().max(b.y[1].abs()),
    );
    (0..model.boxes.len())
        .filter(|&k| {
            let m = &model.boxes[k];
            front <= m.x[1] + 1e-4
                && side <= m.y[1] + 1e-4
                && m.bottom_m <= b.bottom_m + 1e-4
                && b.top_m <= m.top_m + 1e-4
        })
        .min_by(|&i, &j| (model.boxes[i].x[1] - front).total_cmp(&(model.boxes[j].x[1] - front)))
        .map(|k| model.names[k])
        .unwrap_or_else(|| panic!("hand shape {b:?} is in no part of the model"))
}

/// The planner and the simulator agree on what touches the object first: the cube pushed with the
/// tip at three heights, where the planner's model says the palm (its bottom below the cube's
/// top), the finger's mount block, and the pad come first. The simulator's first contact is by a
/// shape of that part, after the travel the planner predicts.
#[test]
fn the_part_the_planner_expects_touches_first_in_the_simulator() {
    let model = &planar::PANDA_HAND;
    // The cube's slices, every 5 mm (object frame: the cube's +-5 cm square).
    let square = planar::Contour::new(vec![
        [-0.05, -0.05],
        [0.05, -0.05],
        [0.05, 0.05],
        [-0.05, 0.05],
    ])
    .unwrap();
    let slices: Vec<planar::Slice> = (0..20)
        .map(|i| planar::Slice {
            z_m: 0.0025 + 0.005 * i as f64,
            loops: vec![square.clone()],
        })
        .collect();
    for (tip_z, want) in [(0.05, "palm"), (0.068, "mount block"), (0.085, "pad")] {
        let mut w = world("cube");
        let spec = PushSpec {
            push_z: tip_z,
            ..cube_push()
        };
        let [_, pre, _, _, _] = push::check(&w, &spec, &PushParams::default()).unwrap();
        let object = w.object_pose2d();
        let tip = object.inverse_transform_point([pre[0], pre[1]]);
        let planned = model
            .first_touch(&slices, tip, spec.direction - object.theta, tip_z)
            .expect("the planner sees the cube in the hand's way");
        let shapes = w.hand_boxes();
        let mut first: Option<(Vec<usize>, [f64; 3])> = None;
        let r = push::execute(&mut w, &spec, &PushParams::default(), &mut |w| {
            if first.is_none() {
                let touching = w.hand_shapes_touching_object();
                if !touching.is_empty() {
                    first = Some((touching, w.tip_position()));
                }
            }
        });
        assert_eq!(r.outcome, Outcome::Ok, "tip at {tip_z} m: {}", r.reason);
        let (touching, at) = first.expect("the hand touched the cube");
        let sim_parts: Vec<&str> = touching.iter().map(|&k| model_part(&shapes[k])).collect();
        let (dx, dy) = (spec.direction.cos(), spec.direction.sin());
        let travel = (at[0] - pre[0]) * dx + (at[1] - pre[1]) * dy;
        assert_eq!(
            model.names[planned.part], want,
            "tip at {tip_z} m: the planner's first touch {planned:?}"
        );
        assert!(
            sim_parts.contains(&want),
            "tip at {tip_z} m: the planner says the {want} touches first, the simulator's first \
             contact is by {sim_parts:?}"
        );
        // The contact comes within a step's travel and rapier's contact reach of the predicted one.
        assert!(
            (travel - planned.travel_m).abs() < 3e-3,
            "tip at {tip_z} m: first contact after {travel} m of travel, the planner says {}",
            planned.travel_m
        );
    }
}

/// Distance from `p` to the nearest edge of the convex hull of `pts` (negative outside it).
fn inside_margin(pts: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut s: Vec<[f64; 2]> = pts.to_vec();
    s.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    s.dedup();
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Andrew's monotone chain, counter-clockwise.
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(s.iter())
        } else {
            Box::new(s.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], *q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    if hull.len() < 3 {
        return f64::NEG_INFINITY;
    }
    (0..hull.len())
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            cross(a, b, p) / ((b[0] - a[0]).hypot(b[1] - a[1]))
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_clamp_stands_on_its_footprint() {
    // The clamp's lowest mesh vertices lie up to 0.5 mm above its resting plane. With its
    // collision parts' bottoms as rough, it stood on the three lowest, their nearest edge 2.3 mm
    // from its centre of mass, and rocked on pushes PyBullet slid it on.
    let mut w = world("clamp");
    w.reset_object(0.5, 0.0, 0.0);
    assert!(push::settle(&mut w, push::MAX_SETTLE_S, &mut |_| {}));
    let support = w.object_support_points();
    let (p, _) = w.object_pose();
    let margin = inside_margin(&support, [p[0], p[1]]);
    assert!(
        support.len() >= 4 && margin > 4e-3,
        "{} support points, the centre of mass {:.1} mm inside their hull: {support:?}",
        support.len(),
        margin * 1e3
    );
}

#[test]
fn a_many_sided_face_gives_its_largest_four_corners() {
    // parry's support feature holds four vertices: a 12-sided prism's bottom gave its first
    // four (a quarter of the circle, 0.25 r^2), and a body resting on such a face stood on that sliver.
    use rapier3d::parry::shape::{ConvexPolyhedron, PolygonalFeature, PolygonalFeatureMap};
    use rapier3d::prelude::Vector;
    let r = 0.05f32;
    let pts: Vec<Vector> = (0..12)
        .flat_map(|k| {
            let a = k as f32 * std::f32::consts::TAU / 12.0;
            [
                Vector::new(r * a.cos(), r * a.sin(), 0.0),
                Vector::new(r * a.cos(), r * a.sin(), 0.01),
            ]
        })
        .collect();
    let prism = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
    let mut f = PolygonalFeature::default();
    prism.local_support_feature(-Vector::Z, &mut f);
    assert_eq!(f.num_vertices, 4);
    let v = &f.vertices;
    let area = 0.5 * ((v[2] - v[0]).cross(v[3] - v[1])).z.abs();
    // The largest quadrilateral in a regular 12-gon is the inscribed square, 2 r^2.
    assert!(area > 0.99 * 2.0 * r * r, "area {area} of {:?}", &v[..4]);
}

//! Recorded pushes carried out again from rest (`nerfpush bench replay`): read from a bag, the
//! refused ones left out, each push's finger path reported, its outcome and pose the world's.
use graph::bag::BagWriter;
use graph::qos::default_qos;
use nerfpush_msgs::{cdr, Point, Pose2D, PushCommand, PushResult, RosMessage};
use panda_sim::replay::{self, PhysicsOverrides};
use std::path::{Path, PathBuf};

fn data() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("data"))
}

/// A cube push from (0.5, 0, 0) with contact `(x, y)` along +x, as the bag records it.
fn result(push_id: u64, contact: [f64; 2], outcome: u8) -> PushResult {
    PushResult {
        push_id,
        command: PushCommand {
            push_id,
            contact_point: Point {
                x: contact[0],
                y: contact[1],
                z: 0.05,
            },
            direction: 0.0,
            length_m: 0.05,
            ..Default::default()
        },
        pose_before: Pose2D::new(0.5, 0.0, 0.0),
        pose_after: Pose2D::new(0.5, 0.0, 0.0),
        outcome,
        ..Default::default()
    }
}

fn write_bag(dir: &Path, results: &[PushResult]) {
    let mut w = BagWriter::create(dir).unwrap();
    let ch = w
        .add_channel(
            "/push/result",
            PushResult::TYPE_NAME,
            None,
            &[default_qos()],
        )
        .unwrap();
    for (i, r) in results.iter().enumerate() {
        let t = 1_000 + i as i64;
        w.write(ch, t, t, &cdr::to_cdr(r).unwrap()).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn replays_each_carried_out_push_from_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("pushes");
    write_bag(
        &bag,
        &[
            result(1, [0.45, 0.0], PushResult::OUTCOME_OK),
            result(2, [0.45, 0.0], PushResult::OUTCOME_REFUSED),
            // 20 cm to the side of the cube: the finger passes it by.
            result(3, [0.45, 0.2], PushResult::OUTCOME_OK),
        ],
    );
    let r = replay::replay(&data(), "cube", tmp.path(), 10, PhysicsOverrides::default()).unwrap();
    assert_eq!(r.summary.pushes, 2, "the refused push is left out");
    assert!(
        !r.summary.contact_recycling,
        "contacts are found again every step"
    );
    assert!(!r.summary.ccd, "the world runs without CCD");
    let (ok, miss) = (&r.pushes[0], &r.pushes[1]);
    assert_eq!((ok.push_id, miss.push_id), (1, 3));
    assert_eq!(ok.outcome, "ok");
    // The finger front meets the face at x = 0.45 and carries it 5 cm on: the cube ends about
    // 5 cm along +x, not turned.
    let moved = ok.after[0] - ok.before[0];
    assert!((0.035..0.06).contains(&moved), "moved {moved} m");
    assert!(
        ok.after[1].abs() < 0.005 && ok.after[2].abs() < 0.05,
        "{:?}",
        ok.after
    );
    assert!(
        ok.rest_tilt_rad < 0.01,
        "rested tilted {}",
        ok.rest_tilt_rad
    );
    // The finger path: down behind the contact at push height, then along +x past it.
    let [above, pre, end, _, _] = ok.waypoints;
    assert!(above[2] > pre[2] && (pre[2] - 0.05).abs() < 1e-12);
    assert!(pre[0] < 0.45 && end[0] > 0.45 && (end[1] - 0.0).abs() < 1e-12);
    assert_eq!(miss.outcome, "no_contact");
    assert_eq!(r.summary.no_contact, 1);
    assert_eq!(r.summary.same_outcome_as_recorded, 1);
    // The limit takes the first pushes in recording order.
    let one = replay::replay(&data(), "cube", &bag, 1, PhysicsOverrides::default()).unwrap();
    assert_eq!(one.pushes.len(), 1);
    assert_eq!(
        one.pushes[0].after, ok.after,
        "a replay from rest is deterministic"
    );
}

#[test]
fn a_bag_without_pushes_is_refused_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("poses");
    let mut w = BagWriter::create(&bag).unwrap();
    w.add_channel("/object/pose2d", Pose2D::TYPE_NAME, None, &[default_qos()])
        .unwrap();
    w.finish().unwrap();
    let e = replay::replay(&data(), "cube", &bag, 10, PhysicsOverrides::default()).unwrap_err();
    assert!(e.to_string().contains("has no /push/result"), "{e}");
    let e = replay::replay(
        &data(),
        "cube",
        tmp.path().join("none").as_path(),
        1,
        Default::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("holds no bag"), "{e}");
}

//! Byte-exact CDR vectors, encoded by rosbags (see data/make_cdr_vectors.py): our encoder must
//! produce the same bytes and decode them back to the same value.
use nerfpush_msgs::{cdr, JointState, Pose2D, PoseStamped, PushCommand, RosMessage};
use serde_json::Value;

fn vectors() -> Value {
    serde_json::from_str(include_str!("data/cdr_vectors.json")).unwrap()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn check<M: RosMessage>() {
    let v = vectors();
    let case = &v[M::TYPE_NAME];
    assert!(case.is_object(), "no vector for {}", M::TYPE_NAME);
    let value: M = serde_json::from_value(case["value"].clone()).unwrap();
    let expected = case["cdr_hex"].as_str().unwrap();
    let bytes = cdr::to_cdr(&value).unwrap();
    assert_eq!(
        hex(&bytes),
        expected,
        "{} encodes differently from rosbags",
        M::TYPE_NAME
    );
    let back: M = cdr::from_cdr(&bytes).unwrap();
    assert_eq!(back, value, "{} does not round-trip", M::TYPE_NAME);
}

#[test]
fn pose2d_matches_rosbags() {
    check::<Pose2D>();
}

#[test]
fn pose_stamped_matches_rosbags() {
    check::<PoseStamped>();
}

#[test]
fn joint_state_matches_rosbags() {
    check::<JointState>();
}

#[test]
fn push_command_matches_rosbags() {
    check::<PushCommand>();
}

#[test]
fn truncated_payload_is_an_error_not_a_panic() {
    let bytes = cdr::to_cdr(&PoseStamped::default()).unwrap();
    for cut in 0..bytes.len() {
        assert!(
            cdr::from_cdr::<PoseStamped>(&bytes[..cut]).is_err(),
            "accepted {cut} of {} bytes",
            bytes.len()
        );
    }
}

#[test]
fn trailing_garbage_and_bad_encapsulation_are_rejected() {
    let mut bytes = cdr::to_cdr(&Pose2D::new(1.0, 2.0, 3.0)).unwrap();
    bytes.extend_from_slice(&[0xde, 0xad, 0xbe, 0xef, 0x01]);
    assert!(matches!(
        cdr::from_cdr::<Pose2D>(&bytes),
        Err(cdr::CdrError::TrailingBytes(5))
    ));
    let mut bytes = cdr::to_cdr(&Pose2D::new(1.0, 2.0, 3.0)).unwrap();
    bytes[1] = 0x07;
    assert!(matches!(
        cdr::from_cdr::<Pose2D>(&bytes),
        Err(cdr::CdrError::Encapsulation(0, 7))
    ));
}

#[test]
fn big_endian_payload_decodes() {
    // Pose2D(1, 2, 3) as a big-endian CDR writer sends it.
    let mut be = vec![0x00, 0x00, 0x00, 0x00];
    for v in [1.0f64, 2.0, 3.0] {
        be.extend_from_slice(&v.to_be_bytes());
    }
    assert_eq!(
        cdr::from_cdr::<Pose2D>(&be).unwrap(),
        Pose2D::new(1.0, 2.0, 3.0)
    );
}

//! Fails when a Rust struct drifts from its `.msg`/`.srv`/`.action` definition: every file in
//! `msg/`, `srv/`, `action/` and `std/` must have a struct with the same fields, in order, of the
//! corresponding Rust types.
use nerfpush_msgs::schema::{parse_msg, ArrayKind, Field};
use nerfpush_msgs::{all_types, lookup, section, RosMessage, TypeInfo};
use std::path::{Path, PathBuf};

fn rust_type_of(field: &Field) -> String {
    let base = match field.base_type.as_str() {
        "bool" => "bool".to_string(),
        "byte" | "uint8" | "char" => "u8".into(),
        "int8" => "i8".into(),
        "int16" => "i16".into(),
        "uint16" => "u16".into(),
        "int32" => "i32".into(),
        "uint32" => "u32".into(),
        "int64" => "i64".into(),
        "uint64" => "u64".into(),
        "float32" => "f32".into(),
        "float64" => "f64".into(),
        "string" => "String".into(),
        msg => {
            let info = lookup(msg).unwrap_or_else(|| {
                panic!("field `{}` uses {msg}, which has no Rust type", field.name)
            });
            rust_name_of(&info)
        }
    };
    match field.array {
        ArrayKind::Scalar => base,
        ArrayKind::Unbounded | ArrayKind::Bounded(_) => format!("Vec<{base}>"),
        ArrayKind::Fixed(n) => format!("[{base};{n}]"),
    }
}

/// The Rust struct name of a ROS type: its short name (`String` is `StringMsg`, `T_Request` is `TRequest`).
fn rust_name_of(info: &TypeInfo) -> String {
    let short = info.name.rsplit('/').next().unwrap();
    match short {
        "String" => "StringMsg".into(),
        s => s.replace('_', ""),
    }
}

fn interface_files() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for kind in ["msg", "srv", "action"] {
        for e in std::fs::read_dir(root.join(kind)).unwrap() {
            let p = e.unwrap().path();
            out.push((
                p.clone(),
                format!(
                    "nerfpush_msgs/{kind}/{}",
                    p.file_stem().unwrap().to_str().unwrap()
                ),
            ));
        }
    }
    for pkg in std::fs::read_dir(root.join("std")).unwrap() {
        let pkg = pkg.unwrap().path();
        if !pkg.is_dir() {
            continue;
        }
        for e in std::fs::read_dir(pkg.join("msg")).unwrap() {
            let p = e.unwrap().path();
            let name = format!(
                "{}/msg/{}",
                pkg.file_name().unwrap().to_str().unwrap(),
                p.file_stem().unwrap().to_str().unwrap()
            );
            out.push((p, name));
        }
    }
    out
}

fn compare(type_name: &str, text: &str, info: &TypeInfo) {
    let package = type_name.split('/').next().unwrap();
    let spec = parse_msg(text, package).unwrap_or_else(|e| panic!("{type_name}: {e}"));
    let from_file: Vec<(String, String)> = spec
        .fields
        .iter()
        .map(|f| (f.name.clone(), rust_type_of(f)))
        .collect();
    let from_rust: Vec<(String, String)> = info
        .fields
        .iter()
        // A field named as a Rust keyword (`type`) is a raw identifier in the struct.
        .map(|(n, t)| (n.trim_start_matches("r#").to_string(), t.replace(' ', "")))
        .collect();
    assert_eq!(
        from_rust, from_file,
        "{type_name}: Rust struct fields differ from the interface file"
    );
    assert_eq!(
        info.definition.trim(),
        text.trim(),
        "{type_name}: embedded definition differs from the file"
    );
}

#[test]
fn every_interface_file_matches_its_rust_struct() {
    let files = interface_files();
    assert!(
        files.len() >= 20,
        "found only {} interface files",
        files.len()
    );
    let mut checked = 0;
    for (path, name) in files {
        let text: &'static str =
            Box::leak(std::fs::read_to_string(&path).unwrap().into_boxed_str());
        let parts: Vec<(&str, usize)> = if name.contains("/srv/") {
            vec![("_Request", 0), ("_Response", 1)]
        } else if name.contains("/action/") {
            vec![("_Goal", 0), ("_Result", 1), ("_Feedback", 2)]
        } else {
            vec![("", 0)]
        };
        for (suffix, idx) in parts {
            let full = format!("{name}{suffix}");
            let info = all_types()
                .into_iter()
                .find(|t| t.name == full)
                .unwrap_or_else(|| panic!("{full} ({}) has no Rust type", path.display()));
            let part = if suffix.is_empty() {
                text
            } else {
                section(text, idx)
            };
            compare(&full, part, &info);
            checked += 1;
        }
    }
    assert_eq!(
        checked,
        all_types().len(),
        "a Rust type has no interface file"
    );
}

#[test]
fn drift_is_detected() {
    // The check above must be able to fail: a reordered copy of Pose2D's fields does not match.
    let info = nerfpush_msgs::Pose2D::type_info();
    let result = std::panic::catch_unwind(|| {
        compare(
            "geometry_msgs/msg/Pose2D",
            "float64 y\nfloat64 x\nfloat64 theta\n",
            &info,
        )
    });
    assert!(result.is_err());
}

#[test]
fn schema_text_has_every_dependency_once() {
    let s = nerfpush_msgs::PushResult::schema_text();
    let sep = "=".repeat(80);
    for dep in [
        "std_msgs/msg/Header",
        "builtin_interfaces/msg/Time",
        "nerfpush_msgs/msg/PushCommand",
        "nerfpush_msgs/msg/PushAction",
        "geometry_msgs/msg/Point",
        "geometry_msgs/msg/Pose2D",
    ] {
        let marker = format!("{sep}\nMSG: {dep}\n");
        assert_eq!(
            s.matches(&marker).count(),
            1,
            "{dep} appears {} times in\n{s}",
            s.matches(&marker).count()
        );
    }
    assert!(s.starts_with(
        section(include_str!("../msg/PushResult.msg"), 0)
            .lines()
            .next()
            .unwrap()
    ));
    assert_eq!(
        nerfpush_msgs::Pose2D::schema_text(),
        "float64 x\nfloat64 y\nfloat64 theta\n"
    );
}

#[test]
fn quaternion_default_is_identity_as_in_msg_file() {
    let q = nerfpush_msgs::Quaternion::default();
    assert_eq!((q.x, q.y, q.z, q.w), (0.0, 0.0, 0.0, 1.0));
    let spec = parse_msg(
        nerfpush_msgs::Quaternion::type_info().definition,
        "geometry_msgs",
    )
    .unwrap();
    assert_eq!(spec.fields[3].default.as_deref(), Some("1"));
}

#[test]
fn validation_names_the_bad_field() {
    use nerfpush_msgs::{PoseStamped, Validate};
    let mut p = PoseStamped::default();
    assert!(p.validate().is_ok());
    p.pose.position.y = f64::NAN;
    assert_eq!(p.validate().unwrap_err().field, "pose.position.y");
    let j = nerfpush_msgs::JointState {
        position: vec![0.0, f64::INFINITY],
        ..Default::default()
    };
    assert_eq!(j.validate().unwrap_err().field, "position[1]");
    // In a sequence of messages: the failing element's index and its field's path.
    let mut batch = nerfpush_msgs::PredictBatchRequest {
        states: vec![nerfpush_msgs::Pose2D::default(); 5],
        actions: vec![Default::default(); 5],
        ..Default::default()
    };
    assert!(batch.validate().is_ok());
    batch.states[3].theta = f64::NAN;
    batch.actions[4].theta = f64::NEG_INFINITY;
    let e = batch.validate().unwrap_err();
    assert_eq!(
        (e.field.as_str(), e.value.is_nan()),
        ("states[3].theta", true)
    );
}

//! The graph's new nodes started as a user starts them: action_sampler grounding requests on a
//! NeRF of the cube, nerfpush collect recording pushes through real nodes, training from its
//! bags, and the dynamics node serving /dynamics/predict.
mod common;
use common::{run, small_cube_nerf, start};
use graph::service::PREDICT_BATCH;
use graph::topics::{OBJECT_POSE2D, PUSH_REQUEST, PUSH_RESULT};
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerfpush_msgs::{
    Pose2D, PredictBatchRequest, PredictBatchResponse, PushAction, PushRequest, PushResult,
};
use std::time::{Duration, Instant};

fn node(domain: u16, name: &str) -> GraphNode {
    GraphNode::with_context(
        DdsSettings {
            domain_id: domain,
            range: DiscoveryRange::Localhost,
        }
        .context()
        .unwrap(),
        name,
        &NodeConfig::default(),
    )
    .unwrap()
}

#[test]
fn the_sampler_grounds_requests_on_the_nerf_and_refuses_bad_ones() {
    let model = small_cube_nerf();
    let lease = graph::DomainLease::for_test();
    let d = lease.id();
    let _sim = start(
        "panda_sim",
        &["--object", "cube", "--real-time-factor", "0"],
        d,
    );
    let _srv = start("surface_server", &["--model", model.to_str().unwrap()], d);
    let _smp = start("action_sampler", &["--push-z", "0.05"], d);
    let mut n = node(d, "test_planner");
    let requests = n.publisher::<PushRequest>(PUSH_REQUEST).unwrap();
    let mut results = n.subscription::<PushResult>(PUSH_RESULT).unwrap();
    let mut poses = n.subscription::<Pose2D>(OBJECT_POSE2D).unwrap();
    let (pose, _) = poses
        .recv_timeout(Duration::from_secs(60))
        .expect("no /object/pose2d");
    assert!(graph::node::wait_for_subscribers(
        &n,
        &requests,
        1,
        Duration::from_secs(30)
    ));
    let request = |id: u64, action: PushAction, pose: &Pose2D| PushRequest {
        push_id: id,
        source: "test".into(),
        action,
        object_pose: pose.clone(),
        ..Default::default()
    };
    let wait_result = |results: &mut graph::TypedSubscription<PushResult>, id: u64| -> PushResult {
        let deadline = Instant::now() + Duration::from_secs(90);
        while Instant::now() < deadline {
            if let Some((r, _)) = results.recv_timeout(Duration::from_millis(200)) {
                if r.push_id == id {
                    return r;
                }
            }
        }
        panic!("no result for push {id}");
    };
    // The sampler asks surface_server for the contour and slices at start; until then it refuses.
    let mut ok = None;
    for attempt in 0..60 {
        requests
            .publish(request(
                100 + attempt,
                PushAction {
                    phi: std::f64::consts::PI,
                    theta: 0.0,
                    length_fraction: 0.5,
                },
                &pose,
            ))
            .unwrap();
        let r = wait_result(&mut results, 100 + attempt);
        if r.outcome == PushResult::OUTCOME_REFUSED && r.reason.contains("no contour") {
            std::thread::sleep(Duration::from_millis(500));
            continue;
        }
        ok = Some(r);
        break;
    }
    let r = ok.expect("the sampler never had a contour");
    assert_eq!(r.outcome, PushResult::OUTCOME_OK, "{}", r.reason);
    // phi = pi: the contour point on the cube's -x face, pushed at the centre (+x), 5 cm.
    let c = &r.command;
    assert!(
        (c.contact_point.x - (pose.x - 0.05)).abs() < 0.006
            && (c.contact_point.y - pose.y).abs() < 0.006,
        "{c:?}"
    );
    assert!(
        c.direction.abs() < 0.05 && (c.length_m - 0.05).abs() < 1e-9,
        "{c:?}"
    );
    let moved = r.pose_after.x - r.pose_before.x;
    assert!((0.02..0.05).contains(&moved), "moved {moved}");

    let now = r.pose_after.clone();
    requests
        .publish(request(
            200,
            PushAction {
                phi: 0.0,
                theta: 2.0,
                length_fraction: 0.5,
            },
            &now,
        ))
        .unwrap();
    let bad = wait_result(&mut results, 200);
    assert!(
        bad.outcome == PushResult::OUTCOME_REFUSED && bad.reason.contains("theta"),
        "{bad:?}"
    );
    requests
        .publish(request(
            201,
            PushAction {
                phi: f64::NAN,
                theta: 0.0,
                length_fraction: 0.5,
            },
            &now,
        ))
        .unwrap();
    let nan = wait_result(&mut results, 201);
    assert!(
        nan.outcome == PushResult::OUTCOME_REFUSED && nan.reason.contains("invalid request"),
        "{nan:?}"
    );
    let stale = Pose2D::new(now.x + 0.1, now.y, now.theta);
    requests
        .publish(request(
            202,
            PushAction {
                phi: 0.0,
                theta: 0.0,
                length_fraction: 0.5,
            },
            &stale,
        ))
        .unwrap();
    let old = wait_result(&mut results, 202);
    assert!(
        old.outcome == PushResult::OUTCOME_REFUSED && old.reason.contains("stale"),
        "{old:?}"
    );
    // And it still serves.
    requests
        .publish(request(
            203,
            PushAction {
                phi: 0.0,
                theta: 0.0,
                length_fraction: 0.3,
            },
            &now,
        ))
        .unwrap();
    let again = wait_result(&mut results, 203);
    assert_eq!(again.outcome, PushResult::OUTCOME_OK, "{}", again.reason);
}

#[test]
fn collect_records_pushes_training_reads_them_and_the_dynamics_node_serves() {
    let model = small_cube_nerf();
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("pushes");
    // The collection's own domain and its two workers' (base + k).
    let lease = graph::DomainLease::block_for_test(2);
    let d = lease.id();
    let out = run(
        &[
            "collect",
            "--object",
            "cube",
            "--pushes",
            "24",
            "--workers",
            "2",
            "--trajectory-length",
            "4",
            "--model",
            model.to_str().unwrap(),
            "--out",
            bag.to_str().unwrap(),
            "--domain-base",
            &d.to_string(),
            "--json",
        ],
        d,
    );
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    eprintln!("collect: {r}");
    assert!(r["pushes"].as_u64().unwrap() >= 24, "{r}");
    assert_eq!(r["stopped_by"], "push count");
    // The rate is over the time the pushes took, not the 3 s wait for pushes under way after.
    let (wall, collecting) = (
        r["wall_s"].as_f64().unwrap(),
        r["collecting_s"].as_f64().unwrap(),
    );
    assert!(collecting > 0.0 && collecting < wall - 2.0, "{r}");
    let rate = r["pushes"].as_f64().unwrap() / collecting;
    assert!(
        (r["pushes_per_s"].as_f64().unwrap() - rate).abs() < 1e-9 * rate,
        "{r}"
    );
    for k in 0..2 {
        assert!(
            bag.join(format!("worker_{k}/metadata.yaml")).exists(),
            "worker {k} wrote no bag"
        );
    }
    // A trajectory of 4 pushes: a reset every 4 pushes, so more than one trajectory per worker.
    let (ts, summary) = dynamics::data::load(std::slice::from_ref(&bag)).unwrap();
    assert!(summary.trajectories >= 4 && ts.len() >= 20, "{summary:?}");
    assert!(
        summary
            .r_g
            .is_some_and(|r| (r - (0.02f64 / 12.0).sqrt()).abs() < 0.01),
        "r_g from the NeRF contour: {summary:?}"
    );

    let m = dir.path().join("absolute");
    let fit: serde_json::Value = serde_json::from_str(
        run(
            &[
                "dynamics",
                "train",
                "--bag",
                bag.to_str().unwrap(),
                "--model",
                "absolute",
                "--epochs",
                "30",
                "--out",
                m.to_str().unwrap(),
                "--json",
            ],
            d,
        )
        .trim(),
    )
    .unwrap();
    assert!(
        fit["train_loss"].as_f64().unwrap().is_finite() && m.join("loss.png").exists(),
        "{fit}"
    );

    let _dyn = start("dynamics", &["--model", m.to_str().unwrap()], d);
    let mut n = node(d, "test_dynamics_client");
    let client = n
        .client::<PredictBatchRequest, PredictBatchResponse>(PREDICT_BATCH)
        .unwrap();
    let state = Pose2D::new(0.5, 0.0, 0.3);
    let push = PushAction {
        phi: std::f64::consts::PI,
        theta: 0.0,
        length_fraction: 1.0,
    };
    let req = PredictBatchRequest {
        model: String::new(),
        states: vec![state.clone(); 1000],
        actions: vec![push.clone(); 1000],
        ..Default::default()
    };
    let resp = client.call(&n, req, Duration::from_secs(60)).unwrap();
    assert!(resp.success, "{}", resp.message);
    assert_eq!(resp.next_states.len(), 1000);
    assert!(
        resp.next_states.iter().all(|s| s == &resp.next_states[0]),
        "the same input, the same prediction"
    );
    let bad = client
        .call(
            &n,
            PredictBatchRequest {
                model: "residual".into(),
                states: vec![state.clone()],
                actions: vec![push.clone()],
                ..Default::default()
            },
            Duration::from_secs(30),
        )
        .unwrap();
    assert!(
        !bad.success && bad.message.contains("no residual model"),
        "{}",
        bad.message
    );
    let nan = client
        .call(
            &n,
            PredictBatchRequest {
                model: String::new(),
                states: vec![Pose2D::new(f64::NAN, 0.0, 0.0)],
                actions: vec![push.clone()],
                ..Default::default()
            },
            Duration::from_secs(30),
        )
        .unwrap();
    assert!(
        !nan.success && nan.message.contains("invalid"),
        "{}",
        nan.message
    );
    let uneven = client
        .call(
            &n,
            PredictBatchRequest {
                model: String::new(),
                states: vec![state.clone(); 2],
                actions: vec![push.clone()],
                ..Default::default()
            },
            Duration::from_secs(30),
        )
        .unwrap();
    assert!(
        !uneven.success && uneven.message.contains("2 states but 1 actions"),
        "{}",
        uneven.message
    );
    // No states: the actions from the origin, as if each had the identity pose.
    let from_origin = |states: Vec<Pose2D>| {
        client
            .call(
                &n,
                PredictBatchRequest {
                    states,
                    actions: vec![push.clone(); 3],
                    ..Default::default()
                },
                Duration::from_secs(30),
            )
            .unwrap()
    };
    let (none, identity) = (
        from_origin(Vec::new()),
        from_origin(vec![Pose2D::new(0.0, 0.0, 0.0); 3]),
    );
    assert!(none.success, "{}", none.message);
    assert_eq!(none.next_states.len(), 3);
    assert_eq!(none.next_states, identity.next_states);
}

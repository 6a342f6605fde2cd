//! The action and service helpers over DDS: a server node and a client node on two contexts of
//! one domain, as two processes would be.
use graph::action::{ActionRequest, GoalEnd, PUSH_TO_GOAL};
use graph::service::GET_SURFACE;
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerfpush_msgs::{
    GetSurfaceRequest, GetSurfaceResponse, Point32, Pose2D, PushToGoalFeedback, PushToGoalGoal,
    PushToGoalResult, Time,
};
use ros2_client::action::GoalStatusEnum;
use ros2_client::action_msgs::CancelGoalResponseEnum;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn node(domain: u16, name: &str) -> GraphNode {
    let ctx = DdsSettings {
        domain_id: domain,
        range: DiscoveryRange::Localhost,
    }
    .context()
    .unwrap();
    GraphNode::with_context(ctx, name, &NodeConfig::default()).unwrap()
}

const T: Duration = Duration::from_secs(30);

/// The server: accepts goals with max_pushes > 0 (rejects the others), sends one feedback per
/// goal, succeeds goals whose x is positive at once, and keeps the others running until they
/// are canceled.
fn serve(domain: u16, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut n = node(domain, "test_action_server");
        let mut server = n
            .action_server::<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>(PUSH_TO_GOAL)
            .unwrap();
        while !stop.load(Ordering::Relaxed) {
            for req in server.poll() {
                match req {
                    ActionRequest::Goal { id, goal } if goal.max_pushes == 0 => {
                        server.reject(&id, Time::default()).unwrap()
                    }
                    ActionRequest::Goal { id, goal } => {
                        server.accept(&id, Time::from_secs_f64(1.0)).unwrap();
                        server
                            .feedback(
                                &id,
                                PushToGoalFeedback {
                                    pose: goal.goal.clone(),
                                    pushes_used: 1,
                                    ..Default::default()
                                },
                            )
                            .unwrap();
                        if goal.goal.x > 0.0 {
                            let result = PushToGoalResult {
                                state: 2,
                                reason: "there".into(),
                                final_pose: goal.goal,
                                pushes_used: 1,
                                ..Default::default()
                            };
                            server.finish(&id, GoalEnd::Succeeded, result).unwrap();
                        }
                    }
                    ActionRequest::Cancel { id } => {
                        assert_eq!(server.status(&id), Some(GoalStatusEnum::Canceling));
                        server
                            .finish(
                                &id,
                                GoalEnd::Canceled,
                                PushToGoalResult {
                                    reason: "canceled".into(),
                                    ..Default::default()
                                },
                            )
                            .unwrap();
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    })
}

#[test]
fn goals_are_accepted_rejected_canceled_and_their_results_fetched() {
    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let stop = Arc::new(AtomicBool::new(false));
    let server = serve(domain, Arc::clone(&stop));
    let mut n = node(domain, "test_action_client");
    let client = n
        .action_client::<PushToGoalGoal, PushToGoalResult, PushToGoalFeedback>(PUSH_TO_GOAL)
        .unwrap();
    assert!(client.wait_for_server(&n, T), "no action server");
    // Let the server's writers match our readers too.
    std::thread::sleep(Duration::from_millis(500));

    let goal = |x: f64, max_pushes: u32| PushToGoalGoal {
        goal: Pose2D::new(x, 0.1, 0.2),
        max_pushes,
        ..Default::default()
    };
    let (id, accepted) = client.send_goal(&n, goal(0.5, 30), T).unwrap();
    assert!(accepted);
    let (status, result) = client.result(id, T).unwrap();
    assert_eq!(status, GoalStatusEnum::Succeeded);
    assert_eq!(
        (
            result.reason.as_str(),
            result.final_pose.x,
            result.pushes_used
        ),
        ("there", 0.5, 1)
    );
    let mut feedback = None;
    for _ in 0..500 {
        feedback = feedback.or_else(|| client.feedback(id));
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(
        feedback.map(|f| f.pose.x),
        Some(0.5),
        "no feedback for the goal"
    );
    // A result asked for again after the goal ended is the same.
    assert_eq!(client.result(id, T).unwrap().0, GoalStatusEnum::Succeeded);

    let (_, accepted) = client.send_goal(&n, goal(0.5, 0), T).unwrap();
    assert!(!accepted, "a goal with no pushes is rejected");

    // A goal that runs until it is canceled.
    let (id, accepted) = client.send_goal(&n, goal(-0.5, 30), T).unwrap();
    assert!(accepted);
    let c = client.cancel(id, T).unwrap();
    assert_eq!(c.return_code, CancelGoalResponseEnum::None);
    assert_eq!(
        c.goals_canceling
            .iter()
            .map(|g| g.goal_id)
            .collect::<Vec<_>>(),
        vec![id]
    );
    let (status, result) = client.result(id, T).unwrap();
    assert_eq!(
        (status, result.reason.as_str()),
        (GoalStatusEnum::Canceled, "canceled")
    );
    let again = client.cancel(id, T).unwrap();
    assert_eq!(again.return_code, CancelGoalResponseEnum::GoalTerminated);
    let unknown = client
        .cancel(ros2_client::action::GoalId::new_random(), T)
        .unwrap();
    assert_eq!(unknown.return_code, CancelGoalResponseEnum::UnknownGoal);
    let (status, _) = client
        .result(ros2_client::action::GoalId::new_random(), T)
        .unwrap();
    assert_eq!(status, GoalStatusEnum::Unknown);

    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// A `GET_SURFACE` server until `stop`: answers "z {z}" and `points` contour points
/// (i, -i, z).
fn serve_surface(domain: u16, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut n = node(domain, "test_service_server");
        let server = n
            .server::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE)
            .unwrap();
        while !stop.load(Ordering::Relaxed) {
            if let Ok(Some((id, req))) = server.receive_request() {
                let mut resp = GetSurfaceResponse {
                    success: true,
                    message: format!("z {}", req.z),
                    ..Default::default()
                };
                resp.contour.polygon.points = (0..req.points)
                    .map(|i| Point32 {
                        x: i as f32,
                        y: -(i as f32),
                        z: req.z as f32,
                    })
                    .collect();
                server.send_response(id, resp).unwrap();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    })
}

#[test]
fn a_typed_service_serves_a_typed_client() {
    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let stop = Arc::new(AtomicBool::new(false));
    let server = serve_surface(domain, Arc::clone(&stop));
    let mut n = node(domain, "test_service_client");
    let client = n
        .client::<GetSurfaceRequest, GetSurfaceResponse>(GET_SURFACE)
        .unwrap();
    for z in [0.01, 0.02, 0.03] {
        let resp = client
            .call(
                &n,
                GetSurfaceRequest {
                    z,
                    tau: 1.0,
                    resolution: 64,
                    points: 8,
                },
                T,
            )
            .unwrap();
        assert_eq!(resp.message, format!("z {z}"));
    }
    // A reply bigger than a datagram goes as DATA_FRAGs, each with the request's identity in its
    // inline QoS (RustDDS 0.15.1 wrote a byte too many there, and the reply never arrived: see
    // vendor/rustdds/NERFPUSH_PATCH.md).
    let resp = client
        .call(
            &n,
            GetSurfaceRequest {
                z: 0.5,
                tau: 1.0,
                resolution: 64,
                points: 20_000,
            },
            T,
        )
        .unwrap();
    assert_eq!(resp.contour.polygon.points.len(), 20_000);
    assert!(resp
        .contour
        .polygon
        .points
        .iter()
        .enumerate()
        .all(|(i, p)| p.x == i as f32 && p.y == -(i as f32) && p.z == 0.5));
    // The types are checked against the table.
    assert!(n
        .client::<GetSurfaceRequest, GetSurfaceResponse>(graph::service::PREDICT_BATCH)
        .is_err());
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// A request can reach a server before the server has discovered the client's response
/// reader (on a loaded machine, or when the request is taken the moment its writer matches):
/// the server must wait for that reader, or its volatile response goes to no one. Here the
/// client's participant sends its request and only creates its response reader 200 ms later.
#[test]
fn a_response_waits_for_the_clients_response_reader() {
    use rustdds::{
        CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipantBuilder, QosPolicies,
        TopicKind,
    };
    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let stop = Arc::new(AtomicBool::new(false));
    let server = serve_surface(domain, Arc::clone(&stop));

    // The client, by hand: a request writer now, its response reader later.
    let dp = DomainParticipantBuilder::new(domain)
        .with_only_networks([std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)])
        .build()
        .unwrap();
    let qos: QosPolicies = graph::qos::default_qos().into();
    let topic = |name: &str, ty: &str| {
        dp.create_topic(
            name.to_string(),
            format!("nerfpush_msgs::srv::dds_::GetSurface_{ty}_"),
            &qos,
            TopicKind::NoKey,
        )
        .unwrap()
    };
    let requests = dp
        .create_publisher(&qos)
        .unwrap()
        .create_datawriter_no_key::<GetSurfaceRequest, CDRSerializerAdapter<GetSurfaceRequest>>(
            &topic("rq/surface/get_surfaceRequest", "Request"),
            None,
        )
        .unwrap();
    assert!(
        requests
            .matched_readers()
            .wait_for(|_| true, Duration::from_secs(20)),
        "the server's request reader did not match in 20 s"
    );
    requests
        .write(
            GetSurfaceRequest {
                z: 0.25,
                tau: 1.0,
                resolution: 64,
                points: 8,
            },
            None,
        )
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let mut responses = dp
        .create_subscriber(&qos)
        .unwrap()
        .create_datareader_no_key::<GetSurfaceResponse, CDRDeserializerAdapter<GetSurfaceResponse>>(
            &topic("rr/surface/get_surfaceReply", "Response"),
            None,
        )
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    let answer = loop {
        if let Ok(Some(s)) = responses.take_next_sample() {
            break Some(s.into_value());
        }
        if std::time::Instant::now() > deadline {
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    let answer = answer.expect("the response never reached the late response reader");
    assert!(answer.success);
    assert_eq!(answer.message, "z 0.25");
    assert_eq!(answer.contour.polygon.points.len(), 8);
}

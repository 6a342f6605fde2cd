//! The surface_server binary on DDS: /surface/get_surface answers and refuses, /surface/contour is
//! latched. The model is an untrained one, whose density starts at e^bias everywhere (the whole NeRF
//! box is "inside"), so the contour is known: the box's (x, y) window.
use candle_core::Device;
use graph::process::ChildGuard;
use graph::topics::SURFACE_CONTOUR;
use graph::{DdsSettings, DiscoveryRange, GraphNode, NodeConfig};
use nerf::camera::FrameMap;
use nerf::{ModelConfig, Nerf, NerfConfig, Sidecar};
use nerfpush_msgs::{GetSurfaceRequest, GetSurfaceResponse, PolygonStamped};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn node_answers_get_surface_and_latches_the_contour() {
    let dir = tempfile::tempdir().unwrap();
    let config = NerfConfig {
        model: ModelConfig {
            log2_table_size: 12,
            levels: 8,
            max_resolution: 64,
            grid_resolution: 16,
            ..Default::default()
        },
        ..Default::default()
    };
    let frame = FrameMap {
        object: Some("box".into()),
        scale: 10.0,
        offset_m: [0.0; 3],
        com_height_m: 0.1,
        aabb: [[-1.0; 3], [1.0; 3]],
        bound_radius: None,
    };
    let nerf = Nerf::new(
        config.model.clone(),
        frame.clone(),
        config.train.seed,
        &Device::Cpu,
    )
    .unwrap();
    let sidecar = Sidecar {
        format: "nerfpush-ngp-1".into(),
        config,
        frame,
        dataset: "none".into(),
        train_seconds: 0.0,
        steps: 0,
        log: vec![],
    };
    let model = dir.path().join("model");
    nerf.save(&model, &sidecar).unwrap();

    let lease = graph::DomainLease::for_test();
    let domain = lease.id();
    let _server = ChildGuard::new(
        Command::new(env!("CARGO_BIN_EXE_surface_server"))
            .args([
                "--model",
                model.to_str().unwrap(),
                "--z",
                "0.1",
                "--points",
                "16",
            ])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .spawn()
            .unwrap(),
    );
    let ctx = DdsSettings {
        domain_id: domain,
        range: DiscoveryRange::Localhost,
    }
    .context()
    .unwrap();
    let mut node = GraphNode::with_context(ctx, "test_client", &NodeConfig::default()).unwrap();
    // A late subscriber still gets the contour published at start.
    let mut contour = node
        .subscription::<PolygonStamped>(SURFACE_CONTOUR)
        .unwrap();
    let (c, _) = contour
        .recv_timeout(Duration::from_secs(60))
        .expect("no latched /surface/contour");
    assert_eq!(c.polygon.points.len(), 16);
    assert_eq!(c.header.frame_id, "object");

    let client = node
        .client::<GetSurfaceRequest, GetSurfaceResponse>(graph::service::GET_SURFACE)
        .unwrap();
    let call = |req: GetSurfaceRequest| -> GetSurfaceResponse {
        client.call(&node, req, Duration::from_secs(60)).unwrap()
    };

    let ok = call(GetSurfaceRequest {
        z: 0.1,
        tau: 1.0,
        resolution: 64,
        points: 24,
    });
    assert!(ok.success, "{}", ok.message);
    assert_eq!(ok.contour.polygon.points.len(), 24);
    // The window is 0.2 m a side; the contour runs half a cell inside it.
    assert!(
        (ok.width_m - 0.2).abs() < 0.2 / 64.0 + 1e-6
            && (ok.length_m - 0.2).abs() < 0.2 / 64.0 + 1e-6,
        "{ok:?}"
    );
    assert!((ok.r_g - ((ok.width_m.powi(2) + ok.length_m.powi(2)) / 12.0).sqrt()).abs() < 1e-12);
    assert_eq!(ok.components, 1);

    let bad = call(GetSurfaceRequest {
        z: 2.0,
        tau: 1.0,
        resolution: 64,
        points: 24,
    });
    assert!(
        !bad.success && bad.message.contains("outside"),
        "{}",
        bad.message
    );
    let nan = call(GetSurfaceRequest {
        z: f64::NAN,
        tau: 1.0,
        resolution: 64,
        points: 24,
    });
    assert!(!nan.success, "{}", nan.message);
    let huge = call(GetSurfaceRequest {
        z: 0.1,
        tau: 1e9,
        resolution: 64,
        points: 24,
    });
    assert!(
        !huge.success && huge.message.contains("tau"),
        "{}",
        huge.message
    );
    // Still serving. A query at another height is answered but does not replace the latched
    // contour; one at the node's own height does.
    let other = call(GetSurfaceRequest {
        z: 0.12,
        tau: 1.0,
        resolution: 32,
        points: 8,
    });
    assert!(other.success, "{}", other.message);
    let published = |contour: &mut graph::TypedSubscription<PolygonStamped>, want: usize| {
        let deadline = Instant::now() + Duration::from_secs(3);
        let mut seen = Vec::new();
        while Instant::now() < deadline {
            if let Some((c, _)) = contour.recv_timeout(Duration::from_millis(200)) {
                seen.push(c.polygon.points.len());
                if seen.last() == Some(&want) {
                    break;
                }
            }
        }
        seen
    };
    assert!(
        !published(&mut contour, 8).contains(&8),
        "a query at another height replaced /surface/contour"
    );
    let own = call(GetSurfaceRequest {
        z: 0.1,
        tau: 1.0,
        resolution: 32,
        points: 12,
    });
    assert!(own.success, "{}", own.message);
    assert_eq!(
        published(&mut contour, 12).last(),
        Some(&12),
        "the contour of a query at the node's height is published"
    );
}

//! End to end on a cube: render a dataset from the mesh, train a small NeRF briefly, and check the
//! slice against the mesh's exact cross-section; then the model's round trip and the bad inputs.
use candle_core::Device;
use nerf::dataset::Dataset;
use nerf::mesh::ColoredMesh;
use nerf::render::{self, RenderOptions};
use nerf::{eval, surface};
use nerf::{ModelConfig, Nerf, NerfConfig, TrainConfig};
use nerfpush_msgs::{GetSurfaceRequest, Time};
use surface_server::node;

const SIDE: f64 = 0.1;
const COM: f64 = 0.05;

#[test]
fn a_small_cube_nerf_slices_like_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("cube");
    let mesh = ColoredMesh::cuboid([SIDE; 3], [0.8, 0.3, 0.2]);
    let frame = render::frame_for(&mesh, "cube", COM);
    let opt = RenderOptions {
        train_views: 60,
        val_views: 2,
        test_views: 3,
        size: 128,
        supersample: 2,
        ..Default::default()
    };
    render::write_dataset(&mesh, &frame, &data, &opt).unwrap();
    let train = Dataset::load(&data, "train").unwrap();
    assert_eq!(train.images.len(), 60);
    assert_eq!(
        train.frame, frame,
        "the frame mapping travels with the data"
    );

    // Short for CI. The tau = 1 boundary lies a pixel or two outside the faces after a few hundred
    // steps, so the images are 128 px (at 64 px the IoU is about 0.84).
    let model = ModelConfig {
        log2_table_size: 14,
        max_resolution: 256,
        ..Default::default()
    };
    let settings = TrainConfig {
        steps: 600,
        max_seconds: 900.0,
        target_samples: 1 << 13,
        ..Default::default()
    };
    let (model, sidecar) = nerf::train(&train, model, settings, &Device::Cpu, |_| {}).unwrap();
    let first = sidecar.log.first().unwrap().loss;
    let last = sidecar.log.last().unwrap().loss;
    assert!(last < first / 4.0, "the loss fell from {first} to {last}");

    // Mid-height of the cube: a 10 cm square.
    let z = COM;
    let slice = surface::slice(&model, z, 128).unwrap();
    let s = surface::extract(&slice, 1.0, 64).unwrap();
    let m = eval::compare(&slice, 1.0, &s.loops, &mesh, frame.world_z_to_object(z));
    eprintln!(
        "cube: {m:?}, extents {:?}, {} steps in {:.1} s",
        s.extents_m, sidecar.steps, sidecar.train_seconds
    );
    // Measured: IoU 0.962 and Hausdorff 2.9 mm (before the alpha loss and silhouette rays, IoU 0.9
    // was the bar).
    assert!(m.iou >= 0.95, "IoU {}", m.iou);
    assert!(m.hausdorff_mm <= 4.0, "Hausdorff {} mm", m.hausdorff_mm);
    for e in s.extents_m {
        assert!((e - SIDE).abs() < 0.008, "extents {:?}", s.extents_m);
    }

    // The body from the slices, as action_sampler builds it: the centre of mass within 5 mm of
    // the mesh's, and the footprint (the slice 3 mm above the table) like the mesh's section.
    let slices: Vec<planar::Slice> = (0..21)
        .map(|k| 0.003 + 0.005 * k as f64)
        .map(|z| {
            let sl = surface::slice(&model, z, 128).unwrap();
            let loops = surface::extract(&sl, 1.0, 64)
                .map(|s| s.loops)
                .unwrap_or_default()
                .into_iter()
                .filter_map(|l| planar::Contour::new(l).ok())
                .collect();
            planar::Slice { z_m: z, loops }
        })
        .collect();
    let body = planar::Body::from_slices(&slices).unwrap();
    let com_err = (body.com[0].powi(2) + body.com[1].powi(2) + (body.com[2] - COM).powi(2)).sqrt();
    let foot = surface::slice(&model, 0.003, 128).unwrap();
    let fs = surface::extract(&foot, 1.0, 64).unwrap();
    let fm = eval::compare(&foot, 1.0, &fs.loops, &mesh, frame.world_z_to_object(0.003));
    eprintln!(
        "cube body: COM {:?} ({:.1} mm off), footprint IoU {:.3}, support edge +x {:.1} mm",
        body.com,
        com_err * 1e3,
        fm.iou,
        body.support_distance(0.0) * 1e3
    );
    assert!(com_err < 0.005, "COM {:?}", body.com);
    assert!(fm.iou >= 0.85, "footprint IoU {}", fm.iou);
    for k in 0..4 {
        let d = body.support_distance(k as f64 * std::f64::consts::FRAC_PI_2);
        assert!((d - SIDE / 2.0).abs() < 0.005, "support edge {d} m");
    }

    // Saved and loaded, the model answers the same.
    let model_dir = dir.path().join("model");
    model.save(&model_dir, &sidecar).unwrap();
    let (back, side2) = Nerf::load(&model_dir, &Device::Cpu).unwrap();
    assert_eq!(side2.steps, sidecar.steps);
    let pts = [0.0f32, 0.0, 0.0, 0.5, 0.2, -0.3];
    assert_eq!(model.density(&pts).unwrap(), back.density(&pts).unwrap());

    // The service logic: a good query, an empty one above the cube, and refused numbers.
    let ok = node::answer(
        &back,
        &GetSurfaceRequest {
            z,
            tau: 1.0,
            resolution: 64,
            points: 32,
        },
        Time::default(),
    );
    assert!(ok.success, "{}", ok.message);
    assert_eq!(ok.contour.polygon.points.len(), 32);
    assert_eq!(ok.contour.header.frame_id, "object");
    assert!(
        (ok.width_m - SIDE).abs() < 0.02
            && (ok.r_g - (2.0 * SIDE * SIDE / 12.0).sqrt()).abs() < 0.01,
        "{ok:?}"
    );
    let (_, top) = frame.world_z_range();
    let above = node::answer(
        &back,
        &GetSurfaceRequest {
            z: top - 0.005,
            tau: 1.0,
            resolution: 64,
            points: 32,
        },
        Time::default(),
    );
    assert!(
        !above.success && above.message.contains("empty surface"),
        "{}",
        above.message
    );
    for (req, what) in [
        (
            GetSurfaceRequest {
                z: f64::NAN,
                tau: 1.0,
                resolution: 64,
                points: 32,
            },
            "z",
        ),
        (
            GetSurfaceRequest {
                z: 5.0,
                tau: 1.0,
                resolution: 64,
                points: 32,
            },
            "outside",
        ),
        (
            GetSurfaceRequest {
                z,
                tau: -1.0,
                resolution: 64,
                points: 32,
            },
            "tau",
        ),
        (
            GetSurfaceRequest {
                z,
                tau: f64::INFINITY,
                resolution: 64,
                points: 32,
            },
            "tau",
        ),
        (
            GetSurfaceRequest {
                z,
                tau: 1.0,
                resolution: 0,
                points: 32,
            },
            "resolution",
        ),
        (
            GetSurfaceRequest {
                z,
                tau: 1.0,
                resolution: 64,
                points: 0,
            },
            "points",
        ),
    ] {
        let r = node::answer(&back, &req, Time::default());
        assert!(
            !r.success && r.message.contains(what),
            "{req:?}: {}",
            r.message
        );
    }
}

#[test]
fn missing_and_corrupt_inputs_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = format!(
        "{:#}",
        Dataset::load(&dir.path().join("nowhere"), "train")
            .err()
            .unwrap()
    );
    assert!(err.contains("transforms_train.json"), "{err}");

    std::fs::write(dir.path().join("transforms_train.json"), r#"{"camera_angle_x": 0.7, "frames": [{"file_path": "./train/r_0", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]}"#)
        .unwrap();
    let err = format!("{:#}", Dataset::load(dir.path(), "train").err().unwrap());
    assert!(err.contains("r_0.png"), "{err}");
    std::fs::write(
        dir.path().join("transforms_train.json"),
        r#"{"frames": "no"}"#,
    )
    .unwrap();
    let err = format!("{:#}", Dataset::load(dir.path(), "train").err().unwrap());
    assert!(err.contains("frames"), "{err}");
    let frame = r#""nerfpush_frame": {"scale": 1.0, "offset_m": [0, 0, 0], "aabb": [[-1, -1, -1], [1, 1, 1]], "bound_radius": -1.0}"#;
    std::fs::write(
        dir.path().join("transforms_train.json"),
        format!(r#"{{"camera_angle_x": 0.7, {frame}, "frames": [{{"file_path": "./train/r_0", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}}]}}"#),
    )
    .unwrap();
    let err = format!("{:#}", Dataset::load(dir.path(), "train").err().unwrap());
    assert!(
        err.contains("transforms_train.json") && err.contains("bound_radius"),
        "{err}"
    );

    // A model: the sidecar missing, then the weights corrupt, then a tensor of the wrong shape.
    let model_dir = dir.path().join("model");
    let err = format!("{:#}", Nerf::load(&model_dir, &Device::Cpu).err().unwrap());
    assert!(err.contains("model.json"), "{err}");
    let small = NerfConfig {
        model: ModelConfig {
            log2_table_size: 10,
            levels: 4,
            max_resolution: 32,
            grid_resolution: 8,
            ..Default::default()
        },
        ..Default::default()
    };
    let nerf = Nerf::new(
        small.model.clone(),
        nerf::camera::FrameMap::nerf_synthetic(),
        small.train.seed,
        &Device::Cpu,
    )
    .unwrap();
    let sidecar = nerf::Sidecar {
        format: "nerfpush-ngp-1".into(),
        config: small.clone(),
        frame: nerf.frame.clone(),
        dataset: "x".into(),
        train_seconds: 0.0,
        steps: 0,
        log: vec![],
    };
    nerf.save(&model_dir, &sidecar).unwrap();
    assert!(Nerf::load(&model_dir, &Device::Cpu).is_ok());
    let weights = model_dir.join("model.safetensors");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let err = format!("{:#}", Nerf::load(&model_dir, &Device::Cpu).err().unwrap());
    assert!(err.contains("model.safetensors"), "{err}");
    let mut other = sidecar.clone();
    other.config.model.log2_table_size = 11;
    std::fs::write(&weights, &bytes).unwrap();
    std::fs::write(
        model_dir.join("model.json"),
        serde_json::to_string(&other).unwrap(),
    )
    .unwrap();
    let err = format!("{:#}", Nerf::load(&model_dir, &Device::Cpu).err().unwrap());
    assert!(err.contains("hash_table"), "{err}");
}

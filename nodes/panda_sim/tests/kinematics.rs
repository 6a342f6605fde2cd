//! Kinematics against the real Panda URDF (from `nerfpush assets`, found in $NERFPUSH_DATA or
//! ./data at the workspace root).
use nalgebra::{Point3, Vector3};
use panda_sim::kinematics::{Chain, IkOptions, PANDA_READY};
use std::path::PathBuf;

fn panda() -> Chain {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let data = std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("data"));
    let urdf = data.join("robots/panda_description/urdf/panda.urdf");
    assert!(
        urdf.exists(),
        "{} missing: run `nerfpush assets` (tests/run does)",
        urdf.display()
    );
    Chain::from_urdf_file(&urdf, "panda_link0", "panda_hand_tcp").unwrap()
}

/// A small deterministic generator (no rand dependency for a test).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn ready_pose_matches_libfranka() {
    let c = panda();
    assert_eq!(c.dof(), 7);
    let t = c.forward(&PANDA_READY);
    // libfranka's O_T_EE in the ready pose: (0.307, 0, 0.487), flange pointing down.
    let p = t.translation.vector;
    assert!((p - Vector3::new(0.307, 0.0, 0.487)).norm() < 2e-3, "{p}");
    assert!((t.rotation * Vector3::z()).angle(&-Vector3::z()) < 1e-6);
}

#[test]
fn jacobian_matches_finite_differences() {
    let c = panda();
    let q: Vec<f64> = PANDA_READY
        .iter()
        .enumerate()
        .map(|(i, v)| v + 0.1 * i as f64)
        .collect();
    let jac = c.jacobian(&q);
    let h = 1e-6;
    for i in 0..7 {
        let mut qp = q.clone();
        qp[i] += h;
        let d = (c.forward(&qp).translation.vector - c.forward(&q).translation.vector) / h;
        for r in 0..3 {
            assert!(
                (jac[(r, i)] - d[r]).abs() < 1e-5,
                "J[{r},{i}] = {} vs {}",
                jac[(r, i)],
                d[r]
            );
        }
    }
}

#[test]
fn ik_reaches_random_workspace_targets_pointing_down_within_limits() {
    let c = panda();
    let mut rng = Lcg(7);
    let mut worst = 0.0f64;
    let mut iters = Vec::new();
    let mut tried = 0;
    while tried < 200 {
        let target = Point3::new(
            0.3 + 0.5 * rng.next(),
            -0.35 + 0.7 * rng.next(),
            0.01 + 0.29 * rng.next(),
        );
        // Pointing straight down, the Panda's tip reaches about 0.78 m from its base axis at table
        // height; the workspace's far corners (0.8, +-0.35) are beyond that.
        if target.x.hypot(target.y) > 0.75 {
            continue;
        }
        tried += 1;
        let sol = c
            .solve_ik(target, None, &PANDA_READY, &IkOptions::default())
            .unwrap_or_else(|e| panic!("{target}: {e}"));
        assert!(c.within_limits(&sol.q));
        let tip = c.forward(&sol.q);
        worst = worst.max((tip.translation.vector - target.coords).norm());
        assert!((tip.rotation * Vector3::z()).angle(&-Vector3::z()) < 1e-3);
        iters.push(sol.iterations);
    }
    assert!(worst < 1e-4, "worst position error {worst} m");
    iters.sort();
    eprintln!(
        "IK iterations: median {}, max {}",
        iters[iters.len() / 2],
        iters.last().unwrap()
    );
}

#[test]
fn reach_pointing_down_at_push_height() {
    // Where the reach ends along +x at z = 0.02 m: the workspace edge x = 0.8 should be inside.
    let c = panda();
    let mut reach = 0.3;
    while reach < 1.0
        && c.solve_ik(
            Point3::new(reach + 0.01, 0.0, 0.02),
            None,
            &PANDA_READY,
            &IkOptions::default(),
        )
        .is_ok()
    {
        reach += 0.01;
    }
    eprintln!("reach along +x at z = 0.02 m: {reach:.2} m");
    assert!(reach >= 0.8, "reach {reach}");
}

#[test]
fn ik_with_fixed_yaw_and_refusals() {
    let c = panda();
    let sol = c
        .solve_ik(
            Point3::new(0.5, 0.1, 0.05),
            Some(0.4),
            &PANDA_READY,
            &IkOptions::default(),
        )
        .unwrap();
    let tip = c.forward(&sol.q);
    let x = tip.rotation * Vector3::x();
    assert!(
        (x.y.atan2(x.x) - 0.4).abs() < 1e-3,
        "yaw {}",
        x.y.atan2(x.x)
    );
    assert!(c
        .solve_ik(
            Point3::new(f64::NAN, 0.0, 0.1),
            None,
            &PANDA_READY,
            &IkOptions::default()
        )
        .is_err());
    // Two metres away is out of reach: an error, not a wrong answer.
    assert!(c
        .solve_ik(
            Point3::new(2.0, 0.0, 0.1),
            None,
            &PANDA_READY,
            &IkOptions::default()
        )
        .is_err());
}

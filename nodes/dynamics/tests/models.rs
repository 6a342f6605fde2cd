//! The models on pushes whose outcome is known in closed form, and on bags written as the
//! recorder writes them.
use dynamics::data::Transition;
use dynamics::model::{ModelKind, Weights};
use dynamics::{train, Predictor, TrainConfig};
use graph::bag::BagWriter;
use nerfpush_msgs::{cdr, Point32, Polygon, PolygonStamped, PushCommand, PushResult, RosMessage};
use planar::{wrap_angle, Pose2, PushAction};
use rand::{Rng, SeedableRng};

/// A push moves the object, in its own frame, away from the contact along the push, as far as
/// 0.8 of the push, and turns it by theta times the length: a smooth law the models can learn.
fn law(before: &Pose2, a: &PushAction) -> Pose2 {
    let dir = a.phi + std::f64::consts::PI + a.theta;
    let d = 0.08 * a.length_fraction;
    before.compose(&Pose2::new(
        d * dir.cos(),
        d * dir.sin(),
        0.4 * a.theta * a.length_fraction,
    ))
}

fn transitions(n: usize, seed: u64) -> Vec<Transition> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let before = Pose2::new(
                rng.random_range(0.3..0.8),
                rng.random_range(-0.35..0.35),
                rng.random_range(-3.1..3.1),
            );
            let action = PushAction::from_unit([rng.random(), rng.random(), rng.random()]);
            Transition {
                trajectory: (0, (k / 10) as u64),
                push_id: k as u64,
                before,
                action,
                after: law(&before, &action),
                tipped: false,
            }
        })
        .collect()
}

fn short() -> TrainConfig {
    TrainConfig {
        epochs: 150,
        batch_size: 64,
        ..TrainConfig::default()
    }
}

#[test]
fn the_absolute_model_learns_a_push_law_and_the_predictor_agrees_with_candle() {
    let ts = transitions(3000, 1);
    let (tr, va) = dynamics::data::split(&ts, 0.2, 1);
    let mut last = None;
    let t = train::train(ModelKind::Absolute, &tr, &va, 0.04, &short(), |e| {
        last = Some(*e)
    })
    .unwrap();
    let (first, end) = (t.curve[0], t.curve.last().unwrap());
    eprintln!(
        "absolute: epoch 1 {first:?}, last {end:?}, {:.1} s",
        t.seconds
    );
    assert_eq!(last.unwrap(), *end);
    assert!(
        end.val_loss < first.val_loss / 20.0,
        "the validation loss fell from {} to {}",
        first.val_loss,
        end.val_loss
    );
    // Pushes of up to 8 cm: within about a millimetre.
    assert!(end.val_loss < 2e-6, "val loss {}", end.val_loss);

    let arch = dynamics::Architecture {
        kind: ModelKind::Absolute,
        hidden: short().hidden,
    };
    let sidecar = sidecar(&arch, &t, 0.04);
    let mut p = Predictor::new(&t.weights, &sidecar);
    let (x, _) = train::raw(ModelKind::Absolute, &va);
    let want = train::candle_outputs(&t.weights, &arch, &t.normalisation, &x, va.len()).unwrap();
    let mut got = vec![0.0f32; va.len() * 3];
    p.forward(&x, va.len(), &mut got);
    let worst = want
        .iter()
        .zip(&got)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "the predictor is {worst} off candle");
    // One-step loss through the predictor, in metres and radians, agrees with the curve's.
    let l = dynamics::eval::mean_loss(&mut p, &va);
    assert!(
        (l - end.val_loss).abs() < 0.05 * end.val_loss + 1e-9,
        "{l} vs {}",
        end.val_loss
    );
}

fn sidecar(
    arch: &dynamics::Architecture,
    t: &train::Trained,
    r_g: f64,
) -> dynamics::model::Sidecar {
    dynamics::model::Sidecar {
        format: dynamics::model::FORMAT.into(),
        architecture: arch.clone(),
        normalisation: t.normalisation.clone(),
        r_g,
        train: short(),
        data: Default::default(),
        train_transitions: 0,
        val_transitions: 0,
        train_seconds: t.seconds,
        curve: t.curve.clone(),
    }
}

#[test]
fn the_residual_model_learns_it_too_and_a_model_round_trips_through_its_files() {
    let ts = transitions(3000, 2);
    let (tr, va) = dynamics::data::split(&ts, 0.2, 2);
    let t = train::train(ModelKind::Residual, &tr, &va, 0.04, &short(), |_| {}).unwrap();
    let end = t.curve.last().unwrap();
    eprintln!("residual: last {end:?}");
    assert!(end.val_loss < 2e-5, "val loss {}", end.val_loss);

    let dir = tempfile::tempdir().unwrap();
    let arch = dynamics::Architecture {
        kind: ModelKind::Residual,
        hidden: short().hidden,
    };
    t.weights
        .save(dir.path(), &sidecar(&arch, &t, 0.04))
        .unwrap();
    let (mut p, side) = Predictor::load(dir.path()).unwrap();
    assert_eq!(side.curve.len(), 150);
    let mut q = Predictor::new(&t.weights, &sidecar(&arch, &t, 0.04));
    let states: Vec<Pose2> = va.iter().map(|t| t.before).collect();
    let actions: Vec<PushAction> = va.iter().map(|t| t.action).collect();
    assert_eq!(p.predict(&states, &actions), q.predict(&states, &actions));

    // Requests answered together, as the node answers those waiting at once: bit for bit the
    // answers of one request at a time, a refused one among them, each model's requests in one
    // pass (the same weights serve as an absolute model too: only equality is tested).
    let absolute = dynamics::Architecture {
        kind: ModelKind::Absolute,
        hidden: short().hidden,
    };
    let mut models = dynamics::node::Models {
        models: vec![
            (ModelKind::Residual, q),
            (
                ModelKind::Absolute,
                Predictor::new(&t.weights, &sidecar(&absolute, &t, 0.04)),
            ),
        ],
        // The absolute model has a tip head (trained on pushes that tip when l > 0.5).
        tips: vec![None, {
            let mut tipping = va.clone();
            tipping
                .iter_mut()
                .for_each(|t| t.tipped = t.action.length_fraction > 0.5);
            let cfg = TrainConfig {
                epochs: 5,
                ..short()
            };
            let stop = std::sync::atomic::AtomicBool::new(false);
            Some(
                dynamics::tip::train_tip(&tipping, &[], &cfg, &stop)
                    .unwrap()
                    .0,
            )
        }],
    };
    let req = |model: &str, from: usize, n: usize| nerfpush_msgs::PredictBatchRequest {
        model: model.into(),
        states: states[from..from + n].iter().map(|s| (*s).into()).collect(),
        actions: actions[from..from + n]
            .iter()
            .map(|a| (*a).into())
            .collect(),
        with_tip_probabilities: true,
    };
    let mut bad = req("", 0, 3);
    bad.states[1].x = f64::NAN;
    let reqs = [
        req("", 0, 37),
        req("absolute", 37, 100),
        bad,
        req("residual", 137, 16),
        req("absolute", 153, 5),
        req("nope", 0, 1),
    ];
    let one_at_a_time: Vec<_> = reqs.iter().map(|r| models.answer(r)).collect();
    let together = models.answer_many(&reqs.iter().collect::<Vec<_>>());
    assert_eq!(together, one_at_a_time);
    assert_eq!(
        together.iter().map(|r| r.success).collect::<Vec<_>>(),
        [true, true, false, true, true, false]
    );
    assert_eq!(together[1].next_states.len(), 100);
    // Tip probabilities where the model has a head, one per pair; none where it has not.
    let tips: Vec<usize> = together.iter().map(|r| r.tip_probabilities.len()).collect();
    assert_eq!(tips, [0, 100, 0, 0, 5, 0]);
    assert!(together[1]
        .tip_probabilities
        .iter()
        .all(|p| (0.0..=1.0).contains(p)));
    // Not asked for, none; without states, the actions from the origin.
    let mut quiet = req("absolute", 37, 100);
    quiet.with_tip_probabilities = false;
    let quiet = models.answer(&quiet);
    assert!(quiet.tip_probabilities.is_empty());
    assert_eq!(quiet.next_states, together[1].next_states);
    let mut no_states = req("absolute", 37, 100);
    no_states.states.clear();
    let mut origin = req("absolute", 37, 100);
    origin.states.fill(Pose2::IDENTITY.into());
    assert_eq!(
        models.answer(&no_states).next_states,
        models.answer(&origin).next_states
    );

    // A model of another shape, another format, or a torn file: errors that name the file.
    let (w, mut s) = Weights::load(dir.path()).unwrap();
    w.save(&dir.path().join("other"), &s).unwrap();
    s.architecture.hidden = vec![100, 100];
    assert!(
        w.save(&dir.path().join("refused"), &s).is_err(),
        "weights of another shape are not saved"
    );
    std::fs::write(
        dir.path().join("other/model.json"),
        serde_json::to_string(&s).unwrap(),
    )
    .unwrap();
    let wrong_shape = Weights::load(&dir.path().join("other"))
        .unwrap_err()
        .to_string();
    assert!(
        wrong_shape.contains("model.safetensors") && wrong_shape.contains("architecture"),
        "{wrong_shape}"
    );
    std::fs::write(dir.path().join("model.safetensors"), b"not tensors").unwrap();
    let torn = Weights::load(dir.path()).unwrap_err().to_string();
    assert!(
        torn.contains("model.safetensors") && torn.contains("safetensors"),
        "{torn}"
    );
    let missing = Weights::load(&dir.path().join("nowhere"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("model.json"), "{missing}");
}

/// A bag as `nerfpush collect` writes it: the contour and the push results of two trajectories.
fn write_bag(dir: &std::path::Path, with_results: bool) {
    let mut bag = BagWriter::create(dir).unwrap();
    let qos = vec![graph::qos::default_qos()];
    let contour = bag
        .add_channel("/surface/contour", PolygonStamped::TYPE_NAME, None, &qos)
        .unwrap();
    let square = PolygonStamped {
        polygon: Polygon {
            points: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
                .iter()
                .map(|p| Point32 {
                    x: p[0],
                    y: p[1],
                    z: 0.0,
                })
                .collect(),
        },
        ..Default::default()
    };
    bag.write(contour, 1, 1, &cdr::to_cdr(&square).unwrap())
        .unwrap();
    if with_results {
        let results = bag
            .add_channel("/push/result", PushResult::TYPE_NAME, None, &qos)
            .unwrap();
        for (k, t) in transitions(200, 3).iter().enumerate() {
            let outcome = if k % 50 == 7 {
                PushResult::OUTCOME_SQUEEZED
            } else if k % 10 == 3 {
                PushResult::OUTCOME_TILTED
            } else {
                PushResult::OUTCOME_OK
            };
            let r = PushResult {
                push_id: k as u64,
                command: PushCommand {
                    push_id: k as u64,
                    action: t.action.into(),
                    trajectory_id: (k / 10) as u64,
                    ..Default::default()
                },
                pose_before: t.before.into(),
                pose_after: t.after.into(),
                outcome,
                ..Default::default()
            };
            bag.write(
                results,
                10 + k as i64,
                10 + k as i64,
                &cdr::to_cdr(&r).unwrap(),
            )
            .unwrap();
        }
    }
    bag.finish().unwrap();
}

#[test]
fn training_reads_bags_and_refuses_ones_without_pushes() {
    let dir = tempfile::tempdir().unwrap();
    write_bag(&dir.path().join("worker_0"), true);
    let (ts, summary) = dynamics::data::load(&[dir.path().to_path_buf()]).unwrap();
    assert_eq!(
        (summary.results, ts.len(), summary.trajectories),
        (200, 196, 20)
    );
    assert_eq!(summary.left_out.get("squeezed"), Some(&4));
    assert_eq!(ts.iter().filter(|t| t.tipped).count(), 20);
    assert!(
        (summary.r_g.unwrap() - (0.02f64 / 12.0).sqrt()).abs() < 1e-6,
        "{summary:?}"
    );

    let out = dir.path().join("model");
    let cfg = TrainConfig {
        epochs: 5,
        ..short()
    };
    let r = dynamics::fit(
        &[dir.path().to_path_buf()],
        ModelKind::Absolute,
        &cfg,
        None,
        &out,
        |_| {},
    )
    .unwrap();
    assert_eq!(r.train_transitions + r.val_transitions, 196);
    assert!(out.join("model.json").exists() && out.join("loss.png").exists());
    // The tip head beside it, trained on the same split, loads with it.
    let (_, tip) = dynamics::TipHead::load(&out).unwrap();
    assert_eq!(tip.train_pushes, r.train_transitions);
    assert!((tip.base_rate - 0.1).abs() < 0.05, "{}", tip.base_rate);
    assert_eq!(r.tip.as_ref().map(|v| v.pushes), Some(r.val_transitions));
    // Leaving the tipped pushes out of the model: 176 of them left, the head still sees all.
    let cfg_out = TrainConfig {
        leave_out_tipped: true,
        ..cfg.clone()
    };
    let out2 = dir.path().join("model_untipped");
    let r2 = dynamics::fit(
        &[dir.path().to_path_buf()],
        ModelKind::Absolute,
        &cfg_out,
        None,
        &out2,
        |_| {},
    )
    .unwrap();
    assert_eq!(r2.train_transitions + r2.val_transitions, 176);
    let (_, tip2) = dynamics::TipHead::load(&out2).unwrap();
    assert_eq!(tip2.train_pushes, r.train_transitions);
    let side2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("model.json")).unwrap()).unwrap();
    assert_eq!(side2["train"]["leave_out_tipped"], true);
    let side1 = std::fs::read_to_string(out.join("model.json")).unwrap();
    assert!(!side1.contains("leave_out_tipped"), "written only when set");
    assert!(r.open_loop.windows == 0 || r.open_loop.pos_mm_mean.is_finite());

    write_bag(&dir.path().join("contour_only"), false);
    let e = dynamics::data::load(&[dir.path().join("contour_only")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no /push/result"), "{e}");
    let e = dynamics::data::load(&[dir.path().join("absent")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not exist"), "{e}");
    let _ = wrap_angle(0.0);
}

/// The fused kernels, AVX-512 and AVX2 + FMA (each where the CPU has it; elsewhere it runs on
/// gemm and says so), give what the gemm one gives, on batches that are and are not a multiple of
/// their tiles (32 and 16 rows).
#[test]
fn the_fused_kernels_and_gemm_agree() {
    use dynamics::predictor::Kernel;
    let ts = transitions(1000, 5);
    let t = train::train(
        ModelKind::Absolute,
        &ts,
        &[],
        0.04,
        &TrainConfig {
            epochs: 3,
            ..short()
        },
        |_| {},
    )
    .unwrap();
    let arch = dynamics::Architecture {
        kind: ModelKind::Absolute,
        hidden: short().hidden,
    };
    let mut p = Predictor::new(&t.weights, &sidecar(&arch, &t, 0.04));
    for n in [1usize, 15, 16, 17, 31, 32, 33, 257, 1000] {
        let (x, _) = train::raw(ModelKind::Absolute, &ts[..n]);
        let mut a = vec![0.0f32; n * 3];
        let mut b = vec![0.0f32; n * 3];
        p.set_kernel(Kernel::Gemm);
        p.forward(&x, n, &mut a);
        for fused in [Kernel::Avx512, Kernel::Avx2] {
            let used = p.set_kernel(fused);
            assert_eq!(
                used == fused,
                fused.supported(),
                "{fused:?} ran as {used:?}"
            );
            p.forward(&x, n, &mut b);
            let worst = a
                .iter()
                .zip(&b)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "{n} rows on {used:?}: {worst} apart");
        }
    }
}

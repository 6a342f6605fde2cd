//! Prediction speed of 10,000 states, each kernel, each size of network: `cargo run --release -p
//! dynamics --example speed`.
use dynamics::model::*;
use dynamics::predictor::Kernel;
use dynamics::Predictor;
use std::time::Instant;

fn main() {
    for hidden in [vec![100usize, 100], vec![100, 100, 100]] {
        let arch = Architecture {
            kind: ModelKind::Absolute,
            hidden: hidden.clone(),
        };
        let layers = arch
            .layers()
            .iter()
            .map(|(i, o)| {
                (
                    (0..i * o).map(|k| ((k % 7) as f32 - 3.0) * 0.01).collect(),
                    vec![0.01; *o],
                )
            })
            .collect();
        let w = Weights { layers };
        let s = Sidecar {
            format: FORMAT.into(),
            architecture: arch,
            normalisation: Normalisation {
                input_mean: vec![0.0; 4],
                input_std: vec![1.0; 4],
                output_mean: [0.0; 3],
                output_std: [1.0; 3],
            },
            r_g: 0.04,
            train: Default::default(),
            data: Default::default(),
            train_transitions: 0,
            val_transitions: 0,
            train_seconds: 0.0,
            curve: vec![],
        };
        let mut p = Predictor::new(&w, &s);
        let n = 10_000;
        let x = vec![0.3f32; n * 4];
        let mut out = vec![0.0f32; n * 3];
        for kernel in [Kernel::Gemm, Kernel::Avx512, Kernel::Avx2] {
            let used = p.set_kernel(kernel);
            let mut times: Vec<f64> = (0..300)
                .map(|_| {
                    let t = Instant::now();
                    p.forward(&x, n, &mut out);
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            times.sort_by(f64::total_cmp);
            println!(
                "hidden {hidden:?}, {used:?}: 10,000 rows median {:.3} ms, p10 {:.3} ms",
                times[150], times[30]
            );
        }
    }
}

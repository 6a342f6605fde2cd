//! `nerfpush bench latency|record`: figures for the foundation (DDS round trip, recorder
//! throughput). Each starts its peer as a second process, as the graph's nodes are.
use anyhow::{anyhow, Result};
use clap::Subcommand;
use dynamics::predictor::Kernel;
use orchestra::bench_dds;
use orchestra::procs::sibling_binary;
use std::process::Command;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Round-trip latency of a Pose2D between two processes.
    Latency {
        #[arg(long, default_value_t = 5000)]
        count: usize,
        #[arg(long)]
        json: bool,
    },
    /// Recorder throughput under 1 kHz JointState + 100 Hz PoseStamped + bursts at 20k msg/s.
    Record {
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Bag directory to write (must not exist); a temporary one by default.
        #[arg(short = 'o', long)]
        output: Option<std::path::PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Steps per second of the Panda + cube scene and the wall time of a standard 5 cm push.
    Sim {
        #[arg(long)]
        json: bool,
    },
    /// Recorded pushes carried out again, each from rest: the tip rate and outcomes in rapier,
    /// with every push's finger path (for `bench/pybullet_replay.py`, which runs the same pushes
    /// in PyBullet).
    Replay {
        #[arg(long)]
        object: String,
        /// A collection's bags (a bag directory or a folder of them), e.g.
        /// data/dynamics/clamp/pushes.
        #[arg(long)]
        bags: std::path::PathBuf,
        /// Replay at most this many pushes (the first in recording order).
        #[arg(long, default_value_t = 300)]
        limit: usize,
        /// Solver substeps per step (rapier's num_solver_iterations); the world's default if unset.
        #[arg(long)]
        substeps: Option<usize>,
        /// PGS iterations per substep; the world's default if unset.
        #[arg(long)]
        pgs: Option<usize>,
        /// Let rapier recycle contact points (the world's setting before they were found again
        /// every step), for comparison.
        #[arg(long)]
        recycle_contacts: bool,
        /// Run rapier's continuous collision detection (off in the world: it never changed a
        /// replayed push), for comparison.
        #[arg(long)]
        ccd: bool,
        /// The arm's joint servo stiffness (N m / rad); the world's default if unset.
        #[arg(long)]
        motor_stiffness: Option<f32>,
        /// The arm's joint servo damping (N m s / rad); the world's default if unset.
        #[arg(long)]
        motor_damping: Option<f32>,
        /// The physics step (s); the world's default (1/240) if unset.
        #[arg(long)]
        dt: Option<f64>,
        /// rapier's predictive contact distance (m); the world's default (5 mm) if unset.
        #[arg(long)]
        prediction_distance: Option<f64>,
        /// Every collider's friction coefficient (the object's on the table and the hand's on
        /// the object); the world's 0.4 if unset.
        #[arg(long)]
        friction: Option<f32>,
        /// Every push with the finger tip at this world height (m) instead of the recorded one.
        #[arg(long)]
        push_z: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// The object's body from its NeRF's slices (centre of mass, support footprint) against its
    /// mesh, and what the push height search and tip check make of random actions on it.
    Body {
        #[arg(long)]
        object: String,
        /// The object's NeRF (default: data/nerf/<object>/model).
        #[arg(long)]
        model: Option<std::path::PathBuf>,
        #[arg(long, default_value_t = 1000)]
        actions: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Density queries per second and the time of a 256x256 get_surface, for a trained model.
    Nerf {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 1 << 20)]
        points: usize,
        #[arg(long)]
        json: bool,
    },
    /// Prediction with a dynamics model: 10,000 states in process, and the /dynamics/predict
    /// round trip for 1,000 states through a dynamics node started for it.
    Dynamics {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 200)]
        runs: usize,
        /// The predictor's kernel: gemm, avx2 or avx512 (where the CPU has it, else gemm; the
        /// best the CPU has by default).
        #[arg(long, value_parser = parse_kernel)]
        kernel: Option<Kernel>,
        #[arg(long)]
        json: bool,
    },
    /// One MPPI update (K samples of H pushes) in process and through /dynamics/predict.
    Mppi {
        #[arg(long)]
        model: std::path::PathBuf,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        #[arg(long, default_value_t = 10)]
        horizon: usize,
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// The in-process predictor's kernel, as for `bench dynamics`.
        #[arg(long, value_parser = parse_kernel)]
        kernel: Option<Kernel>,
        #[arg(long)]
        json: bool,
    },
    /// A panda_sim process over DDS: random cube pushes, idle gaps and resets; every command
    /// answered once and every answer checked against the world.
    Soak {
        #[arg(long, default_value_t = 200)]
        pushes: usize,
        /// Longest idle gap between pushes (s).
        #[arg(long, default_value_t = 12.0)]
        max_gap: f64,
        #[arg(long, default_value_t = 0.2)]
        reset_probability: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// (internal) the latency peer: answers each ping with a pong.
    #[command(hide = true)]
    Echo {
        #[arg(long)]
        count: usize,
    },
    /// (internal) the load publisher for `bench record`.
    #[command(hide = true)]
    Load {
        #[arg(long)]
        seconds: f64,
    },
}

pub fn run(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Latency { count, json } => latency(count, json),
        BenchCommand::Echo { count } => Ok(bench_dds::echo(count)?),
        BenchCommand::Sim { json } => crate::sim::bench(json),
        BenchCommand::Replay {
            object,
            bags,
            limit,
            substeps,
            pgs,
            recycle_contacts,
            ccd,
            motor_stiffness,
            motor_damping,
            dt,
            prediction_distance,
            friction,
            push_z,
            json,
        } => crate::sim::replay(
            &object,
            &bags,
            limit,
            panda_sim::replay::PhysicsOverrides {
                solver_substeps: substeps,
                pgs_iterations: pgs,
                contact_recycling: recycle_contacts.then_some(true),
                ccd: ccd.then_some(true),
                motor_stiffness,
                motor_damping,
                dt_s: dt,
                prediction_distance_m: prediction_distance,
                friction,
                push_z_m: push_z,
            },
            json,
        ),
        BenchCommand::Body {
            object,
            model,
            actions,
            seed,
            json,
        } => body(&object, model, actions, seed, json),
        BenchCommand::Nerf {
            model,
            points,
            json,
        } => crate::nerf::bench(&model, points, json),
        BenchCommand::Record {
            seconds,
            output,
            json,
        } => record(seconds, output, json),
        BenchCommand::Load { seconds } => load(seconds),
        BenchCommand::Soak {
            pushes,
            max_gap,
            reset_probability,
            seed,
            json,
        } => soak(pushes, max_gap, reset_probability, seed, json),
        BenchCommand::Dynamics {
            model,
            runs,
            kernel,
            json,
        } => {
            let b = orchestra::bench_models::dynamics(&model, runs, kernel)?;
            if json {
                println!("{}", serde_json::to_string(&b)?);
            } else {
                println!(
                    "{} model, hidden {:?}, {} kernel: 10,000 predictions in process {:.3} ms (p10 {:.3}, p90 {:.3}); /dynamics/predict round trip for 1,000: {:.3} ms (p10 {:.3}, p90 {:.3}); medians of {runs}",
                    b.kind, b.hidden, b.kernel, b.predict_10000_ms, b.predict_10000_ms_p10, b.predict_10000_ms_p90,
                    b.service_1000_ms, b.service_1000_ms_p10, b.service_1000_ms_p90
                );
                if let (Some(peak), Some(at), Some(ratio)) = (
                    b.fma_peak_gflops,
                    b.predict_10000_ms_at_peak,
                    b.ratio_to_peak,
                ) {
                    println!(
                        "their {:.0} MFLOP take {at:.3} ms at this machine's measured FMA peak ({peak:.1} GFLOP/s on {} threads): {ratio:.2}x that",
                        b.predict_10000_mflop,
                        rayon::current_num_threads()
                    );
                }
                if let Some(t) = b.tip_10000_ms {
                    println!("its tip head: 10,000 probabilities in {t:.3} ms");
                }
            }
            Ok(())
        }
        BenchCommand::Mppi {
            model,
            samples,
            horizon,
            runs,
            kernel,
            json,
        } => {
            let b = orchestra::bench_models::mppi(&model, samples, horizon, runs, kernel)?;
            if json {
                println!("{}", serde_json::to_string(&b)?);
            } else {
                println!(
                    "one MPPI update, K = {samples}, H = {horizon}, {} model {:?}, {} kernel: in process {:.3} ms (p10 {:.3}, p90 {:.3}); through /dynamics/predict {:.3} ms (p10 {:.3}, p90 {:.3}); the two alternating, through /dynamics/predict over in process {:.2}x (p10 {:.2}, p90 {:.2}), {runs} pairs",
                    b.kind, b.hidden, b.kernel, b.step_ms, b.step_ms_p10, b.step_ms_p90,
                    b.graph_step_ms, b.graph_step_ms_p10, b.graph_step_ms_p90,
                    b.graph_ratio, b.graph_ratio_p10, b.graph_ratio_p90
                );
            }
            Ok(())
        }
    }
}

fn parse_kernel(s: &str) -> Result<Kernel, String> {
    match s {
        "gemm" => Ok(Kernel::Gemm),
        "avx2" => Ok(Kernel::Avx2),
        "avx512" => Ok(Kernel::Avx512),
        _ => Err(format!("{s:?}: one of gemm, avx2, avx512")),
    }
}

/// This binary's hidden peer command (`bench echo|load ...`), started as a second process.
fn peer(args: &[String]) -> Result<Command> {
    let mut c = Command::new(std::env::current_exe()?);
    c.arg("bench").args(args);
    Ok(c)
}

fn latency(count: usize, json: bool) -> Result<()> {
    let echo = peer(&[
        "echo".into(),
        "--count".into(),
        (count + bench_dds::WARMUP).to_string(),
    ])?;
    let r = bench_dds::latency(count, echo)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "round trip of a Pose2D between two processes, {} samples: p50 {:.3} ms, p99 {:.3} ms, mean {:.3} ms, max {:.3} ms",
            r.samples, r.rtt_p50_ms, r.rtt_p99_ms, r.rtt_mean_ms, r.rtt_max_ms
        );
    }
    Ok(())
}

/// Prints what it sent as one JSON line, for `bench record` to read.
fn load(seconds: f64) -> Result<()> {
    let sent = bench_dds::load(seconds)?;
    println!("{}", serde_json::to_string(&sent)?);
    Ok(())
}

fn record(seconds: f64, output: Option<std::path::PathBuf>, json: bool) -> Result<()> {
    let load = peer(&["load".into(), "--seconds".into(), seconds.to_string()])?;
    let r = bench_dds::record(seconds, output, load)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "recorded {} messages in {:.2} s: {:.0} msg/s, {:.2} MB/s, dropped {}",
            r.written, r.seconds, r.msgs_per_s, r.mb_per_s, r.dropped
        );
        for (t, c) in &r.topics {
            println!("  {t}: sent {} recorded {}", c.sent, c.recorded);
        }
    }
    Ok(())
}

fn soak(
    pushes: usize,
    max_gap_s: f64,
    reset_probability: f64,
    seed: u64,
    json: bool,
) -> Result<()> {
    let opts = orchestra::soak::SoakOptions {
        pushes,
        max_gap_s,
        reset_probability,
        seed,
        panda_sim: sibling_binary("panda_sim")?,
        data: assets::data_dir(),
        domain: None,
    };
    let r = orchestra::soak::run(&opts)?;
    let gaps = &r.gaps_s;
    let (gap_total, gap_max) = (
        gaps.iter().sum::<f64>(),
        gaps.iter().copied().fold(0.0, f64::max),
    );
    if json {
        let mut v = serde_json::to_value(&r)?;
        v["gap_total_s"] = gap_total.into();
        v["gap_max_s"] = gap_max.into();
        println!("{v}");
    } else {
        println!(
            "{} pushes, {} answered ({} extra answers), outcomes {:?}; idle gaps {:.0} s in all, longest {gap_max:.1} s; {} resets ({} off the table refused); {} without contact where headless made contact, {} outcome mismatches; pose errors before {:.2e} m, after {:.2e} m; {:.0} s",
            r.pushes, r.answered, r.duplicate_answers, r.outcomes, gap_total, r.resets, r.resets_refused, r.no_contact_where_headless_contacts, r.outcome_mismatches,
            r.max_pose_before_error_m, r.max_pose_after_error_m, r.wall_s
        );
        for p in &r.problems {
            println!("  problem: {p}");
        }
    }
    if !r.problems.is_empty() {
        return Err(anyhow!("the soak found {} problem(s)", r.problems.len()));
    }
    Ok(())
}

fn body(
    object: &str,
    model: Option<std::path::PathBuf>,
    actions: usize,
    seed: u64,
    json: bool,
) -> Result<()> {
    let data = assets::data_dir();
    let model = model.unwrap_or_else(|| data.join("nerf").join(object).join("model"));
    let r = orchestra::bench_body::body(&data, object, &model, actions, seed)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let (c, p) = (&r.check, &r.plans);
    println!(
        "{object}: centre of mass NeRF ({:.4}, {:.4}, {:.4}) vs mesh ({:.4}, {:.4}, {:.4}) m: {:.1} mm apart",
        c.com_nerf_m[0], c.com_nerf_m[1], c.com_nerf_m[2], c.com_mesh_m[0], c.com_mesh_m[1],
        c.com_mesh_m[2], c.com_error_m * 1e3
    );
    println!(
        "  footprint at z = {:.3} m: IoU {:.3} with the mesh's section; support edge distance NeRF - mesh: mean {:+.1} mm, largest {:.1} mm; smallest NeRF {:.1} / mesh {:.1} mm",
        c.footprint_z_m, c.footprint_iou, c.support_distance_bias_m * 1e3,
        c.support_distance_max_error_m * 1e3, c.support_distance_min_nerf_m * 1e3,
        c.support_distance_min_mesh_m * 1e3
    );
    let [z10, z50, z90] = p.push_z_p10_p50_p90_m;
    let [t10, t50, t90] = p.touch_z_p10_p50_p90_m;
    println!(
        "  {} random actions at rest: {} planned, {} refused as tipping, {} refused otherwise; push height p10/50/90 {:.1}/{:.1}/{:.1} mm, touch height {:.1}/{:.1}/{:.1} mm",
        p.actions, p.planned, p.refused_tip, p.refused_other, z10 * 1e3, z50 * 1e3, z90 * 1e3,
        t10 * 1e3, t50 * 1e3, t90 * 1e3
    );
    for e in &p.examples {
        println!("  e.g. {e}");
    }
    Ok(())
}

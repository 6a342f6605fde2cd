//! `nerfpush collect`: its arguments and its output; the collection is `orchestra::collect`'s.
use anyhow::Result;
use clap::Args;
use orchestra::collect::{collect, CollectConfig};
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct CollectArgs {
    #[arg(long)]
    pub object: String,
    /// Pushes to carry out (refusals do not count).
    #[arg(long)]
    pub pushes: usize,
    /// Pushes per random trajectory (the object is reset between them).
    #[arg(long, default_value_t = CollectConfig::default().trajectory_length)]
    pub trajectory_length: u32,
    #[arg(long, default_value_t = CollectConfig::default().workers)]
    pub workers: usize,
    /// The bag directory to create (one bag per worker inside); it must not exist.
    #[arg(long)]
    pub out: PathBuf,
    /// The object's NeRF (default: data/nerf/<object>/model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[arg(long, default_value_t = CollectConfig::default().seed)]
    pub seed: u64,
    /// The sampler's check of the finger's descent against the NeRF.
    #[arg(long, default_value_t = CollectConfig::default().squeeze_check, action = clap::ArgAction::Set)]
    pub squeeze_check: bool,
    /// The sampler's push height per push from the NeRF (action_sampler --height-search).
    #[arg(long, default_value_t = CollectConfig::default().height_search, action = clap::ArgAction::Set)]
    pub height_search: bool,
    /// A dynamics model directory whose tip head (learned from an earlier collection) vets the
    /// sampler's pushes: one it gives --tip-limit or more of tipping the object is refused.
    #[arg(long)]
    pub tip_model: Option<PathBuf>,
    #[arg(long, default_value_t = CollectConfig::default().tip_limit)]
    pub tip_limit: f64,
    /// Worker k runs in ROS domain base + k (default: ROS_DOMAIN_ID + 1).
    #[arg(long)]
    pub domain_base: Option<u16>,
    /// One JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: CollectArgs) -> Result<()> {
    let cfg = CollectConfig {
        object: a.object,
        pushes: a.pushes,
        trajectory_length: a.trajectory_length,
        workers: a.workers,
        out: a.out,
        model: a.model,
        seed: a.seed,
        squeeze_check: a.squeeze_check,
        height_search: a.height_search,
        tip_model: a.tip_model,
        tip_limit: a.tip_limit,
        domain_base: a.domain_base,
    };
    let stop = graph::process::stop_flag()?;
    let r = collect(&cfg, &stop)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{}: {} pushes in {:.1} s ({:.1} pushes/s, {} workers); outcomes {:?}; squeeze rate {:.2} % (check {}), tipped {:.2} %; bags in {}",
            r.object,
            r.pushes,
            r.collecting_s,
            r.pushes_per_s,
            r.workers,
            r.outcomes,
            100.0 * r.squeeze_rate,
            if r.squeeze_check { "on" } else { "off" },
            100.0 * r.tilt_rate,
            cfg.out.display()
        );
    }
    Ok(())
}

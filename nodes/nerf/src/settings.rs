//! How a model is trained, as opposed to what it is (`model::ModelConfig`): the run's length,
//! batch size, learning rate, seed, the loss terms' weights and the carving schedule
//! (`TrainConfig`, with its defaults and checks), and the log a run keeps (`LogEntry`). The
//! training loop reads the one and writes the other; the model directory's sidecar records both.
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Samples per training step, after dropping those behind opaque surfaces.
    pub target_samples: usize,
    /// Weight of the solid-object prior: a penalty on density below SOLID_SIGMA at a point
    /// `solid_prior_depth_steps` ray steps behind where each training ray became opaque. 0 turns it off.
    pub solid_prior_weight: f64,
    pub solid_prior_depth_steps: f32,
    /// With this > 0 (NeRF units), a second solid-prior point per opaque ray at a random depth up to
    /// it behind the surface, kept where the silhouettes' visual hull holds it (with
    /// `carve_fraction` > 0: one point per opaque ray anywhere in the NeRF's [`DepthHull`]): it keeps
    /// the inside of a solid filled deeper than the first point reaches, which long runs otherwise let
    /// drift below tau. 0 turns it off.
    ///
    /// [`DepthHull`]: crate::DepthHull
    pub solid_prior_max_depth: f32,
    /// Weight of the L1 penalty on the optical depth of samples thinner than HAZE_SIGMA. 0 turns it off.
    pub haze_weight: f64,
    /// Weight of the L1 loss between each ray's opacity and its pixel's alpha. 0 turns it off.
    pub alpha_weight: f64,
    /// Weight of the multi-view photo-consistency cost ([`PhotoConsistency`]) composited along
    /// the rays of wholly covered pixels. 0 turns it off.
    ///
    /// [`PhotoConsistency`]: crate::PhotoConsistency
    pub photo_weight: f64,
    /// Share of the run (of the steps, or of the wall time when that ends it first) before the alpha
    /// loss and the solid prior start, so that the colour and photo-consistency losses carve the
    /// concavities first. The deep solid-prior points are then drawn throughout the space the NeRF's
    /// depth maps hide from every view ([`DepthHull`]) rather than along the rays within the
    /// silhouettes' visual hull, which holds the concavities. 0: the priors from the start.
    ///
    /// [`DepthHull`]: crate::DepthHull
    pub carve_fraction: f64,
    /// Share of each batch's rays drawn from pixels near a silhouette (alpha changes within
    /// EDGE_RADIUS pixels), where the object's outline is decided. 0: every pixel alike.
    pub edge_fraction: f64,
    /// Decay the learning rate on the share of the wall-time budget spent too.
    pub time_schedule: bool,
    /// After training, clear the occupied cells not connected to the largest group of them
    /// ([`Nerf::prune_floaters`]): right for one rigid object, wrong for a scene of several.
    ///
    /// [`Nerf::prune_floaters`]: crate::Nerf::prune_floaters
    pub prune_floaters: bool,
    pub lr: f64,
    pub steps: usize,
    /// Stop at this wall time even if `steps` are not done.
    pub max_seconds: f64,
    /// Draws the initial weights and every random choice of the run.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            target_samples: 1 << 15,
            solid_prior_weight: 3e-3,
            solid_prior_depth_steps: 2.0,
            solid_prior_max_depth: 0.6,
            haze_weight: 0.0,
            alpha_weight: 0.1,
            photo_weight: 0.0,
            carve_fraction: 0.0,
            edge_fraction: 0.3,
            time_schedule: false,
            prune_floaters: true,
            lr: 1e-2,
            steps: 2000,
            max_seconds: 300.0,
            seed: 0,
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<()> {
        let c = self;
        if !(c.lr > 0.0 && c.lr.is_finite() && c.max_seconds > 0.0) {
            return Err(Error::Invalid(
                "config: lr and max_seconds must be positive".into(),
            ));
        }
        for (name, w) in [
            ("alpha_weight", c.alpha_weight),
            ("haze_weight", c.haze_weight),
            ("solid_prior_weight", c.solid_prior_weight),
            ("photo_weight", c.photo_weight),
        ] {
            if !(w >= 0.0 && w.is_finite()) {
                return Err(Error::Invalid(format!(
                    "config: {name} must be a finite weight >= 0 (got {w})"
                )));
            }
        }
        if !(c.solid_prior_max_depth >= 0.0 && c.solid_prior_max_depth.is_finite()) {
            return Err(Error::Invalid(format!(
                "config: solid_prior_max_depth must be a finite depth >= 0 (got {})",
                c.solid_prior_max_depth
            )));
        }
        if !(0.0..=1.0).contains(&c.carve_fraction) {
            return Err(Error::Invalid(format!(
                "config: carve_fraction must be in [0, 1] (got {})",
                c.carve_fraction
            )));
        }
        if !(0.0..=1.0).contains(&c.edge_fraction) {
            return Err(Error::Invalid(format!(
                "config: edge_fraction must be in [0, 1] (got {})",
                c.edge_fraction
            )));
        }
        Ok(())
    }
}

/// One step of a run, as the progress callback sees it and the sidecar keeps every 50th.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LogEntry {
    pub step: usize,
    pub seconds: f64,
    pub loss: f64,
    pub psnr_db: f64,
    pub rays: usize,
    pub samples: usize,
}

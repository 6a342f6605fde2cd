//! Push transitions (x_t, u_t, x_t+1) read straight from rosbag2 bags: every `/push/result` whose
//! push was carried out (ok; tipped and come to rest; or no contact: the object stayed), with the
//! trajectory it belongs to; squeezed, refused and off-table pushes are left out, as they are not
//! the pushing the models learn. r_g comes from the NeRF contour the bag recorded on `/surface/contour`.
use graph::bag::BagReader;
use nerfpush_msgs::{cdr, PolygonStamped, PushResult, RosMessage};
use planar::{Pose2, PushAction};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{path}: {message}")]
    Bag { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// (bag, trajectory id): trajectories are split between training and validation whole.
    pub trajectory: (usize, u64),
    pub push_id: u64,
    pub before: Pose2,
    pub action: PushAction,
    pub after: Pose2,
    /// The push tipped the object (lifted > 5 mm or tilted > 0.1 rad) and it came to rest.
    pub tipped: bool,
}

/// What the bags held.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DataSummary {
    pub bags: Vec<String>,
    pub results: usize,
    pub transitions: usize,
    pub trajectories: usize,
    /// Results left out, by outcome name.
    pub left_out: BTreeMap<String, usize>,
    /// The contour's extents (w, l) and r_g, from the first bag with a contour.
    pub extents_m: Option<[f64; 2]>,
    pub r_g: Option<f64>,
}

/// Every bag directory at or under each of `paths` (a directory with `metadata.yaml`, or a
/// single `.mcap`), in name order.
pub fn find_bags(paths: &[PathBuf]) -> Result<Vec<PathBuf>, DataError> {
    let mut out = Vec::new();
    for p in paths {
        if !p.exists() {
            return Err(DataError::Bag {
                path: p.clone(),
                message: "does not exist".into(),
            });
        }
        let found = graph::bag::bags_under(p);
        if found.is_empty() {
            return Err(DataError::Bag {
                path: p.clone(),
                message: "holds no bag (no metadata.yaml and no .mcap)".into(),
            });
        }
        out.extend(found);
    }
    Ok(out)
}

/// The transitions of `paths` (bags or directories of bags).
pub fn load(paths: &[PathBuf]) -> Result<(Vec<Transition>, DataSummary), DataError> {
    let bags = find_bags(paths)?;
    let mut out = Vec::new();
    let mut summary = DataSummary {
        bags: bags.iter().map(|b| b.display().to_string()).collect(),
        ..Default::default()
    };
    for (i, path) in bags.iter().enumerate() {
        let err = |message: String| DataError::Bag {
            path: path.clone(),
            message,
        };
        let reader = BagReader::open(path).map_err(|e| err(e.to_string()))?;
        let channel = |topic: &str, ty: &str| -> Result<Option<u16>, DataError> {
            match reader.channels().find(|c| c.topic == topic) {
                None => Ok(None),
                Some(c) if c.type_name == ty => Ok(Some(c.id)),
                Some(c) => Err(err(format!("{topic} carries {}, not {ty}", c.type_name))),
            }
        };
        let results = channel("/push/result", PushResult::TYPE_NAME)?.ok_or_else(|| {
            err(format!(
                "has no /push/result ({}): not a bag of pushes",
                PushResult::TYPE_NAME
            ))
        })?;
        let contour = channel("/surface/contour", PolygonStamped::TYPE_NAME)?;
        for m in reader.messages() {
            if Some(m.channel_id) == contour && summary.extents_m.is_none() {
                let c: PolygonStamped = cdr::from_cdr(m.data)
                    .map_err(|e| err(format!("a /surface/contour message does not decode: {e}")))?;
                let pts: Vec<[f64; 2]> = c
                    .polygon
                    .points
                    .iter()
                    .map(|p| [p.x as f64, p.y as f64])
                    .collect();
                if pts.len() >= 3 {
                    let e = planar::polygon::extents(&pts);
                    summary.extents_m = Some(e);
                    summary.r_g = Some(planar::polygon::radius_of_gyration(e));
                }
            }
            if m.channel_id != results {
                continue;
            }
            let r: PushResult = cdr::from_cdr(m.data)
                .map_err(|e| err(format!("a /push/result message does not decode: {e}")))?;
            summary.results += 1;
            // A push that tipped the object and let it come to rest moved it as a push does.
            let usable = matches!(
                r.outcome,
                PushResult::OUTCOME_OK
                    | PushResult::OUTCOME_NO_CONTACT
                    | PushResult::OUTCOME_TILTED
            );
            let t = Transition {
                trajectory: (i, r.command.trajectory_id),
                push_id: r.push_id,
                before: Pose2::from(&r.pose_before),
                action: PushAction::from(&r.command.action),
                after: Pose2::from(&r.pose_after),
                tipped: r.outcome == PushResult::OUTCOME_TILTED,
            };
            let finite = t.before.is_finite() && t.after.is_finite() && t.action.check().is_ok();
            if !usable || !finite {
                let why = if finite {
                    PushResult::outcome_name(r.outcome)
                } else {
                    "invalid numbers"
                };
                *summary.left_out.entry(why.to_string()).or_default() += 1;
                continue;
            }
            out.push(t);
        }
    }
    if out.is_empty() {
        return Err(DataError::Invalid(format!(
            "the bags hold no usable push (results {}, left out {:?})",
            summary.results, summary.left_out
        )));
    }
    summary.transitions = out.len();
    summary.trajectories = out
        .iter()
        .map(|t| t.trajectory)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    Ok((out, summary))
}

/// Splits the transitions by trajectory, a seeded `val_fraction` of the trajectories for
/// validation (at least one when there are two or more).
pub fn split(
    transitions: &[Transition],
    val_fraction: f64,
    seed: u64,
) -> (Vec<Transition>, Vec<Transition>) {
    let mut ids: Vec<(usize, u64)> = transitions
        .iter()
        .map(|t| t.trajectory)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    ids.shuffle(&mut rng);
    let n_val = if ids.len() >= 2 {
        ((ids.len() as f64 * val_fraction).round() as usize).clamp(1, ids.len() - 1)
    } else {
        0
    };
    let val: std::collections::BTreeSet<(usize, u64)> = ids[..n_val].iter().copied().collect();
    transitions
        .iter()
        .partition(|t| !val.contains(&t.trajectory))
}

/// Runs of `n` consecutive pushes of one trajectory (in push order).
pub fn windows(transitions: &[Transition], n: usize) -> Vec<Vec<Transition>> {
    let mut by: BTreeMap<(usize, u64), Vec<Transition>> = BTreeMap::new();
    for t in transitions {
        by.entry(t.trajectory).or_default().push(*t);
    }
    let mut out = Vec::new();
    for (_, mut ts) in by {
        ts.sort_by_key(|t| t.push_id);
        // A window must be unbroken: each push starting where the last ended.
        for w in ts.windows(n) {
            if w.windows(2).all(|p| {
                p[0].after.distance(&p[1].before) < 2e-3
                    && p[0].after.angle_distance(&p[1].before) < 0.02
            }) {
                out.push(w.to_vec());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(traj: u64, id: u64, x: f64) -> Transition {
        Transition {
            trajectory: (0, traj),
            push_id: id,
            before: Pose2::new(x, 0.0, 0.0),
            action: PushAction::new(0.0, 0.0, 0.5),
            after: Pose2::new(x + 0.01, 0.0, 0.0),
            tipped: false,
        }
    }

    #[test]
    fn trajectories_go_whole_to_one_side_of_the_split() {
        let ts: Vec<Transition> = (0..10)
            .flat_map(|k| (0..5).map(move |i| t(k, k * 10 + i, 0.5 + 0.01 * i as f64)))
            .collect();
        let (train, val) = split(&ts, 0.2, 4);
        assert_eq!((train.len(), val.len()), (40, 10));
        for v in &val {
            assert!(train.iter().all(|t| t.trajectory != v.trajectory));
        }
        assert_eq!(split(&ts, 0.2, 4).1, val, "seeded");
        // Five pushes in a row, each from where the last ended: one window of five per trajectory.
        assert_eq!(windows(&ts, 5).len(), 10);
        let mut broken = ts.clone();
        broken[2].before.x += 0.05;
        assert_eq!(windows(&broken, 5).len(), 9);
    }
}

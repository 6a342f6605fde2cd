//! An evaluation's data: each trial's start and goal from the seed, what a trial records (its
//! pushes, its end, its failure class), each object's report with its Wilson interval and the
//! report's reference figure beside it, and the whole evaluation's JSON. What runs the trials is
//! `eval`; the oracle and the figure read and write these types too.
use crate::episode::trial_poses;
use nerfpush_msgs::{ControllerStatus, Pose2D, PushResult};
use planar::Pose2;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The report's own success figures, beside ours where it has one: (object, successes, trials).
pub const REPORT_SUCCESS: &[(&str, u32, u32)] = &[("link6", 5, 10)];

/// A failure this far from the goal or nearer, with the budget spent, is "near" (m).
pub const NEAR_M: f64 = 0.05;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl From<Pose2> for PoseJson {
    fn from(p: Pose2) -> Self {
        PoseJson {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

impl From<&Pose2D> for PoseJson {
    fn from(p: &Pose2D) -> Self {
        PoseJson {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

/// One push of a trial, as `/push/result` reported it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PushRecord {
    /// (phi, theta, l) as mppi planned it.
    pub action: [f64; 3],
    pub outcome: String,
    pub contact: bool,
    pub contact_point: [f64; 3],
    pub direction: f64,
    pub length_m: f64,
    pub pose_before: PoseJson,
    pub pose_after: PoseJson,
    pub reason: String,
}

impl From<&PushResult> for PushRecord {
    fn from(r: &PushResult) -> Self {
        let c = &r.command;
        PushRecord {
            action: [c.action.phi, c.action.theta, c.action.length_fraction],
            outcome: outcome_name(r.outcome).to_string(),
            contact: r.contact,
            contact_point: [c.contact_point.x, c.contact_point.y, c.contact_point.z],
            direction: c.direction,
            length_m: c.length_m,
            pose_before: (&r.pose_before).into(),
            pose_after: (&r.pose_after).into(),
            reason: r.reason.clone(),
        }
    }
}

pub fn outcome_name(o: u8) -> &'static str {
    match o {
        PushResult::OUTCOME_OK => "ok",
        PushResult::OUTCOME_NO_CONTACT => "no_contact",
        PushResult::OUTCOME_SQUEEZED => "squeezed",
        PushResult::OUTCOME_REFUSED => "refused",
        PushResult::OUTCOME_OFF_TABLE => "off_table",
        PushResult::OUTCOME_TILTED => "tilted",
        _ => "unknown",
    }
}

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// The object left the table.
    OffTable,
    /// A push tipped the object (lifted > 5 mm or tilted > 0.1 rad) during the episode.
    Tipped,
    /// Pushes in a row were refused.
    Refused,
    /// The budget was spent within [`NEAR_M`] of the goal.
    BudgetNear,
    /// The budget was spent farther away.
    BudgetFar,
    /// Anything else (the goal refused, the episode canceled).
    Other,
}

impl Failure {
    pub fn name(self) -> &'static str {
        match self {
            Failure::OffTable => "off_table",
            Failure::Tipped => "tipped",
            Failure::Refused => "refused",
            Failure::BudgetNear => "budget_near",
            Failure::BudgetFar => "budget_far",
            Failure::Other => "other",
        }
    }

    /// The class of an episode that ended in `state` with `reason`, its pushes and final error.
    pub fn classify(
        state: u8,
        reason: &str,
        pushes: &[PushRecord],
        final_pos_err_m: f64,
    ) -> Option<Failure> {
        if state == ControllerStatus::SUCCEEDED {
            return None;
        }
        Some(
            if pushes.iter().any(|p| p.outcome == "off_table") || reason.contains("left the table")
            {
                Failure::OffTable
            } else if pushes.iter().any(|p| p.outcome == "tilted") {
                Failure::Tipped
            } else if state == ControllerStatus::FAILED && reason.contains("refused") {
                Failure::Refused
            } else if state == ControllerStatus::FAILED && final_pos_err_m <= NEAR_M {
                Failure::BudgetNear
            } else if state == ControllerStatus::FAILED {
                Failure::BudgetFar
            } else {
                Failure::Other
            },
        )
    }
}

/// One trial: where it started and was to go, how it ended, and every push.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub trial: usize,
    pub start: PoseJson,
    pub goal: PoseJson,
    pub state: String,
    pub reason: String,
    pub success: bool,
    pub failure: Option<Failure>,
    /// Pushes carried out (refused ones not counted).
    pub pushes: u32,
    pub final_pose: PoseJson,
    pub final_pos_err_m: f64,
    pub final_ang_err_rad: f64,
    /// Every push mppi requested, in order, refused ones included.
    pub push_log: Vec<PushRecord>,
    /// The only field that depends on timing.
    pub wall_s: f64,
}

/// 95 % Wilson score interval of `successes` in `trials`.
pub fn wilson_95(successes: usize, trials: usize) -> [f64; 2] {
    if trials == 0 {
        return [0.0, 1.0];
    }
    let (z, n) = (1.959_963_984_540_054_f64, trials as f64);
    let p = successes as f64 / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    // The interval holds the observed rate; at 0 and n successes its ends are 0 and 1 exactly
    // (centre - half is 0 only up to rounding there).
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).clamp(0.0, p)
    };
    let hi = if successes == trials {
        1.0
    } else {
        (centre + half).clamp(p, 1.0)
    };
    [lo, hi]
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The report's figure for one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub successes: u32,
    pub trials: u32,
}

/// One object's trials and what they add up to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectReport {
    /// Trials asked for.
    pub trials: usize,
    /// Trials finished (fewer than asked only if the evaluation stopped).
    pub finished: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// 95 % Wilson interval of the success rate.
    pub success_interval_95: [f64; 2],
    pub median_pushes: Option<f64>,
    pub median_pushes_succeeded: Option<f64>,
    /// Medians over the finished trials.
    pub final_pos_err_m: Option<f64>,
    pub final_ang_err_rad: Option<f64>,
    /// Failed trials by class.
    pub failures: BTreeMap<String, usize>,
    /// Trials in which at least one push tipped the object, successful ones included.
    pub trials_with_tipping: usize,
    pub reference: Option<Reference>,
    /// The bag of each job's graph.
    pub bags: Vec<PathBuf>,
    pub wall_s: f64,
    /// What stopped the evaluation of this object early, with the trial it was on.
    pub error: Option<String>,
    pub runs: Vec<Trial>,
}

impl ObjectReport {
    pub fn new(object: &str, trials: usize) -> ObjectReport {
        let reference = REPORT_SUCCESS
            .iter()
            .find(|(o, ..)| *o == object)
            .map(|&(_, successes, trials)| Reference { successes, trials });
        ObjectReport {
            trials,
            finished: 0,
            successes: 0,
            success_rate: 0.0,
            success_interval_95: wilson_95(0, 0),
            median_pushes: None,
            median_pushes_succeeded: None,
            final_pos_err_m: None,
            final_ang_err_rad: None,
            failures: BTreeMap::new(),
            trials_with_tipping: 0,
            reference,
            bags: Vec::new(),
            wall_s: 0.0,
            error: None,
            runs: Vec::new(),
        }
    }

    /// Adds a finished trial (kept in trial order) and updates the figures.
    pub fn add(&mut self, t: Trial) {
        let at = self.runs.partition_point(|r| r.trial < t.trial);
        self.runs.insert(at, t);
        let runs = &self.runs;
        self.finished = runs.len();
        self.successes = runs.iter().filter(|r| r.success).count();
        self.success_rate = self.successes as f64 / self.finished as f64;
        self.success_interval_95 = wilson_95(self.successes, self.finished);
        self.median_pushes = median(runs.iter().map(|r| r.pushes as f64).collect());
        self.median_pushes_succeeded = median(
            runs.iter()
                .filter(|r| r.success)
                .map(|r| r.pushes as f64)
                .collect(),
        );
        self.final_pos_err_m = median(runs.iter().map(|r| r.final_pos_err_m).collect());
        self.final_ang_err_rad = median(runs.iter().map(|r| r.final_ang_err_rad).collect());
        self.failures = BTreeMap::new();
        for f in runs.iter().filter_map(|r| r.failure) {
            *self.failures.entry(f.name().to_string()).or_default() += 1;
        }
        self.trials_with_tipping = runs
            .iter()
            .filter(|r| r.push_log.iter().any(|p| p.outcome == "tilted"))
            .count();
    }

    /// One line for people.
    pub fn summary(&self, object: &str) -> String {
        let pct = |v: f64| v * 100.0;
        let [lo, hi] = self.success_interval_95;
        let failures = if self.failures.is_empty() {
            "none".to_string()
        } else {
            self.failures
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let reference = self
            .reference
            .as_ref()
            .map(|r| format!("; the report: {}/{}", r.successes, r.trials))
            .unwrap_or_default();
        format!(
            "{object:6}: {}/{} succeeded ({:.0} %, 95 % interval {:.0}-{:.0} %), median {} pushes, final error {:.1} mm and {:.3} rad (medians); failures: {failures}; {} trial(s) tipped the object{reference}",
            self.successes,
            self.finished,
            pct(self.success_rate),
            pct(lo),
            pct(hi),
            self.median_pushes.map_or("-".into(), |m| format!("{m}")),
            self.final_pos_err_m.unwrap_or(f64::NAN) * 1e3,
            self.final_ang_err_rad.unwrap_or(f64::NAN),
            self.trials_with_tipping,
        )
    }
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub seed: u64,
    pub max_pushes: u32,
    pub planner: String,
    pub jobs: usize,
    pub objects: BTreeMap<String, ObjectReport>,
    pub wall_s: f64,
}

/// A seed from bytes (FNV-1a over the parts in order): the same parts give the same seed on
/// every machine and run.
pub fn seed_of(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in parts.iter().flat_map(|p| p.iter()) {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The start and goal of trial `k` of `object`: from a generator of its own, so a trial is the
/// same whichever job runs it and however many trials there are.
pub fn trial_spec(seed: u64, object: &str, k: usize) -> (Pose2, Pose2) {
    let h = seed_of(&[
        &seed.to_le_bytes(),
        object.as_bytes(),
        &(k as u64).to_le_bytes(),
    ]);
    trial_poses(&mut rand::rngs::StdRng::seed_from_u64(h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_textbook_values() {
        // Agresti and Coull (1998)-style checks: 0/10, 5/10, 10/10, 45/50.
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 5e-4 && (a[1] - b[1]).abs() < 5e-4;
        assert!(
            close(wilson_95(0, 10), [0.0, 0.2775]),
            "{:?}",
            wilson_95(0, 10)
        );
        assert!(
            close(wilson_95(5, 10), [0.2366, 0.7634]),
            "{:?}",
            wilson_95(5, 10)
        );
        assert!(
            close(wilson_95(10, 10), [0.7225, 1.0]),
            "{:?}",
            wilson_95(10, 10)
        );
        assert!(
            close(wilson_95(45, 50), [0.7864, 0.9565]),
            "{:?}",
            wilson_95(45, 50)
        );
        // Exactly 0 and 1 at the ends, and the rate always inside.
        assert_eq!(wilson_95(0, 3)[0], 0.0);
        assert_eq!(wilson_95(3, 3)[1], 1.0);
        for (s, n) in [(0, 3), (1, 3), (3, 3), (0, 50), (50, 50), (17, 50)] {
            let ([lo, hi], p) = (wilson_95(s, n), s as f64 / n as f64);
            assert!(lo <= p && p <= hi, "{s}/{n}: {lo} {p} {hi}");
        }
    }

    #[test]
    fn a_trial_is_the_same_whatever_runs_around_it() {
        // FNV-1a's published test vectors: the seeds do not depend on the machine.
        assert_eq!(seed_of(&[b"a"]), 0xaf63dc4c8601ec8c);
        assert_eq!(seed_of(&[b"fo", b"obar"]), 0x85944171f73967e8);
        assert_eq!(trial_spec(3, "cube", 7), trial_spec(3, "cube", 7));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(3, "cube", 8));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(3, "clamp", 7));
        assert_ne!(trial_spec(3, "cube", 7), trial_spec(4, "cube", 7));
    }

    fn push(outcome: &str) -> PushRecord {
        let p = PoseJson {
            x: 0.5,
            y: 0.0,
            theta: 0.0,
        };
        PushRecord {
            action: [0.0; 3],
            outcome: outcome.into(),
            contact: true,
            contact_point: [0.0; 3],
            direction: 0.0,
            length_m: 0.05,
            pose_before: p,
            pose_after: p,
            reason: String::new(),
        }
    }

    #[test]
    fn failures_are_classed_off_table_then_tipped_then_refused_then_by_distance() {
        let f = ControllerStatus::FAILED;
        assert_eq!(
            Failure::classify(ControllerStatus::SUCCEEDED, "", &[push("tilted")], 0.01),
            None
        );
        assert_eq!(
            Failure::classify(f, "the object left the table", &[push("ok")], 0.3),
            Some(Failure::OffTable)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance",
                &[push("ok"), push("tilted")],
                0.01
            ),
            Some(Failure::Tipped)
        );
        assert_eq!(
            Failure::classify(
                f,
                "10 pushes in a row were refused",
                &[push("refused")],
                0.2
            ),
            Some(Failure::Refused)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance after 30 pushes",
                &[push("ok")],
                0.049
            ),
            Some(Failure::BudgetNear)
        );
        assert_eq!(
            Failure::classify(
                f,
                "not within tolerance after 30 pushes",
                &[push("ok")],
                0.051
            ),
            Some(Failure::BudgetFar)
        );
        assert_eq!(
            Failure::classify(ControllerStatus::CANCELED, "canceled", &[], 0.1),
            Some(Failure::Other)
        );
    }

    #[test]
    fn a_report_keeps_trials_in_order_and_counts_them() {
        let mut r = ObjectReport::new("link6", 3);
        assert_eq!(
            r.reference,
            Some(Reference {
                successes: 5,
                trials: 10
            })
        );
        assert_eq!(ObjectReport::new("cube", 3).reference, None);
        let trial = |k: usize, success: bool, err: f64| Trial {
            trial: k,
            start: PoseJson {
                x: 0.5,
                y: 0.0,
                theta: 0.0,
            },
            goal: PoseJson {
                x: 0.6,
                y: 0.0,
                theta: 0.0,
            },
            state: if success { "SUCCEEDED" } else { "FAILED" }.into(),
            reason: String::new(),
            success,
            failure: if success {
                None
            } else {
                Some(Failure::BudgetFar)
            },
            pushes: k as u32 + 1,
            final_pose: PoseJson {
                x: 0.6,
                y: 0.0,
                theta: 0.0,
            },
            final_pos_err_m: err,
            final_ang_err_rad: 0.0,
            push_log: vec![push("ok")],
            wall_s: 1.0,
        };
        r.add(trial(2, false, 0.3));
        r.add(trial(0, true, 0.01));
        r.add(trial(1, true, 0.02));
        assert_eq!(
            r.runs.iter().map(|t| t.trial).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        assert_eq!((r.finished, r.successes), (3, 2));
        assert_eq!(r.median_pushes, Some(2.0));
        assert_eq!(r.final_pos_err_m, Some(0.02));
        assert_eq!(r.failures.get("budget_far"), Some(&1));
        assert!(r.summary("link6").contains("the report: 5/10"));
    }
}

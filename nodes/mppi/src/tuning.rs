//! The controller's tuning as the node's ROS parameters (`ros2 param list|get|set|dump /mppi`):
//! MPPI's samples, horizon, temperature, noise, terminal weight, updates per push and penalties,
//! and the episode's budget, refusal limit and tolerances. Each is declared with the value the
//! node starts with (its flags and config file, then `--ros-args -p`), checked when set (out of
//! range is refused with the reason), and applied at the next plan: a new episode takes the
//! episode settings, the next MPPI update the others. `seed` and `r_g` are read-only.
use crate::{EpisodeConfig, MppiConfig};
use graph::Range;
use ros2_client::ParameterValue;

/// One accepted setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tuning {
    Samples(usize),
    HorizonSteps(usize),
    Temperature(f64),
    NoiseSigma([f64; 3]),
    TerminalWeight(f64),
    Iterations(usize),
    ReachPenalty(f64),
    IdlePenalty(f64),
    TipPenalty(f64),
    MaxPushes(u32),
    MaxRefusals(u32),
    PositionTolerance(f64),
    AngleTolerance(f64),
}

/// The settable parameters' names, in the order `ros2 param list` shows them.
pub const SETTABLE: [&str; 13] = [
    "angle_tolerance_rad",
    "horizon_steps",
    "idle_penalty",
    "iterations",
    "max_pushes",
    "max_refusals",
    "noise_sigma",
    "position_tolerance_m",
    "reach_penalty",
    "samples",
    "temperature",
    "terminal_weight",
    "tip_penalty",
];

/// Each settable number's range and what it is, as `ros2 param describe /mppi NAME` shows them:
/// [`parse`] refuses a value out of its range with that range as the reason.
pub fn spec(name: &str) -> Option<(Range, &'static str)> {
    use std::f64::consts::PI;
    Some(match name {
        "samples" => (
            Range::int(1, 100_000),
            "K: rollouts sampled per MPPI update",
        ),
        "horizon_steps" => (Range::int(1, 100), "H: pushes in each rollout"),
        "iterations" => (Range::int(1, 100), "MPPI updates per push"),
        "max_pushes" => (
            Range::int(1, 1000),
            "the episode's push budget (a goal's max_pushes 0 takes it)",
        ),
        "max_refusals" => (
            Range::int(1, 1000),
            "pushes the sampler may refuse in a row before the episode fails",
        ),
        "temperature" => (
            Range::above(0.0, 1e6),
            "lambda: the softmax temperature of the rollouts' costs",
        ),
        "terminal_weight" => (
            Range::closed(0.0, 1e6),
            "weight of the last step's pose cost",
        ),
        "reach_penalty" => (
            Range::closed(0.0, 1e6),
            "cost of a push the arm cannot reach",
        ),
        "idle_penalty" => (
            Range::closed(0.0, 1e6),
            "cost of a push that does not move the object",
        ),
        "tip_penalty" => (
            Range::closed(0.0, 1e6),
            "cost of a push times its tip probability (the dynamics model's tip head); 0: off",
        ),
        "position_tolerance_m" => (
            Range::above(0.0, 1.0),
            "distance to the goal that counts as reached, m",
        ),
        "angle_tolerance_rad" => (
            Range::above(0.0, PI),
            "angle to the goal that counts as reached, rad",
        ),
        "noise_sigma" => (
            Range::closed(0.0, 10.0),
            "sampling noise of (phi, theta, l), one standard deviation each",
        ),
        _ => return None,
    })
}

/// Checks `value` for the parameter `name`: the setting, or why it is refused.
pub fn parse(name: &str, value: &ParameterValue) -> Result<Tuning, String> {
    let v = value;
    let Some((range, _)) = spec(name) else {
        return Err(format!("{name} is not one of mppi's settable parameters"));
    };
    let int = || range.int_of(name, v);
    let double = || range.double_of(name, v);
    Ok(match name {
        "samples" => Tuning::Samples(int()? as usize),
        "horizon_steps" => Tuning::HorizonSteps(int()? as usize),
        "iterations" => Tuning::Iterations(int()? as usize),
        "max_pushes" => Tuning::MaxPushes(int()? as u32),
        "max_refusals" => Tuning::MaxRefusals(int()? as u32),
        "temperature" => Tuning::Temperature(double()?),
        "terminal_weight" => Tuning::TerminalWeight(double()?),
        "reach_penalty" => Tuning::ReachPenalty(double()?),
        "idle_penalty" => Tuning::IdlePenalty(double()?),
        "tip_penalty" => Tuning::TipPenalty(double()?),
        "position_tolerance_m" => Tuning::PositionTolerance(double()?),
        "angle_tolerance_rad" => Tuning::AngleTolerance(double()?),
        "noise_sigma" => match v {
            ParameterValue::DoubleArray(s) if s.len() == 3 => {
                for (i, x) in s.iter().enumerate() {
                    range.double_of(&format!("noise_sigma[{i}]"), &ParameterValue::Double(*x))?;
                }
                Tuning::NoiseSigma([s[0], s[1], s[2]])
            }
            other => {
                return Err(format!(
                    "noise_sigma takes three numbers (phi, theta, l), not {other:?}"
                ))
            }
        },
        _ => return Err(format!("{name} is not one of mppi's settable parameters")),
    })
}

impl Tuning {
    /// Writes the setting into the configurations it belongs to.
    pub fn apply(self, mppi: &mut MppiConfig, episode: &mut EpisodeConfig) {
        match self {
            Tuning::Samples(k) => mppi.samples = k,
            Tuning::HorizonSteps(h) => mppi.horizon_steps = h,
            Tuning::Temperature(t) => mppi.temperature = t,
            Tuning::NoiseSigma(s) => mppi.noise_sigma = s,
            Tuning::TerminalWeight(w) => mppi.terminal_weight = w,
            Tuning::Iterations(n) => mppi.iterations = n,
            Tuning::ReachPenalty(p) => mppi.reach_penalty = p,
            Tuning::IdlePenalty(p) => mppi.idle_penalty = p,
            Tuning::TipPenalty(p) => mppi.tip_penalty = p,
            Tuning::MaxPushes(n) => episode.max_pushes = n,
            Tuning::MaxRefusals(n) => episode.max_refusals = n,
            Tuning::PositionTolerance(t) => episode.position_tolerance_m = t,
            Tuning::AngleTolerance(t) => episode.angle_tolerance_rad = t,
        }
    }
}

/// The parameter's value in `mppi` and `episode`.
pub fn value_of(name: &str, mppi: &MppiConfig, episode: &EpisodeConfig) -> Option<ParameterValue> {
    Some(match name {
        "samples" => ParameterValue::Integer(mppi.samples as i64),
        "horizon_steps" => ParameterValue::Integer(mppi.horizon_steps as i64),
        "iterations" => ParameterValue::Integer(mppi.iterations as i64),
        "max_pushes" => ParameterValue::Integer(episode.max_pushes as i64),
        "max_refusals" => ParameterValue::Integer(episode.max_refusals as i64),
        "temperature" => ParameterValue::Double(mppi.temperature),
        "terminal_weight" => ParameterValue::Double(mppi.terminal_weight),
        "reach_penalty" => ParameterValue::Double(mppi.reach_penalty),
        "idle_penalty" => ParameterValue::Double(mppi.idle_penalty),
        "tip_penalty" => ParameterValue::Double(mppi.tip_penalty),
        "position_tolerance_m" => ParameterValue::Double(episode.position_tolerance_m),
        "angle_tolerance_rad" => ParameterValue::Double(episode.angle_tolerance_rad),
        "noise_sigma" => ParameterValue::DoubleArray(mppi.noise_sigma.to_vec()),
        _ => return None,
    })
}

/// The node's parameters: every [`SETTABLE`] one at its starting value, `seed` and `r_g`
/// read-only.
pub fn parameters(mppi: &MppiConfig, episode: &EpisodeConfig) -> graph::Parameters {
    let mut p = graph::Parameters::new();
    for name in SETTABLE {
        let value = value_of(name, mppi, episode).expect("every settable name has a value");
        let n = name.to_string();
        let (range, description) = spec(name).expect("every settable name has a range");
        p = p
            .settable(name, value, move |v: &ParameterValue| parse(&n, v))
            .describe(name, description, Some(range));
    }
    p.constrain("noise_sigma", "three numbers: phi, theta, l")
        .read_only(
            "seed",
            ParameterValue::Integer(mppi.seed as i64),
            check_seed,
        )
        .describe(
            "seed",
            "the sampling noise's random seed (set it on the command line)",
            None,
        )
        .read_only(
            "r_g",
            ParameterValue::Double(mppi.r_g),
            |_: &ParameterValue| Ok(()),
        )
        .describe(
            "r_g",
            "radius of gyration weighting the angle in the pose cost, m (from the NeRF contour)",
            None,
        )
}

/// The `--ros-args -p` values `ros` gives the node `fqn`, applied as the node applies them as it
/// starts (they win over its flags and config file): how `nerfpush replay-check` runs MPPI with
/// the settings the node ran with.
pub fn apply_overrides(
    ros: &graph::ros_args::RosArgs,
    fqn: &str,
    mppi: &mut MppiConfig,
    episode: &mut EpisodeConfig,
) -> Result<(), String> {
    use graph::ros_args::typed_value;
    for o in ros.overrides_for(fqn) {
        match o.name.as_str() {
            "seed" => {
                let v = typed_value(&o, &ParameterValue::Integer(0))?;
                check_seed(&v)?;
                if let ParameterValue::Integer(i) = v {
                    mppi.seed = i as u64;
                }
            }
            "r_g" => match typed_value(&o, &ParameterValue::Double(0.0))? {
                ParameterValue::Double(r) => mppi.r_g = r,
                v => return Err(format!("r_g {v:?} is not a length")),
            },
            name if SETTABLE.contains(&name) => {
                let declared = value_of(name, mppi, episode).expect("a settable name");
                parse(name, &typed_value(&o, &declared)?)?.apply(mppi, episode);
            }
            _ => {}
        }
    }
    Ok(())
}

/// A seed is a non-negative integer (`-p seed:=-1` is refused, not wrapped).
pub fn check_seed(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Integer(i) if *i >= 0 => Ok(()),
        other => Err(format!("seed {other:?} is not a non-negative integer")),
    }
}

/// A `rcl_interfaces/msg/ParameterValue` as recorded in a bag's `/parameter_events`, as the
/// node's parameter services take it.
pub fn from_msg(v: &nerfpush_msgs::ParameterValue) -> ParameterValue {
    match v.r#type {
        1 => ParameterValue::Boolean(v.bool_value),
        2 => ParameterValue::Integer(v.integer_value),
        3 => ParameterValue::Double(v.double_value),
        4 => ParameterValue::String(v.string_value.clone()),
        5 => ParameterValue::ByteArray(v.byte_array_value.clone()),
        6 => ParameterValue::BooleanArray(v.bool_array_value.clone()),
        7 => ParameterValue::IntegerArray(v.integer_array_value.clone()),
        8 => ParameterValue::DoubleArray(v.double_array_value.clone()),
        9 => ParameterValue::StringArray(v.string_array_value.clone()),
        _ => ParameterValue::NotSet,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_in_range_are_taken_and_others_refused_with_the_reason() {
        let (mut m, mut e) = (MppiConfig::default(), EpisodeConfig::default());
        parse("samples", &ParameterValue::Integer(300))
            .unwrap()
            .apply(&mut m, &mut e);
        parse("max_pushes", &ParameterValue::Integer(4))
            .unwrap()
            .apply(&mut m, &mut e);
        parse(
            "noise_sigma",
            &ParameterValue::DoubleArray(vec![0.5, 0.3, 0.1]),
        )
        .unwrap()
        .apply(&mut m, &mut e);
        assert_eq!(
            (m.samples, e.max_pushes, m.noise_sigma),
            (300, 4, [0.5, 0.3, 0.1])
        );
        let refused = |name: &str, v: ParameterValue| parse(name, &v).unwrap_err();
        assert_eq!(
            refused("samples", ParameterValue::Integer(0)),
            "samples 0 is not in [1, 100000]"
        );
        assert!(refused("temperature", ParameterValue::Double(0.0)).contains("(0, "));
        assert!(refused("temperature", ParameterValue::Double(f64::NAN)).contains("NaN"));
        assert!(refused("samples", ParameterValue::String("many".into())).contains("integer"));
        assert!(refused("noise_sigma", ParameterValue::DoubleArray(vec![1.0])).contains("three"));
        assert!(refused(
            "noise_sigma",
            ParameterValue::DoubleArray(vec![1.0, -1.0, 0.0])
        )
        .contains("noise_sigma[1]"));
        assert!(check_seed(&ParameterValue::Integer(-1)).is_err());
        assert!(check_seed(&ParameterValue::Integer(7)).is_ok());
        // Every settable parameter reads back what it was set to.
        for name in SETTABLE {
            let v = value_of(name, &m, &e).unwrap();
            parse(name, &v).unwrap().apply(&mut m, &mut e);
            assert_eq!(value_of(name, &m, &e), Some(v), "{name}");
        }
    }
}

//! A node's own parameters, as rclcpp users know them: each declared with its value, either
//! settable while the node runs (`ros2 param set`), its new value checked and turned into what
//! the node needs, or read-only (set on the command line, `--ros-args -p`, and refused later).
//!
//! It hides two things of ros2-client's: the set action runs once for every declared value as
//! the node is created (that is not a change: nothing is checked or delivered), and a
//! `--ros-args` value is set right after (a change like a later one, delivered). Accepted
//! changes wait in [`Changes`] for the node's loop, the latest per parameter.
//!
//! Each may carry a description and a numeric [`Range`], which `ros2 param describe` shows; a
//! node checks its values against the same [`Range`] ([`Range::int_of`], [`Range::double_of`]), so
//! what is described is what is refused.
use ros2_client::parameters::{NumericRange, ParameterDescriptor, ParameterType};
use ros2_client::{NodeOptions, ParameterValue};
use rustdds::mio1::Waker;
use std::any::Any;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

type Accept = dyn Fn(&ParameterValue) -> Result<Box<dyn Any + Send>, String> + Send + Sync;

struct Entry {
    value: ParameterValue,
    read_only: bool,
    accept: Box<Accept>,
    description: String,
    constraints: String,
    range: Option<Range>,
}

/// A numeric parameter's bounds: the range `ros2 param describe` shows, and the check of a new
/// value, whose refusal names them (`samples 0 is not in [1, 100000]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Integers in `[lo, hi]`.
    Int { lo: i64, hi: i64 },
    /// Finite numbers in `[lo, hi]`, or in `(lo, hi]` when `open_lo`.
    Double { lo: f64, hi: f64, open_lo: bool },
}

impl Range {
    /// Integers in `[lo, hi]`.
    pub const fn int(lo: i64, hi: i64) -> Range {
        Range::Int { lo, hi }
    }

    /// Numbers in `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range::Double {
            lo,
            hi,
            open_lo: false,
        }
    }

    /// Numbers in `(lo, hi]`: above `lo`.
    pub const fn above(lo: f64, hi: f64) -> Range {
        Range::Double {
            lo,
            hi,
            open_lo: true,
        }
    }

    /// `v` as an integer in the range, or why it is refused.
    pub fn int_of(&self, name: &str, v: &ParameterValue) -> Result<i64, String> {
        let (Range::Int { lo, hi }, ParameterValue::Integer(i)) = (self, v) else {
            return Err(format!("{name} takes an integer, not {v:?}"));
        };
        if (*lo..=*hi).contains(i) {
            Ok(*i)
        } else {
            Err(format!("{name} {i} is not in {self}"))
        }
    }

    /// `v` (a number; an integer is taken as one) in the range, or why it is refused.
    pub fn double_of(&self, name: &str, v: &ParameterValue) -> Result<f64, String> {
        let x = match v {
            ParameterValue::Double(x) => *x,
            ParameterValue::Integer(i) => *i as f64,
            other => return Err(format!("{name} takes a number, not {other:?}")),
        };
        let Range::Double { lo, hi, open_lo } = *self else {
            return Err(format!("{name} takes an integer, not {v:?}"));
        };
        let above = if open_lo { x > lo } else { x >= lo };
        if x.is_finite() && above && x <= hi {
            Ok(x)
        } else {
            Err(format!("{name} {x} is not in {self}"))
        }
    }

    /// As rcl_interfaces describes it: the closed range, and in words what it cannot say (an
    /// open lower bound).
    fn describe(&self) -> (NumericRange, String) {
        match *self {
            Range::Int { lo, hi } => (
                NumericRange::IntegerRange {
                    from_value: lo,
                    to_value: hi,
                    step: 0,
                },
                String::new(),
            ),
            Range::Double { lo, hi, open_lo } => (
                NumericRange::FloatingPointRange {
                    from_value: lo,
                    to_value: hi,
                    step: 0.0,
                },
                if open_lo {
                    format!("greater than {lo}")
                } else {
                    String::new()
                },
            ),
        }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Range::Int { lo, hi } => write!(f, "[{lo}, {hi}]"),
            Range::Double { lo, hi, open_lo } => {
                write!(f, "{}{lo}, {hi}]", if *open_lo { "(" } else { "[" })
            }
        }
    }
}

/// The parameters a node declares (see the module doc).
#[derive(Default)]
pub struct Parameters {
    entries: BTreeMap<String, Entry>,
}

impl Parameters {
    pub fn new() -> Parameters {
        Parameters::default()
    }

    /// `name`, declared as `value`, settable while the node runs: `accept` checks a new value
    /// (its error is the refusal's reason) and makes the `T` [`Changes::take`] gives.
    pub fn settable<T: Send + 'static>(
        self,
        name: &str,
        value: ParameterValue,
        accept: impl Fn(&ParameterValue) -> Result<T, String> + Send + Sync + 'static,
    ) -> Parameters {
        self.with(name, value, false, accept)
    }

    /// `name`, declared as `value`, set on the command line only: `accept` checks that value;
    /// a set while the node runs is refused as read-only.
    pub fn read_only<T: Send + 'static>(
        self,
        name: &str,
        value: ParameterValue,
        accept: impl Fn(&ParameterValue) -> Result<T, String> + Send + Sync + 'static,
    ) -> Parameters {
        self.with(name, value, true, accept)
    }

    fn with<T: Send + 'static>(
        mut self,
        name: &str,
        value: ParameterValue,
        read_only: bool,
        accept: impl Fn(&ParameterValue) -> Result<T, String> + Send + Sync + 'static,
    ) -> Parameters {
        let accept: Box<Accept> =
            Box::new(move |v| accept(v).map(|t| Box::new(t) as Box<dyn Any + Send>));
        self.entries.insert(
            name.to_string(),
            Entry {
                value,
                read_only,
                accept,
                description: String::new(),
                constraints: String::new(),
                range: None,
            },
        );
        self
    }

    /// Describes the declared parameter `name` for `ros2 param describe`: what it is, and its
    /// range, the one its check uses. A name not declared yet is a mistake in the node (it
    /// panics in debug builds; in release the description is dropped).
    pub fn describe(mut self, name: &str, description: &str, range: Option<Range>) -> Parameters {
        debug_assert!(
            self.entries.contains_key(name),
            "{name} is described before it is declared"
        );
        if let Some(e) = self.entries.get_mut(name) {
            e.description = description.to_string();
            e.range = range;
        }
        self
    }

    /// Adds, in words, a constraint `ros2 param describe` shows that a range cannot say (a
    /// list's length, a value's meaning).
    pub fn constrain(mut self, name: &str, constraint: &str) -> Parameters {
        debug_assert!(
            self.entries.contains_key(name),
            "{name} is constrained before it is declared"
        );
        if let Some(e) = self.entries.get_mut(name) {
            e.constraints = constraint.to_string();
        }
        self
    }

    /// What `ros2 param describe` shows of each declared parameter.
    fn descriptors(&self) -> Vec<ParameterDescriptor> {
        self.entries
            .iter()
            .map(|(name, e)| {
                let (range, implied) = e
                    .range
                    .map(|r| r.describe())
                    .unwrap_or((NumericRange::NotSpecified, String::new()));
                let additional_constraints = [implied, e.constraints.clone()]
                    .into_iter()
                    .filter(|c| !c.is_empty())
                    .collect::<Vec<_>>()
                    .join("; ");
                ParameterDescriptor {
                    name: name.clone(),
                    param_type: ParameterType::NotSet,
                    description: e.description.clone(),
                    additional_constraints,
                    read_only: e.read_only,
                    dynamic_typing: false,
                    range,
                }
            })
            .collect()
    }

    /// The options that declare these parameters, the set action, and the handle that moves the
    /// action from node creation (`Phase::Creating`) to the command line's values and then to
    /// run time.
    pub(crate) fn into_options(self, options: NodeOptions) -> (NodeOptions, PhaseHandle, Changes) {
        let phase = PhaseHandle(Arc::new(AtomicU8::new(Phase::Creating as u8)));
        let changes = Changes::default();
        let mut options = options;
        for (name, e) in &self.entries {
            options = options.declare_parameter(name, e.value.clone());
        }
        for d in self.descriptors() {
            options = options.describe_parameter(d);
        }
        let entries = self.entries;
        let (phase_in, changes_in) = (phase.clone(), changes.clone());
        let options = options.parameter_set_action(Box::new(move |name, value| {
            let Some(e) = entries.get(name) else {
                return Ok(());
            };
            match phase_in.get() {
                Phase::Creating => Ok(()),
                Phase::Running if e.read_only => {
                    Err(format!("{name} is read-only: set it on the command line"))
                }
                Phase::CommandLine | Phase::Running => {
                    let t = (e.accept)(value)?;
                    changes_in.put(name, t);
                    Ok(())
                }
            }
        }));
        (options, phase, changes)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum Phase {
    Creating = 0,
    CommandLine = 1,
    Running = 2,
}

#[derive(Clone)]
pub(crate) struct PhaseHandle(Arc<AtomicU8>);

impl PhaseHandle {
    pub(crate) fn set(&self, p: Phase) {
        self.0.store(p as u8, Ordering::SeqCst);
    }

    fn get(&self) -> Phase {
        match self.0.load(Ordering::SeqCst) {
            0 => Phase::Creating,
            1 => Phase::CommandLine,
            _ => Phase::Running,
        }
    }
}

/// Accepted parameter changes not yet taken by the node's loop, the latest per parameter; a
/// [`crate::wait::WaitSet`] they are added to wakes on each.
#[derive(Clone, Default)]
pub struct Changes {
    values: Arc<Mutex<BTreeMap<String, Box<dyn Any + Send>>>>,
    waker: Arc<Mutex<Option<Arc<Waker>>>>,
}

impl Changes {
    fn put(&self, name: &str, value: Box<dyn Any + Send>) {
        self.values.lock().unwrap().insert(name.to_string(), value);
        if let Some(w) = self.waker.lock().unwrap().as_ref() {
            let _ = w.wake();
        }
    }

    /// Wakes `waker` on every accepted change from now on.
    pub(crate) fn wake(&self, waker: Arc<Waker>) {
        *self.waker.lock().unwrap() = Some(waker);
    }

    /// The latest accepted value of `name` since the last take, as its `accept` made it. `None`
    /// when there is none (or when `T` is not what `accept` makes).
    pub fn take<T: 'static>(&self, name: &str) -> Option<T> {
        let v = self.values.lock().unwrap().remove(name)?;
        v.downcast::<T>().ok().map(|b| *b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_checks_what_it_describes() {
        let k = Range::int(1, 100_000);
        assert_eq!(k.int_of("samples", &ParameterValue::Integer(300)), Ok(300));
        assert_eq!(
            k.int_of("samples", &ParameterValue::Integer(0)),
            Err("samples 0 is not in [1, 100000]".to_string())
        );
        assert!(k
            .int_of("samples", &ParameterValue::Double(3.0))
            .unwrap_err()
            .contains("takes an integer"));
        let t = Range::above(0.0, 1e6);
        assert_eq!(t.double_of("t", &ParameterValue::Double(0.5)), Ok(0.5));
        assert_eq!(t.double_of("t", &ParameterValue::Integer(2)), Ok(2.0));
        assert_eq!(
            t.double_of("t", &ParameterValue::Double(0.0)),
            Err("t 0 is not in (0, 1000000]".to_string())
        );
        assert!(t.double_of("t", &ParameterValue::Double(f64::NAN)).is_err());
        assert_eq!(
            Range::closed(0.0, 10.0).double_of("w", &ParameterValue::Double(0.0)),
            Ok(0.0)
        );
        // rcl_interfaces has closed ranges only: the open bound is said in words.
        assert_eq!(
            t.describe(),
            (
                NumericRange::FloatingPointRange {
                    from_value: 0.0,
                    to_value: 1e6,
                    step: 0.0
                },
                "greater than 0".to_string()
            )
        );
    }

    #[test]
    fn descriptors_carry_description_range_constraints_and_read_only() {
        let p = Parameters::new()
            .settable("k", ParameterValue::Integer(3), |_: &ParameterValue| Ok(()))
            .describe("k", "rollouts", Some(Range::int(1, 9)))
            .constrain("k", "odd")
            .read_only("seed", ParameterValue::Integer(1), |_: &ParameterValue| {
                Ok(())
            });
        let d = p.descriptors();
        assert_eq!(d.len(), 2);
        let k = d.iter().find(|d| d.name == "k").unwrap();
        assert_eq!(
            (
                k.description.as_str(),
                k.additional_constraints.as_str(),
                k.read_only
            ),
            ("rollouts", "odd", false)
        );
        assert_eq!(
            k.range,
            NumericRange::IntegerRange {
                from_value: 1,
                to_value: 9,
                step: 0
            }
        );
        let seed = d.iter().find(|d| d.name == "seed").unwrap();
        assert!(
            seed.read_only
                && seed.description.is_empty()
                && seed.range == NumericRange::NotSpecified
        );
    }
}

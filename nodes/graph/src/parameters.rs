//! A node's own parameters, as rclcpp users know them: each declared with its value, either
//! settable while the node runs (`ros2 param set`), its new value checked and turned into what
//! the node needs, or read-only (set on the command line, `--ros-args -p`, and refused later).
//!
//! It hides two things of ros2-client's: the set action runs once for every declared value as
//! the node is created (that is not a change: nothing is checked or delivered), and a
//! `--ros-args` value is set right after (a change like a later one, delivered). Accepted
//! changes wait in [`Changes`] for the node's loop, the latest per parameter.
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
            },
        );
        self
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

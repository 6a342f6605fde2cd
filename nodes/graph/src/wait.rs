//! A node's loop that sleeps until it has something to do: a [`WaitSet`] holds the node's inputs
//! (subscriptions, service servers, an action server's services, its parameter [`Changes`]) and
//! blocks until one of them has news, rclcpp's executor in small; [`spin`] runs a node's step
//! on every wake-up until SIGINT/SIGTERM.
//!
//! DDS readers signal new data edge-triggered (a byte on a socket pair that `take` drains), so a
//! step must take everything that is there before it waits again, as every node's step does
//! (`while let Some(..) = try_take()`).
use crate::error::system;
use crate::parameters::Changes;
use crate::Result;
use rustdds::mio1::event::Source;
use rustdds::mio1::{Events, Interest, Poll, Token, Waker};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The longest a wait lasts without news: the stop flag (set by a signal handler, which cannot
/// wake the poll) is looked at this often.
pub const STOP_CHECK: Duration = Duration::from_millis(100);

const WAKER: Token = Token(usize::MAX);

/// The inputs a node's loop waits on (see the module doc).
pub struct WaitSet {
    poll: Poll,
    events: Events,
    waker: Arc<Waker>,
    sources: usize,
}

impl WaitSet {
    pub fn new() -> Result<WaitSet> {
        let poll = Poll::new().map_err(system("creating a poll"))?;
        let waker =
            Arc::new(Waker::new(poll.registry(), WAKER).map_err(system("creating a waker"))?);
        Ok(WaitSet {
            poll,
            events: Events::with_capacity(16),
            waker,
            sources: 0,
        })
    }

    /// Wakes the set when `source` has news. A source is in one set at a time.
    pub fn add<S: Source + ?Sized>(&mut self, source: &mut S) -> Result<&mut WaitSet> {
        self.poll
            .registry()
            .register(source, Token(self.sources), Interest::READABLE)
            .map_err(system("adding a source to a wait set"))?;
        self.sources += 1;
        Ok(self)
    }

    /// Wakes the set when a parameter change is accepted.
    pub fn add_changes(&mut self, changes: &Changes) -> &mut WaitSet {
        changes.wake(Arc::clone(&self.waker));
        self
    }

    /// What another thread calls to wake the set.
    pub fn waker(&self) -> Arc<Waker> {
        Arc::clone(&self.waker)
    }

    /// Blocks until a source has news, the waker is woken, or `timeout` passes (at most
    /// [`STOP_CHECK`]); returns whether anything woke it.
    pub fn wait(&mut self, timeout: Duration) -> bool {
        match self
            .poll
            .poll(&mut self.events, Some(timeout.min(STOP_CHECK)))
        {
            Ok(()) => !self.events.is_empty(),
            // A signal (the stop flag's) interrupts the wait: the caller looks at the flag.
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => true,
            Err(e) => {
                tracing::warn!("waiting for the node's inputs: {e}");
                std::thread::sleep(timeout.min(STOP_CHECK));
                false
            }
        }
    }
}

/// What a step wants after it ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// To run again when an input has news.
    OnInput,
    /// To run again when an input has news or `Duration` has passed (a timer, a retry).
    Within(Duration),
}

/// Runs `step` until `stop`: once at the start, then every time `set` wakes or the step's own
/// deadline passes. The first error ends the loop, and is returned: `E` is the step's own error
/// type (a node's `anyhow::Error`, graph's [`crate::Error`], ...).
pub fn spin<E>(
    set: &mut WaitSet,
    stop: &AtomicBool,
    mut step: impl FnMut() -> Result<Next, E>,
) -> Result<(), E> {
    while !stop.load(Ordering::Relaxed) {
        let timeout = match step()? {
            Next::OnInput => STOP_CHECK,
            Next::Within(d) => d,
        };
        if stop.load(Ordering::Relaxed) {
            break;
        }
        set.wait(timeout);
    }
    Ok(())
}

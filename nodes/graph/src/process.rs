//! What every node binary does around its work: stop on SIGINT/SIGTERM, and turn an error into a
//! message on stderr and a failing exit status; and, for the programs that start nodes (tests,
//! benchmarks), a child process that is stopped when its guard is dropped.
use crate::error::system;
use crate::Result;
use std::process::{Child, Command};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// SIGINT/SIGTERM set the flag; the node's loop checks it and shuts down cleanly.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .map_err(system("installing a signal handler"))?;
    }
    Ok(stop)
}

/// The exit status of a binary's `run`: its error, with causes, on stderr (printed with `{:#}`, so
/// an `anyhow::Error` shows its whole chain).
pub fn exit_code<E: std::fmt::Display>(result: Result<(), E>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Sends SIGINT to `child` (a node's Ctrl-C), by kill(1) rather than libc: no unsafe for one
/// signal to our own child.
pub fn interrupt(child: &Child) {
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
}

/// A child process that does not outlive its guard: on drop it gets SIGINT and `grace` to exit
/// (a node's clean shutdown: its bag closed, its DDS endpoints disposed), then SIGKILL.
/// `ChildGuard::new` kills at once.
#[derive(Debug)]
pub struct ChildGuard {
    child: Child,
    grace: Duration,
}

impl ChildGuard {
    /// Killed (SIGKILL) when dropped.
    pub fn new(child: Child) -> ChildGuard {
        ChildGuard {
            child,
            grace: Duration::ZERO,
        }
    }

    /// Sent SIGINT when dropped, and killed if it has not exited within `grace`.
    pub fn interrupt_first(child: Child, grace: Duration) -> ChildGuard {
        ChildGuard { child, grace }
    }
}

impl std::ops::Deref for ChildGuard {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.child
    }
}

impl std::ops::DerefMut for ChildGuard {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.child
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if !self.grace.is_zero() && matches!(self.child.try_wait(), Ok(None)) {
            interrupt(&self.child);
            let until = Instant::now() + self.grace;
            while Instant::now() < until {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

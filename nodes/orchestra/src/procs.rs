//! Node processes started as a user starts them: each binary from beside `nerfpush`, its log
//! lines prefixed with its name, stopped with SIGINT (then SIGKILL if it hangs), and watched for
//! dying.
use crate::{Error, Result};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub struct Proc {
    pub name: String,
    child: Child,
    exited: Option<ExitStatus>,
}

/// A set of processes; dropping it stops them.
#[derive(Default)]
pub struct Procs {
    procs: Vec<Proc>,
}

fn prefix_lines(name: String, stream: impl std::io::Read + Send + 'static) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            eprintln!("[{name}] {line}");
        }
    });
}

impl Procs {
    pub fn new() -> Procs {
        Procs::default()
    }

    /// Starts `binary` (a sibling of this executable) as `name`, with `args` and extra `env`;
    /// its stdout and stderr go to this process's stderr, line by line, prefixed `[name]`.
    pub fn spawn(
        &mut self,
        name: &str,
        binary: &str,
        args: &[String],
        env: &[(String, String)],
    ) -> Result<()> {
        let exe = sibling_binary(binary)?;
        let mut cmd = Command::new(&exe);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn().map_err(|cause| Error::System {
            what: format!("starting {name} ({})", exe.display()),
            cause,
        })?;
        prefix_lines(name.to_string(), child.stdout.take().unwrap());
        prefix_lines(name.to_string(), child.stderr.take().unwrap());
        self.procs.push(Proc {
            name: name.to_string(),
            child,
            exited: None,
        });
        Ok(())
    }

    /// The first process that has exited since the last call, with its status.
    pub fn dead(&mut self) -> Option<(String, ExitStatus)> {
        for p in &mut self.procs {
            if p.exited.is_none() {
                if let Ok(Some(s)) = p.child.try_wait() {
                    p.exited = Some(s);
                    return Some((p.name.clone(), s));
                }
            }
        }
        None
    }

    /// SIGINT to the processes whose name starts with `prefix`, then waits up to `timeout` for
    /// each, then SIGKILL.
    pub fn stop_matching(&mut self, prefix: &str, timeout: Duration) -> Result<()> {
        let mut failed = Vec::new();
        for p in self
            .procs
            .iter_mut()
            .filter(|p| p.name.starts_with(prefix) && p.exited.is_none())
        {
            graph::process::interrupt(&p.child);
        }
        let deadline = Instant::now() + timeout;
        for p in self
            .procs
            .iter_mut()
            .filter(|p| p.name.starts_with(prefix) && p.exited.is_none())
        {
            loop {
                if let Ok(Some(s)) = p.child.try_wait() {
                    p.exited = Some(s);
                    break;
                }
                if Instant::now() >= deadline {
                    let _ = p.child.kill();
                    p.exited = p.child.wait().ok();
                    failed.push(p.name.clone());
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        if failed.is_empty() {
            Ok(())
        } else {
            Err(Error::Process(format!(
                "{} did not stop within {:.0} s of SIGINT and were killed",
                failed.join(", "),
                timeout.as_secs_f64()
            )))
        }
    }

    /// Stops every process (SIGINT, then SIGKILL after `timeout`).
    pub fn stop_all(&mut self, timeout: Duration) -> Result<()> {
        self.stop_matching("", timeout)
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        let _ = self.stop_all(Duration::from_secs(5));
    }
}

/// A binary built beside this one (`panda_sim`, `surface_server`, ...).
pub fn sibling_binary(name: &str) -> Result<std::path::PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        return Err(Error::Invalid(format!(
            "{} not found beside {} (cargo build --bins)",
            path.display(),
            exe.display()
        )));
    }
    Ok(path)
}

//! Child processes of the launcher: spawned in their own process group
//! (so a terminal Ctrl-C reaches only the launcher, which shuts them down
//! in order), killed if the launcher dies (PR_SET_PDEATHSIG), and killed on
//! drop if still running.

use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Outcome {
    Running,
    Exited {
        code: i32,
    },
    Signaled {
        signal: i32,
    },
    /// Did not stop when asked; the launcher killed it.
    KilledByLauncher,
}

impl Outcome {
    pub fn failed(&self) -> bool {
        !matches!(self, Outcome::Exited { code: 0 } | Outcome::Running)
    }
}

pub struct Child {
    pub role: &'static str,
    pub id: Option<u32>,
    pub log: PathBuf,
    pub pid: u32,
    proc: tokio::process::Child,
    pub outcome: Outcome,
    /// How it was started, to start it again (a restart fault).
    args: Vec<String>,
    env: Vec<(&'static str, String)>,
    /// Its death was planned (a kill or restart fault): not a failure.
    pub planned_exit: bool,
}

fn outcome_of(status: std::process::ExitStatus) -> Outcome {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => Outcome::Exited { code },
        (None, Some(signal)) => Outcome::Signaled { signal },
        _ => Outcome::Exited { code: -1 },
    }
}

impl Child {
    pub fn spawn(
        role: &'static str,
        id: Option<u32>,
        args: &[String],
        env: &[(&'static str, String)],
        log: &Path,
    ) -> anyhow::Result<Self> {
        let file = std::fs::File::create(log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let proc = Self::start(role, args, env, file)?;
        let pid = proc.id().unwrap_or(0);
        Ok(Self {
            role,
            id,
            log: log.to_path_buf(),
            pid,
            proc,
            outcome: Outcome::Running,
            args: args.to_vec(),
            env: env.to_vec(),
            planned_exit: false,
        })
    }

    /// Start it again with the same arguments (after a planned kill); its
    /// log goes on in the same file.
    pub fn respawn(&mut self) -> anyhow::Result<()> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.log)
            .with_context(|| format!("cannot open {}", self.log.display()))?;
        self.proc = Self::start(self.role, &self.args, &self.env, file)?;
        self.pid = self.proc.id().unwrap_or(0);
        self.outcome = Outcome::Running;
        Ok(())
    }

    /// Send `signal` to it, if it runs.
    pub fn signal(&self, signal: i32) {
        if self.outcome == Outcome::Running && self.pid > 0 {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe {
                libc::kill(self.pid as i32, signal);
            }
        }
    }

    fn start(
        role: &'static str,
        args: &[String],
        env: &[(&'static str, String)],
        file: std::fs::File,
    ) -> anyhow::Result<tokio::process::Child> {
        let exe = std::env::current_exe().context("cannot find the halo executable")?;
        let err = file.try_clone()?;
        let mut cmd = tokio::process::Command::new(exe);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(file)
            .stderr(err)
            .kill_on_drop(true)
            .process_group(0);
        // Plant credentials go only where `env` puts them: never inherit the
        // launcher's own (a deputy must not hold the mission secret).
        cmd.env_remove(super::plant_keys::SECRET_ENV)
            .env_remove(super::plant_keys::KEY_ENV);
        for (k, v) in env {
            cmd.env(k, v);
        }
        if std::env::var("RUST_LOG").map_or(true, |v| v.trim().is_empty()) {
            cmd.env("RUST_LOG", "info");
        }
        // SAFETY: prctl is async-signal-safe; the closure allocates nothing.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
        cmd.spawn().with_context(|| format!("cannot start {role}"))
    }

    pub fn name(&self) -> String {
        match self.id {
            Some(i) => format!("{} {i}", self.role),
            None => self.role.to_string(),
        }
    }

    /// Non-blocking: has it exited?
    pub fn poll(&mut self) -> bool {
        if self.outcome != Outcome::Running {
            return true;
        }
        match self.proc.try_wait() {
            Ok(Some(st)) => {
                self.outcome = outcome_of(st);
                true
            }
            _ => false,
        }
    }

    pub async fn wait(&mut self) -> Outcome {
        if self.outcome == Outcome::Running {
            self.outcome = match self.proc.wait().await {
                Ok(st) => outcome_of(st),
                Err(_) => Outcome::Exited { code: -1 },
            };
        }
        self.outcome.clone()
    }

    pub fn terminate(&self) {
        if self.outcome == Outcome::Running && self.pid > 0 {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe {
                libc::kill(self.pid as i32, libc::SIGTERM);
            }
        }
    }

    /// SIGTERM, wait up to `grace`, then SIGKILL.
    pub async fn stop(&mut self, grace: Duration) -> Outcome {
        if self.poll() {
            return self.outcome.clone();
        }
        self.terminate();
        match tokio::time::timeout(grace, self.wait()).await {
            Ok(o) => o,
            Err(_) => {
                let _ = self.proc.start_kill();
                let _ = self.proc.wait().await;
                self.outcome = Outcome::KilledByLauncher;
                self.outcome.clone()
            }
        }
    }

    /// Last lines of the child's log, for error messages.
    pub fn log_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }
}

/// Wait until something listens on 127.0.0.1:`port`, or the child exits.
pub async fn wait_listening(
    child: &mut Child,
    port: u16,
    patience: Duration,
) -> anyhow::Result<()> {
    let deadline = tokio::time::Instant::now() + patience;
    loop {
        if tokio::net::TcpStream::connect(("127.0.0.1", port))
            .await
            .is_ok()
        {
            return Ok(());
        }
        if child.poll() {
            anyhow::bail!(
                "{} exited ({:?}) before listening on port {port}:\n{}",
                child.name(),
                child.outcome,
                child.log_tail(20)
            );
        }
        if tokio::time::Instant::now() >= deadline {
            anyhow::bail!(
                "{} did not listen on port {port} within {:?}:\n{}",
                child.name(),
                patience,
                child.log_tail(20)
            );
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

//! Process guard and helpers shared by the end-to-end tests.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub const HALO: &str = env!("CARGO_BIN_EXE_halo");

/// A spawned process that is SIGKILLed when dropped, and whose captured
/// output (and the run's logs) is printed if the test is failing.
pub struct Proc {
    pub name: String,
    child: Option<Child>,
    pub out_dir: Option<PathBuf>,
    stdout_path: PathBuf,
}

pub fn test_dir(name: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("e2e");
    let d = base.join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create test dir");
    d
}

impl Proc {
    pub fn spawn(name: &str, args: &[&str], out_dir: Option<&Path>, capture: &Path) -> Self {
        let stdout = std::fs::File::create(capture).expect("create capture file");
        let stderr = stdout.try_clone().expect("clone capture file");
        let child = Command::new(HALO)
            .args(args)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .expect("spawn halo");
        Self {
            name: name.to_string(),
            child: Some(child),
            out_dir: out_dir.map(Path::to_path_buf),
            stdout_path: capture.to_path_buf(),
        }
    }

    /// Guard a child started some other way (e.g. through `ip netns exec`).
    pub fn adopt(name: &str, child: Child, capture: &Path) -> Self {
        Self {
            name: name.to_string(),
            child: Some(child),
            out_dir: None,
            stdout_path: capture.to_path_buf(),
        }
    }

    /// SIGTERM: ask it to stop.
    pub fn terminate(&self) {
        if let Some(c) = &self.child {
            // SAFETY: kill(2) on our own child's pid.
            unsafe {
                libc::kill(c.id() as i32, libc::SIGTERM);
            }
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// Wait for exit, failing the test after `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        let child = self.child.as_mut().expect("child");
        loop {
            if let Some(st) = child.try_wait().expect("try_wait") {
                return st;
            }
            if Instant::now() > deadline {
                panic!("{} did not exit within {timeout:?}", self.name);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn output(&self) -> String {
        std::fs::read_to_string(&self.stdout_path).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        if std::thread::panicking() {
            eprintln!("----- {} output -----\n{}", self.name, self.output());
            if let Some(dir) = &self.out_dir {
                if let Ok(entries) = std::fs::read_dir(dir.join("logs")) {
                    for e in entries.flatten() {
                        let text = std::fs::read_to_string(e.path()).unwrap_or_default();
                        let lines: Vec<&str> = text.lines().collect();
                        let tail = lines[lines.len().saturating_sub(40)..].join("\n");
                        eprintln!("----- {} (last 40 lines) -----\n{tail}", e.path().display());
                    }
                }
            }
        }
    }
}

/// Wait until `path` exists and parses as JSON.
pub fn wait_json(path: &Path, timeout: Duration) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(t) = std::fs::read_to_string(path) {
            if let Ok(v) = serde_json::from_str(&t) {
                return v;
            }
        }
        if Instant::now() > deadline {
            panic!("{} did not appear within {timeout:?}", path.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn read_json(path: &Path) -> Value {
    let t =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("parse {}: {e}", path.display()))
}

/// Write a scenario file into `dir`.
pub fn scenario(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("test-scenario.toml");
    std::fs::write(&p, text).expect("write scenario");
    p
}

pub fn agent(summary: &Value, id: u64) -> &Value {
    summary["agents"]
        .as_array()
        .expect("agents")
        .iter()
        .find(|a| a["id"].as_u64() == Some(id))
        .unwrap_or_else(|| panic!("no agent {id} in summary"))
}

/// Deputy `id`'s record in `processes` (of `processes.json` or `summary.json`).
pub fn agent_process(processes: &Value, id: u64) -> &Value {
    processes["processes"]
        .as_array()
        .expect("processes")
        .iter()
        .find(|p| p["role"] == "agent" && p["id"].as_u64() == Some(id))
        .unwrap_or_else(|| panic!("no agent {id} in processes"))
}

/// Deputy `id`'s pid, for a test that signals it.
pub fn agent_pid(processes: &Value, id: u64) -> i32 {
    agent_process(processes, id)["pid"]
        .as_i64()
        .unwrap_or_else(|| panic!("agent {id} has no pid")) as i32
}

pub fn state(v: &Value) -> [f64; 6] {
    let a = v.as_array().expect("state array");
    assert_eq!(a.len(), 6);
    let mut out = [0.0; 6];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().expect("number");
    }
    out
}

/// Wait until the run has logged at least one progress line in the dynamics log
/// showing ticks are flowing (a deputy joined).
pub fn wait_for_log(path: &Path, needle: &str, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    loop {
        if std::fs::read_to_string(path).is_ok_and(|t| t.contains(needle)) {
            return;
        }
        if Instant::now() > deadline {
            panic!(
                "{needle:?} did not appear in {} within {timeout:?}",
                path.display()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `halo up --json` into `dir/run`, in its own mission namespace.
pub fn up(name: &str, dir: &Path, extra: &[&str]) -> Proc {
    let out = dir.join("run");
    let mission = format!("t-{name}-{}", std::process::id());
    let mut args = vec![
        "up",
        "--json",
        "--out",
        out.to_str().expect("utf8 path"),
        "--mission",
        &mission,
    ];
    args.extend_from_slice(extra);
    Proc::spawn(name, &args, Some(&out), &dir.join("up.out"))
}

/// Generous bound for a whole debug-build mission on a loaded 2-core machine.
pub const LONG: Duration = Duration::from_secs(240);

/// The connection flags of a running `halo up`, from its processes.json.
pub fn net_of(procs: &Value) -> halo_link::NetArgs {
    let field = |k: &str| {
        procs[k]
            .as_str()
            .unwrap_or_else(|| panic!("processes.json has no {k}: {procs}"))
            .to_string()
    };
    halo_link::NetArgs {
        mission: field("mission"),
        plant: field("plant"),
        radio: field("radio"),
        lease_ms: 10_000,
        // The run's operator login (a secured radio; none with --insecure).
        radio_login: procs["auth"]
            .as_str()
            .map(|d| std::path::PathBuf::from(d).join("radio-operator")),
        zenoh_cfg: Vec::new(),
    }
}

/// A tokio runtime for a test's own zenoh client.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("tokio runtime")
}

/// Run `halo ARGS` to completion (60 s at most): success and output.
pub fn run(dir: &std::path::Path, name: &str, args: &[&str]) -> (bool, String) {
    let mut p = Proc::spawn(name, args, None, &dir.join(format!("{name}.out")));
    let ok = p.wait(Duration::from_secs(60)).success();
    (ok, p.output())
}

/// Run `halo ARGS`: it must fail, say `expect`, and not panic.
pub fn refused(dir: &std::path::Path, name: &str, args: &[&str], expect: &str) {
    let (ok, out) = run(dir, name, args);
    assert!(!ok, "{name}: succeeded\n{out}");
    assert!(out.contains(expect), "{name}: no {expect:?} in\n{out}");
    assert!(!out.contains("panicked"), "{name}: {out}");
}

/// The last line of `out` that is a JSON object.
pub fn last_json(out: &str) -> serde_json::Value {
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in {out}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

/// `halo keys --out DIR/keys --agents n`: the run's plant credentials, for
/// a mission with deputies started by hand (pass the directory to `halo up
/// --plant-keys`).
pub fn plant_keys(dir: &Path, n: u32) -> PathBuf {
    let keys = dir.join("keys");
    let n = n.to_string();
    let mut k = Proc::spawn(
        "keys",
        &[
            "keys",
            "--out",
            keys.to_str().expect("utf8 path"),
            "--agents",
            &n,
            "--json",
        ],
        None,
        &dir.join("keys.out"),
    );
    assert!(k.wait(Duration::from_secs(30)).success(), "{}", k.output());
    keys
}

/// How a hand-started deputy differs from the run's own (None: as the run).
#[derive(Default)]
pub struct HandStart<'a> {
    /// Its radio endpoint.
    pub radio: Option<&'a str>,
    /// Its crosslinks' `--peer`s (default: every deputy in processes.json).
    pub peers: Option<&'a [String]>,
    /// Its scenario file (default: the run's scenario.toml).
    pub scenario: Option<&'a Path>,
}

/// Start deputy `id` by hand into the running mission of `procs` (its
/// processes.json), on the run's scenario and plant bus, with its plant
/// key from `keys`, changed as `how` says. Its `agent-<id>.json` is
/// written to `dir`.
pub fn hand_started_agent(dir: &Path, procs: &Value, id: u32, keys: &Path, how: HandStart) -> Proc {
    let HandStart {
        radio,
        peers,
        scenario,
    } = how;
    let field = |k: &str| {
        procs[k]
            .as_str()
            .unwrap_or_else(|| panic!("processes.json has no {k}"))
            .to_string()
    };
    let (mission, plant) = (field("mission"), field("plant"));
    let radio = radio.map_or_else(|| field("radio"), str::to_string);
    let id_s = id.to_string();
    let key = keys.join(format!("plant-key-{id}"));
    let scenario = scenario.map_or_else(|| dir.join("run/scenario.toml"), Path::to_path_buf);
    // Its own crosslink, connected to every deputy the launcher started
    // (none connects to it, so any free port will do).
    let crosslink = "tcp/127.0.0.1:0".to_string();
    let peers: Vec<String> = match peers {
        Some(p) => p.to_vec(),
        None => crosslinks(procs),
    };
    // Its RTA record (agent-<id>.json) goes to `dir`, not the run's folder:
    // the launcher may write summary.json before this deputy has exited.
    let mut args = vec![
        "--crosslink",
        crosslink.as_str(),
        "--out",
        dir.to_str().expect("utf8 path"),
    ];
    // Its logins, where the run's logins hold one for it (`halo keys`).
    let auth = procs["auth"].as_str().map(std::path::PathBuf::from);
    let logins = auth.map(|a| {
        (
            a.join(format!("radio-deputy-{id}")).display().to_string(),
            a.join("fleet").display().to_string(),
        )
    });
    if let Some((l, f)) = &logins {
        if Path::new(l).exists() {
            args.extend(["--radio-login", l.as_str(), "--fleet-login", f.as_str()]);
        }
    }
    for p in &peers {
        args.extend(["--peer", p.as_str()]);
    }
    Proc::spawn(
        &format!("agent {id}, started by hand"),
        &[
            &[
                "agent",
                "--id",
                &id_s,
                "--scenario",
                scenario.to_str().expect("utf8 path"),
                "--mission",
                &mission,
                "--plant",
                &plant,
                "--radio",
                &radio,
                "--plant-key-file",
                key.to_str().expect("utf8 path"),
            ],
            &args[..],
        ]
        .concat(),
        None,
        &dir.join(format!("agent{id}.out")),
    )
}

/// The pid of the (first) process with `role` in processes.json.
pub fn pid_of(procs: &Value, role: &str) -> i32 {
    procs["processes"]
        .as_array()
        .expect("processes")
        .iter()
        .find(|p| p["role"] == role)
        .and_then(|p| p["pid"].as_i64())
        .unwrap_or_else(|| panic!("no {role} pid in {procs}")) as i32
}

/// Every deputy's crosslink endpoint, from processes.json (deputy k at k−1).
pub fn crosslinks(procs: &Value) -> Vec<String> {
    procs["crosslinks"]
        .as_array()
        .expect("processes.json lists the crosslinks")
        .iter()
        .map(|v| v.as_str().expect("an endpoint").to_string())
        .collect()
}

/// A mission (scenario `text`) of which `halo up` starts `started`
/// deputies, with plant credentials for `total` so the others can be
/// started by hand: the launcher, its processes.json, and the keys folder.
pub fn up_leaving_room(
    name: &str,
    dir: &Path,
    text: &str,
    started: u32,
    total: u32,
) -> (Proc, Value, PathBuf) {
    let sc = scenario(dir, text);
    let keys = plant_keys(dir, total);
    let started = started.to_string();
    let p = up(
        name,
        dir,
        &[
            "--scenario",
            sc.to_str().expect("utf8 path"),
            "--agents",
            &started,
            "--plant-keys",
            keys.to_str().expect("utf8 path"),
        ],
    );
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    (p, procs, keys)
}

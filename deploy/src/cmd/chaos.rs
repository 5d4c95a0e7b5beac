//! `halo chaos`: fly a matrix of fault scenarios, each a whole `halo up`
//! mission in its own network namespace, and judge each on what matters:
//! collisions and hard breaches from the truth, telemetry records lost,
//! how fast each fault was detected and recovered from.

use anyhow::Context;
use clap::Args;
use halo_world::scenario::faults::{Fault, FaultKind, FaultTarget};
use halo_world::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The built-in matrix.
pub const DEFAULT_MATRIX: &str = include_str!("../../../scenarios/chaos.toml");

#[derive(Debug, Args)]
#[command(
    after_help = "The matrix (`--print-matrix` shows the built-in one, scenarios/chaos.toml):\n  \
[base.<section>]   any scenario fields every row starts from\n  \
[[row]]            name = \"…\", ci = true|false, set = [\"section.key=value\", …],\n                     \
faults = [{ target = \"crosslink:1-2\", kind = \"black-hole\", at_s = 400.0, for_s = 800.0 }, …],\n                     \
commands = [{ at_s = 550.0, deputy = 2, timeout_s = 8.0,\n                                  \
command = { rta-set-enabled = { constraint = \"sun_keep_out\", enabled = false } } }, …]\n\n\
Fault targets: ground:K, crosslink:J-K, partition:A,B/C,ground, deputy:K, ground, dynamics.\n\
Fault kinds: black-hole, reset, delay (delay_ms, jitter_ms), loss (loss_percent; iptables, root), bandwidth (rate_kbps)\n\
on links; kill, stop, restart on processes. Commands: as a scenario's [[commands]] (see scenarios/default.toml).\n\n\
Each row is a whole mission (`halo up`) in its own network namespace (`unshare -n`, as root; otherwise on\n\
the host's loopback, still apart by ports and mission names). A row breaks an invariant when there is a\n\
collision, a hard breach on the true state, a telemetry record the ground knows it is missing, a fault that\n\
could not be applied, an operator command lost (never acted on), acted on twice, or reported otherwise than\n\
its deputy logged it (column `cmd` sent:lost/duplicated/misreported; a query only needs an answer), a cut not\n\
seen lost at every end of every link it cut within links.lost_after_s + 1 s\n\
(a reset or a killed process at once; silence once it lasts past the threshold), or a link not nominal\n\
again within 3 s of the fault's end (10 s after a restart). Exit status 1 if any row does.\n\n\
Examples:\n  halo chaos                      the whole built-in matrix\n  \
halo chaos --subset ci --json    the CI subset, one JSON object\n  \
halo chaos --matrix my.toml --seeds 3"
)]
pub struct ChaosArgs {
    /// The matrix file (default: the built-in one).
    #[arg(long, value_name = "FILE")]
    pub matrix: Option<PathBuf>,
    /// Fly each row with seeds 1…K.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: u64,
    /// Only the rows marked `ci = true`.
    #[arg(long, value_parser = ["ci"])]
    pub subset: Option<String>,
    /// Only the rows whose name contains this.
    #[arg(long)]
    pub only: Option<String>,
    /// Where each row's run folder goes (default: runs/chaos-<UTC time>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the matrix and exit.
    #[arg(long)]
    pub print_matrix: bool,
    /// One JSON object (the rows) instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Matrix {
    #[serde(default)]
    base: toml::Table,
    row: Vec<Row>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Row {
    name: String,
    #[serde(default)]
    ci: bool,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    faults: Vec<Fault>,
    /// The operator's plan: commands sent on mission time (`[[commands]]`).
    #[serde(default)]
    commands: Vec<halo_world::scenario::operator::PlannedCommand>,
}

/// One row's verdict.
#[derive(Debug, Serialize)]
pub struct Verdict {
    pub name: String,
    pub seed: u64,
    pub run: String,
    pub faults: usize,
    /// Per fault: seconds from its start until every end of every link it
    /// cut saw the link lost (None: nothing to detect, e.g. a short delay).
    pub detection_s: Vec<Option<f64>>,
    /// Per fault: seconds from its end until every such link was nominal.
    pub recovery_s: Vec<Option<f64>>,
    pub collisions: u64,
    pub hard_breaches: u64,
    /// Records the ground knows it is missing (gaps), and those dropped on
    /// board and reported.
    pub records_missing: u64,
    pub records_dropped_reported: u64,
    /// Operator commands planned and sent; of them, those no deputy ever
    /// acted on (lost), acted on more than once (duplicated), or whose
    /// outcome at the operator differs from the deputy's (misreported).
    pub commands: usize,
    pub commands_lost: usize,
    pub commands_duplicated: usize,
    pub commands_misreported: usize,
    pub coverage: f64,
    pub parks: usize,
    pub ok: bool,
    pub broken: Vec<String>,
}

fn load_matrix(path: Option<&Path>) -> anyhow::Result<Matrix> {
    let text = match path {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?
        }
        None => DEFAULT_MATRIX.to_string(),
    };
    let m: Matrix =
        toml::from_str(&text).context("not a chaos matrix (see `halo chaos --help`)")?;
    anyhow::ensure!(!m.row.is_empty(), "the matrix has no [[row]]");
    Ok(m)
}

/// The row's scenario: the base, its `set`s, its faults, the seed.
fn row_scenario(dir: &Path, base: &toml::Table, row: &Row, seed: u64) -> anyhow::Result<Scenario> {
    let base_path = dir.join("base.toml");
    std::fs::write(&base_path, toml::to_string(base)?)?;
    let mut sc = Scenario::load_with(Some(&base_path), &row.set)
        .with_context(|| format!("row {:?}", row.name))?;
    sc.mission.seed = seed;
    sc.faults = row.faults.clone();
    sc.commands = row.commands.clone();
    sc.validate()
        .with_context(|| format!("row {:?}", row.name))?;
    for f in &sc.faults {
        f.check_fleet(sc.agents.count).map_err(anyhow::Error::msg)?;
    }
    Ok(sc)
}

/// May this process make network namespaces (root, with `unshare`)?
fn can_unshare() -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    root && std::process::Command::new("unshare")
        .args(["-n", "true"])
        .status()
        .is_ok_and(|s| s.success())
}

/// Fly one mission with `halo up` (in its own network namespace if `netns`).
fn fly(scenario: &Path, out: &Path, mission: &str, netns: bool) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("cannot find the halo executable")?;
    let log = std::fs::File::create(out.with_extension("log"))?;
    let mut cmd = if netns {
        // A fresh namespace has its loopback down.
        let mut c = std::process::Command::new("unshare");
        c.args([
            "-n",
            "--",
            "sh",
            "-c",
            "ip link set lo up && exec \"$0\" \"$@\"",
        ]);
        c.arg(&exe);
        c
    } else {
        std::process::Command::new(&exe)
    };
    cmd.args(["up", "--json", "--mission", mission, "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .stdout(log.try_clone()?)
        .stderr(log)
        .stdin(std::process::Stdio::null());
    // A row that breaks its invariants exits non-zero: judged below, from its files.
    cmd.status().context("cannot start `halo up`")?;
    Ok(())
}

/// The records of the links a fault cuts, in `summary.json` → `links`.
fn affected<'a>(links: &'a [Value], t: &FaultTarget) -> Vec<&'a Value> {
    let dep = |k: u32| serde_json::json!({ "deputy": k });
    let ground = serde_json::json!("ground");
    let is = |l: &Value, a: &Value, b: &Value| {
        (&l["seen_by"] == a && &l["peer"] == b) || (&l["seen_by"] == b && &l["peer"] == a)
    };
    let node = |n: &str| {
        if n == "ground" {
            ground.clone()
        } else {
            n.parse::<u32>().map(dep).unwrap_or(Value::Null)
        }
    };
    links
        .iter()
        .filter(|l| match t {
            FaultTarget::GroundLink(k) => is(l, &dep(*k), &ground),
            FaultTarget::Crosslink(j, k) => is(l, &dep(*j), &dep(*k)),
            FaultTarget::Partition(a, b) => a
                .iter()
                .any(|x| b.iter().any(|y| is(l, &node(x), &node(y)))),
            FaultTarget::Deputy(k) => l["peer"] == dep(*k),
            FaultTarget::Ground => l["peer"] == ground,
            FaultTarget::Dynamics => false,
        })
        .collect()
}

/// Seconds from `from_unix` to the first transition to `to` in `l`.
fn first(l: &Value, to: &str, from_unix: f64) -> Option<f64> {
    l["transitions"]
        .as_array()?
        .iter()
        .filter(|t| t["to"] == to)
        .filter_map(|t| t["unix_s"].as_f64())
        .find(|&u| u >= from_unix - 0.05)
        .map(|u| (u - from_unix).max(0.0))
}

/// Seconds from `from_unix` until every one of `ends` had gone `to`: the
/// slowest end; None if one never did.
fn worst_end(ends: &[&Value], to: &str, from_unix: f64) -> Option<f64> {
    ends.iter()
        .map(|l| first(l, to, from_unix))
        .try_fold(0.0, |w: f64, t| t.map(|t| w.max(t)))
}

fn judge(name: &str, seed: u64, run: &Path, sc: &Scenario) -> Verdict {
    let read = |f: &str| -> Value {
        std::fs::read_to_string(run.join(f))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(Value::Null)
    };
    let (s, g) = (read("summary.json"), read("ground.json"));
    let mut broken = Vec::new();
    if s.is_null() {
        broken.push(format!("no summary.json (see {}.log)", run.display()));
    }
    let links: Vec<Value> = s["links"].as_array().cloned().unwrap_or_default();
    let faults: Vec<Value> = s["faults"].as_array().cloned().unwrap_or_default();
    let lost_after = sc.links.lost_after_s;
    let (mut detection_s, mut recovery_s) = (Vec::new(), Vec::new());
    for f in &faults {
        let (Ok(target), Ok(kind)) = (
            serde_json::from_value::<FaultTarget>(f["target"].clone()),
            serde_json::from_value::<FaultKind>(f["kind"].clone()),
        ) else {
            broken.push(format!("unreadable fault record {f}"));
            continue;
        };
        if let Some(n) = f["note"].as_str() {
            broken.push(format!("{target} {kind} not applied: {n}"));
        }
        let start = f["started_unix_s"].as_f64().unwrap_or(0.0);
        let end = f["ended_unix_s"].as_f64();
        let lasted = end.map_or(f64::INFINITY, |e| e - start);
        let ends = affected(&links, &target);
        // Detected: a cut (or a pause, or a death) that lasted past the
        // lost threshold is seen lost at every end that kept running.
        let cuts = matches!(
            kind,
            FaultKind::BlackHole
                | FaultKind::Reset
                | FaultKind::Stop
                | FaultKind::Kill
                | FaultKind::Restart
        );
        // A closed connection (reset, a killed process) is seen at once,
        // however short; silence only once it lasts past the threshold.
        let closes = matches!(
            kind,
            FaultKind::Reset | FaultKind::Kill | FaultKind::Restart
        );
        let detected = if cuts && (closes || lasted > lost_after + 1.0) && !ends.is_empty() {
            let worst = worst_end(&ends, "lost", start);
            match worst {
                Some(w) if w <= lost_after + 1.0 => {}
                Some(w) => broken.push(format!(
                    "{target} {kind}: detected after {w:.2} s (> lost_after_s + 1 s)"
                )),
                None => broken.push(format!("{target} {kind}: not seen lost at every end")),
            }
            worst
        } else {
            None
        };
        detection_s.push(detected);
        let recovered = match (end, cuts && kind != FaultKind::Kill) {
            (Some(e), true) if !ends.is_empty() => {
                let worst = worst_end(&ends, "nominal", e);
                // A restarted process needs its start-up too.
                let allowed = 3.0 + if kind == FaultKind::Restart { 7.0 } else { 0.0 };
                match worst {
                    Some(w) if w <= allowed => {}
                    Some(w) => broken.push(format!(
                        "{target} {kind}: nominal again only after {w:.2} s (> {allowed} s)"
                    )),
                    None => broken.push(format!("{target} {kind}: a link never came back")),
                }
                worst
            }
            _ => None,
        };
        recovery_s.push(recovered);
    }
    let collisions = s["collisions"].as_u64().unwrap_or(0);
    let hard = s["hard_violations"].as_u64().unwrap_or(0);
    if collisions > 0 {
        broken.push(format!("{collisions} collisions"));
    }
    if hard > 0 {
        broken.push(format!("{hard} hard breaches (true state)"));
    }
    let deps: Vec<Value> = g["deputies"].as_array().cloned().unwrap_or_default();
    let missing: u64 = deps
        .iter()
        .flat_map(|d| d["missing"].as_array().cloned().unwrap_or_default())
        .filter_map(|r| Some(r[1].as_u64()? - r[0].as_u64()? + 1))
        .sum();
    if missing > 0 {
        broken.push(format!("{missing} telemetry records missing at the ground"));
    }
    let dropped: u64 = deps
        .iter()
        .filter_map(|d| d["records"]["abandoned"].as_u64())
        .sum();
    if s["ok"] != true && broken.is_empty() {
        broken.push("halo up reported a failure (see processes in summary.json)".to_string());
    }
    let cmd = judge_commands(run, &s);
    broken.extend(cmd.broken);
    let parks = s["rta"].as_array().map_or(0, |r| {
        r.iter()
            .map(|a| a["ground_parks"].as_array().map_or(0, Vec::len))
            .sum()
    });
    Verdict {
        name: name.to_string(),
        seed,
        run: run.display().to_string(),
        faults: faults.len(),
        detection_s,
        recovery_s,
        collisions,
        hard_breaches: hard,
        records_missing: missing,
        records_dropped_reported: dropped,
        commands: cmd.sent,
        commands_lost: cmd.lost,
        commands_duplicated: cmd.duplicated,
        commands_misreported: cmd.misreported,
        coverage: s["coverage_fraction"].as_f64().unwrap_or(0.0),
        parks,
        ok: broken.is_empty(),
        broken,
    }
}

/// What became of the operator's planned commands, from both ends.
struct CommandVerdict {
    sent: usize,
    lost: usize,
    duplicated: usize,
    misreported: usize,
    broken: Vec<String>,
}

/// Each planned command (`summary.json` → `commands`) against what its
/// deputy logged acting on (`agent-<id>.json` → `commands`, by request id).
fn judge_commands(run: &Path, summary: &Value) -> CommandVerdict {
    let planned: Vec<Value> = summary["commands"].as_array().cloned().unwrap_or_default();
    let mut v = CommandVerdict {
        sent: planned.len(),
        lost: 0,
        duplicated: 0,
        misreported: 0,
        broken: Vec::new(),
    };
    // Each deputy's own record, read once.
    let mut logs: std::collections::BTreeMap<u64, Value> = std::collections::BTreeMap::new();
    for p in &planned {
        let (Some(request), Some(deputy)) = (p["request"].as_u64(), p["deputy"].as_u64()) else {
            v.broken.push(format!("unreadable command record {p}"));
            continue;
        };
        let log = logs.entry(deputy).or_insert_with(|| {
            std::fs::read_to_string(run.join(format!("agent-{deputy}.json")))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(Value::Null)
        });
        let acted: Vec<&Value> = log["commands"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter(|e| e["request"].as_u64() == Some(request))
                    .collect()
            })
            .unwrap_or_default();
        let status = p["status"].as_str().unwrap_or("?");
        // A query changes nothing and is not logged on board: it only needs an answer.
        let query =
            serde_json::from_value::<halo_proto::command::CommandBody>(p["command"].clone())
                .is_ok_and(|b| b.is_query());
        if query {
            if !matches!(status, "applied" | "refused") {
                v.lost += 1;
                v.broken.push(format!(
                    "query {request} to deputy {deputy} unanswered ({status})"
                ));
            }
            continue;
        }
        match acted.as_slice() {
            [] => {
                v.lost += 1;
                v.broken.push(format!(
                    "command {request} to deputy {deputy} lost: the deputy never acted on it (operator: {status})"
                ));
            }
            [one] => {
                if one["status"].as_str() != Some(status) {
                    v.misreported += 1;
                    v.broken.push(format!(
                        "command {request} to deputy {deputy}: the operator was told {status}, the deputy {}",
                        one["status"]
                    ));
                }
            }
            more => {
                v.duplicated += 1;
                v.broken.push(format!(
                    "command {request} acted on {} times by deputy {deputy}",
                    more.len()
                ));
            }
        }
    }
    v
}

fn secs(v: &[Option<f64>]) -> String {
    if v.is_empty() {
        return "-".into();
    }
    v.iter()
        .map(|x| x.map_or("-".to_string(), |s| format!("{s:.2}")))
        .collect::<Vec<_>>()
        .join(",")
}

pub fn run(args: ChaosArgs) -> anyhow::Result<ExitCode> {
    if args.print_matrix {
        match &args.matrix {
            Some(p) => print!("{}", std::fs::read_to_string(p)?),
            None => print!("{DEFAULT_MATRIX}"),
        }
        return Ok(ExitCode::SUCCESS);
    }
    let m = load_matrix(args.matrix.as_deref())?;
    let rows: Vec<Row> = m
        .row
        .iter()
        .filter(|r| args.subset.is_none() || r.ci)
        .filter(|r| {
            args.only
                .as_ref()
                .is_none_or(|o| r.name.contains(o.as_str()))
        })
        .cloned()
        .collect();
    anyhow::ensure!(!rows.is_empty(), "no row of the matrix matches");
    let out = args.out.clone().unwrap_or_else(|| {
        let d = crate::launch::default_out();
        d.with_file_name(format!(
            "chaos-{}",
            d.file_name().and_then(|n| n.to_str()).unwrap_or("run")
        ))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let netns = can_unshare();
    if !netns {
        eprintln!("warning: not root (or no `unshare`): the rows run on this host's loopback, apart by ports and mission names only");
    }
    let total = rows.len() as u64 * args.seeds;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} rows  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut verdicts = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        for seed in 1..=args.seeds {
            bar.set_message(format!("{} (seed {seed})", row.name));
            let dir = out.join(format!("{:02}-s{seed}", i + 1));
            std::fs::create_dir_all(&dir)?;
            let sc = row_scenario(&dir, &m.base, row, seed)?;
            let sc_path = dir.join("scenario.toml");
            std::fs::write(&sc_path, sc.to_toml())?;
            let run_dir = dir.join("run");
            fly(
                &sc_path,
                &run_dir,
                &format!("chaos-{}-{}-{seed}", std::process::id(), i + 1),
                netns,
            )?;
            let v = judge(&row.name, seed, &run_dir, &sc);
            if !v.ok {
                bar.println(format!(
                    "row {:?} seed {seed} broke: {}",
                    row.name,
                    v.broken.join("; ")
                ));
            }
            verdicts.push(v);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let all_ok = verdicts.iter().all(|v| v.ok);
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "ok": all_ok, "netns": netns, "out": out.display().to_string(), "rows": verdicts })
        );
    } else {
        println!(
            "{:<40} {:>4} {:>6} {:>14} {:>14} {:>5} {:>5} {:>7} {:>9} {:>8} {:>5}  verdict",
            "scenario",
            "seed",
            "faults",
            "detected [s]",
            "recovered [s]",
            "coll",
            "hard",
            "missing",
            "cmd l/d/m",
            "coverage",
            "parks",
        );
        for v in &verdicts {
            println!(
                "{:<40} {:>4} {:>6} {:>14} {:>14} {:>5} {:>5} {:>7} {:>9} {:>7.1}% {:>5}  {}",
                v.name,
                v.seed,
                v.faults,
                secs(&v.detection_s),
                secs(&v.recovery_s),
                v.collisions,
                v.hard_breaches,
                v.records_missing,
                format!(
                    "{}:{}/{}/{}",
                    v.commands, v.commands_lost, v.commands_duplicated, v.commands_misreported
                ),
                100.0 * v.coverage,
                v.parks,
                if v.ok {
                    "ok".to_string()
                } else {
                    format!("BROKEN: {}", v.broken.join("; "))
                }
            );
        }
        println!("runs: {}", out.display());
    }
    Ok(if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

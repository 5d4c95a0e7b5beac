//! `halo policies --verify`: does this build still train the shipped
//! policies? Each network's recorded training command is replayed for its
//! first few log rows and compared with the committed log, so a change that
//! alters training (an environment, a reward, a learner) is caught the day
//! it lands, in seconds rather than the training's minutes.

use anyhow::{bail, Context};
use clap::Parser;
use halo_flight::policy;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A recorded `halo train …` line (the manifests' `training.<net>.command`).
#[derive(Debug, Parser)]
struct Recorded {
    #[command(subcommand)]
    command: RecordedCommand,
}

#[derive(Debug, clap::Subcommand)]
enum RecordedCommand {
    Train(super::train::TrainArgs),
}

/// One network's replay: the rows compared and the first that differs.
struct Replay {
    set: String,
    net: String,
    rows: usize,
    /// (row number from 1, shipped line, replayed line).
    differs: Option<(usize, String, String)>,
}

pub fn run(names: &[String], rows: u64, json_out: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(rows >= 1, "--rows must be at least 1");
    let dirs: Vec<PathBuf> = if names.is_empty() {
        policy::list().into_iter().map(|(d, _)| d).collect()
    } else {
        names
            .iter()
            .map(|n| policy::resolve(n))
            .collect::<Result<_, _>>()?
    };
    if dirs.is_empty() {
        bail!("no policy sets found to verify");
    }
    let mut out = Vec::new();
    for dir in &dirs {
        out.extend(verify_set(dir, rows)?);
    }
    let ok = out.iter().all(|r| r.differs.is_none());
    if json_out {
        let v: Vec<_> = out
            .iter()
            .map(|r| {
                json!({"set": r.set, "network": r.net, "rows": r.rows, "identical": r.differs.is_none(),
                    "first_difference": r.differs.as_ref().map(|(k, a, b)| json!({"row": k, "shipped": a, "replayed": b}))})
            })
            .collect();
        println!("{}", json!({"ok": ok, "networks": v}));
    } else {
        for r in &out {
            match &r.differs {
                None => println!("{:<20} {:<16} {} rows identical", r.set, r.net, r.rows),
                Some((k, a, b)) => println!(
                    "{:<20} {:<16} DIFFERS at row {k}:\n    shipped  {a}\n    replayed {b}",
                    r.set, r.net
                ),
            }
        }
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Replay every network of the set in `dir` that records its own training.
fn verify_set(dir: &Path, rows: u64) -> anyhow::Result<Vec<Replay>> {
    let m = policy::Policy::read_manifest(dir)?;
    let Some(training) = m.training.as_object() else {
        bail!("{}: the manifest records no training", dir.display());
    };
    let mut out = Vec::new();
    for (net, t) in training {
        if let Some(from) = t.get("shared_from").and_then(|v| v.as_str()) {
            tracing::info!("{}: {net} is {from}'s, verified there", m.name);
            continue;
        }
        let command = t
            .get("command")
            .and_then(|c| c.as_str())
            .with_context(|| format!("{}: training.{net} records no command", dir.display()))?;
        let shipped = read_rows(&dir.join(format!("train-{net}.csv")), rows)?;
        let scratch = std::env::temp_dir().join(format!(
            "halo-verify-{}-{}-{net}",
            std::process::id(),
            m.name
        ));
        let _ = std::fs::remove_dir_all(&scratch);
        let result = replay(dir, command, &scratch, rows);
        let replayed =
            result.and_then(|()| read_rows(&scratch.join(format!("train-{net}.csv")), rows));
        let _ = std::fs::remove_dir_all(&scratch);
        let replayed = replayed.with_context(|| format!("{}: replaying {net}", m.name))?;
        let differs = (0..shipped.len().max(replayed.len())).find_map(|k| {
            let (a, b) = (shipped.get(k), replayed.get(k));
            (a != b).then(|| {
                let show = |l: Option<&String>| l.cloned().unwrap_or_else(|| "(no row)".into());
                (k + 1, show(a), show(b))
            })
        });
        out.push(Replay {
            set: m.name.clone(),
            net: net.clone(),
            rows: shipped.len(),
            differs,
        });
    }
    Ok(out)
}

/// Run the first `rows` log rows of `command` (a `halo train …` line) into
/// `scratch`, which starts as a copy of the set (a planner flies the set's
/// NNCS).
fn replay(dir: &Path, command: &str, scratch: &Path, rows: u64) -> anyhow::Result<()> {
    let words: Vec<&str> = command.split_whitespace().collect();
    let RecordedCommand::Train(args) = Recorded::try_parse_from(&words)
        .with_context(|| {
            format!("the recorded command `{command}` is not a `halo train` that parses")
        })?
        .command;
    std::fs::create_dir_all(scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    for f in [policy::MANIFEST_FILE, policy::WEIGHTS_FILE] {
        std::fs::copy(dir.join(f), scratch.join(f)).with_context(|| {
            format!(
                "cannot copy {} into {}",
                dir.join(f).display(),
                scratch.display()
            )
        })?;
    }
    let mut req = args.request();
    req.out = scratch.to_path_buf();
    req.resume = false;
    req.replay_rows = Some(rows);
    // A planner that flew another set's NNCS (`--nncs-from`) replays with
    // the copy in its own set: the network it trained with, wherever the
    // source is now (a relative path was the trainer's working directory's).
    req.nncs_from = None;
    // A replay stores nothing, so it records no provenance.
    halo_learn::train(&req, &halo_learn::Provenance::default(), &halo_learn::Quiet)?;
    Ok(())
}

/// The first `rows` data rows of a training log, without the wall-clock
/// column (the last).
fn read_rows(path: &Path, rows: u64) -> anyhow::Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    anyhow::ensure!(
        header.ends_with(",wall_s"),
        "{}: expected a training log ending in wall_s, found header {header:?}",
        path.display()
    );
    Ok(lines
        .take(rows as usize)
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string())
        .collect())
}

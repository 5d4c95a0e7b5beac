//! `halo policies`: the policy sets this installation can fly, with their
//! evaluation metrics.

use anyhow::bail;
use clap::Args;
use halo_flight::policy;
use serde_json::json;
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "Where policy sets are looked for, in order: $HALO_MODELS; ./models; the models/ folder of \
the checkout this binary was built from; <dir of the halo binary>/../share/halo/models and ../models. \
A policy is named by its folder (balanced, fuel-saver, fast, docking, ...) or given as a path."
)]
pub struct PoliciesArgs {
    #[arg(long)]
    pub json: bool,
    /// Check that this build reproduces the shipped training logs: rerun the
    /// first --rows rows of each network's recorded training command (in a
    /// scratch folder; nothing is stored) and compare them with the policy's
    /// train-<network>.csv, value for value (the wall-clock column aside).
    /// Exits 1 when any network differs, naming its first differing row.
    #[arg(long)]
    pub verify: bool,
    /// --verify: log rows to replay per network (PPO: 2048 steps each; DQN:
    /// a batch of 2 missions each).
    #[arg(long, default_value_t = 3, requires = "verify")]
    pub rows: u64,
    /// --verify: only these policy sets (default: every one found).
    #[arg(requires = "verify", value_name = "NAME")]
    pub names: Vec<String>,
}

pub fn run(a: PoliciesArgs) -> anyhow::Result<ExitCode> {
    if a.verify {
        return super::verify::run(&a.names, a.rows, a.json);
    }
    let json_out = a.json;
    let list = policy::list();
    if list.is_empty() {
        bail!(
            "no policies found in {}",
            policy::model_dirs()
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut rows = Vec::new();
    for (dir, m) in list {
        match m {
            Ok(m) => rows.push(json!({
                "name": m.name, "dir": dir, "task": m.task, "description": m.description,
                "networks": m.networks.keys().collect::<Vec<_>>(), "seed": m.seed,
                "git_rev": m.git_rev, "metrics": m.metrics, "weights_sha256": m.weights_sha256,
            })),
            Err(e) => rows.push(json!({"dir": dir, "error": e.to_string()})),
        }
    }
    if json_out {
        println!("{}", serde_json::Value::Array(rows));
        return Ok(ExitCode::SUCCESS);
    }
    let w = rows
        .iter()
        .filter_map(|r| r["name"].as_str())
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(12);
    let pad = " ".repeat(w + 1);
    for r in &rows {
        if let Some(e) = r.get("error") {
            println!("{}  (unreadable: {e})", r["dir"]);
            continue;
        }
        let task = r["task"].as_str().unwrap_or("?");
        let m = &r["metrics"][task];
        let metric = |k: &str| m.get(k).and_then(|x| x.as_f64());
        println!(
            "{:<w$} {}  nets {}  rev {}",
            r["name"].as_str().unwrap_or("?"),
            task,
            r["networks"],
            r["git_rev"].as_str().unwrap_or("?"),
        );
        match (metric("success_rate"), metric("delta_v_mean_mps")) {
            (Some(s), Some(dv)) if task == "docking" => println!(
                "{pad}docking ({} episodes): success {:.1} %, Δv {:.3} m/s, time to dock {}, speed-limit violations {}",
                m["episodes"],
                100.0 * s,
                dv,
                metric("time_to_dock_median_s").map(|t| format!("{t:.0} s")).unwrap_or_else(|| "–".into()),
                m["violations"]
            ),
            (Some(s), Some(dv)) => println!(
                "{pad}{task} ({} episodes): success {:.1} %, coverage IQM {:.2} %, fleet Δv {:.3} m/s, time to 95 % {}",
                m["episodes"],
                100.0 * s,
                100.0 * metric("coverage_iqm").unwrap_or(f64::NAN),
                dv,
                metric("time_to_95_s").map(|t| format!("{t:.0} s")).unwrap_or_else(|| "–".into())
            ),
            _ => println!("{pad}(not evaluated yet: halo eval --policy NAME --task {task} --write-metrics)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

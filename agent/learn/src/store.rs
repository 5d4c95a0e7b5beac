//! Writing policy directories: each trained network is added to (or
//! replaces its namesake in) `manifest.json` + `weights.safetensors`, with
//! how it was trained and where from ([`Provenance`]); and the CSV
//! training logs.

use crate::error::LearnError;
use crate::mlp::Mlp;
use crate::objective::Objective;
use halo_flight::policy::{self, mlp_from_tensors, parse_tensors, Manifest, NetworkEntry, Policy};
use serde_json::json;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Where a training came from, recorded in the manifest.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    /// The source revision the trainer was built from (`unknown` without git).
    pub git_rev: String,
    /// The command that trained it, exactly.
    pub command: String,
}

/// A policy directory's manifest and networks by name.
pub type PolicyDir = (Manifest, BTreeMap<String, Mlp>);

/// The networks and manifest already in `dir` (no spec check), if any.
pub fn existing(dir: &Path) -> Result<Option<PolicyDir>, LearnError> {
    if !dir.join(policy::MANIFEST_FILE).is_file() {
        return Ok(None);
    }
    let m = Policy::read_manifest(dir)?;
    let w = dir.join(policy::WEIGHTS_FILE);
    let buf = std::fs::read(&w).map_err(|e| LearnError::io(&w, e))?;
    let (tensors, _) = parse_tensors(&w, &buf)?;
    let mut nets = BTreeMap::new();
    for (name, e) in &m.networks {
        nets.insert(
            name.clone(),
            mlp_from_tensors(&w, name, &e.sizes, &tensors)?,
        );
    }
    Ok(Some((m, nets)))
}

/// A network to add to a policy directory.
pub struct Stored<'a> {
    /// The policy kind (the manifest's `task`).
    pub task: &'a str,
    pub name: &'a str,
    pub entry: NetworkEntry,
    pub mlp: &'a Mlp,
    /// How it was trained (the manifest's `training.<name>`).
    pub training: serde_json::Value,
    pub seed: u64,
    pub hop_times_s: Option<Vec<f64>>,
}

/// Add or replace network `net.name` in the policy directory `dir`.
pub fn store_network(
    dir: &Path,
    obj: &Objective,
    net: Stored<'_>,
    prov: &Provenance,
) -> Result<Policy, LearnError> {
    let task = net.task;
    let (mut m, mut nets) = existing(dir)?.unwrap_or_else(|| {
        (
            Manifest {
                format: policy::FORMAT.into(),
                name: dir
                    .file_name()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_else(|| obj.name.clone()),
                task: task.into(),
                description: match task {
                    "docking" => "docking policy: PPO neural-network controller, docking RTA in the loop".into(),
                    "inspection" | "inspection-6dof" => format!(
                        "flat {task} policy: one PPO network from observation to action every 10 s (reference reward), for comparison"
                    ),
                    _ => format!(
                        "hierarchical inspection policy set, objective {:?}: DQN viewpoint planner + PPO neural-network controller",
                        obj.name
                    ),
                },
                networks: BTreeMap::new(),
                training: json!({}),
                seed: net.seed,
                git_rev: String::new(),
                metrics: json!({}),
                weights_sha256: String::new(),
                planner_hop_times_s: None,
            },
            BTreeMap::new(),
        )
    });
    m.networks.insert(net.name.into(), net.entry);
    nets.insert(net.name.into(), net.mlp.clone());
    if let Some(t) = m.training.as_object_mut() {
        // A network shared from another set keeps the revision it was trained at.
        let training = if net.training.get("git_rev").is_some() {
            net.training
        } else {
            stamped(&net.training, prov)
        };
        t.insert(net.name.into(), training);
    }
    m.git_rev = prov.git_rev.clone();
    m.seed = net.seed;
    if net.hop_times_s.is_some() {
        m.planner_hop_times_s = net.hop_times_s;
    }
    Ok(Policy::save(dir, m, &nets)?)
}

/// `v` (an object) with the revision and command that made it, so a
/// manifest says which revision trained each network and which evaluated it.
pub fn stamped(v: &serde_json::Value, prov: &Provenance) -> serde_json::Value {
    let mut v = v.clone();
    if let Some(o) = v.as_object_mut() {
        o.insert("git_rev".into(), json!(prov.git_rev));
        o.insert("command".into(), json!(prov.command));
    }
    v
}

/// The training log at `path`: continued when `resumed` (the run picks up
/// from a checkpoint), else started afresh so one log is one training.
pub fn csv_log(path: &Path, header: &str, resumed: bool) -> Result<std::fs::File, LearnError> {
    let new = !resumed || !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(resumed)
        .truncate(!resumed)
        .open(path)
        .map_err(|e| LearnError::io(path, e))?;
    if new {
        writeln!(f, "{header}").map_err(|e| LearnError::io(path, e))?;
    }
    Ok(f)
}

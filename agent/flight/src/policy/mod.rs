//! Policy inference: the networks the flight software flies and their files.
//!
//! * [`mlp`]: the forward pass;
//! * [`actions`]: multi-discrete action layout (per-head argmax);
//! * [`nncs`]: the low-level NNCS contract (observation, thrust levels);
//! * [`planner`]: the high-level planner contract (candidate features,
//!   decision log, the loaded inspection set [`planner::Nets`]);
//! * [`docking`]: the docking policy contract ([`docking::DockingNet`]);
//! * this module: policy files, and [`PolicySet`], a set as flown.
//!
//! Policy files: a directory holding `weights.safetensors` (every network's
//! layers as F64 tensors `NET.L.weight` [out, in] and `NET.L.bias` [out],
//! the PyTorch `nn.Linear` layout) and `manifest.json` (task, each
//! network's observation/action spec and layer sizes, training config,
//! seed, git revision, evaluation metrics, and the SHA-256 of the weights).
//!
//! Loading checks the hash, that every tensor matches the manifest's layer
//! sizes, and (per network, on use) that the spec the caller was built for
//! is the spec the network was trained with; any mismatch is an error
//! naming the field, never a silently wrong controller.

pub mod actions;
pub mod docking;
pub mod mlp;
pub mod nncs;
pub mod planner;

use mlp::Mlp;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "halo-policy/1";
pub const WEIGHTS_FILE: &str = "weights.safetensors";
pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
    #[error("no policy {name:?}; looked in {searched}. `halo policies` lists the shipped ones")]
    NotFound { name: String, searched: String },
    #[error("{path}: weights hash {found} does not match the manifest's {expected} (file changed after training?)")]
    Hash {
        path: PathBuf,
        expected: String,
        found: String,
    },
    #[error("policy {policy:?} has no {network:?} network (it has: {have})")]
    MissingNetwork {
        policy: String,
        network: String,
        have: String,
    },
    #[error("policy {policy:?}, network {network:?}: {field} is {found}, but this build of halo expects {expected}; retrain it with `halo train` or pick a matching policy")]
    SpecMismatch {
        policy: String,
        network: String,
        field: &'static str,
        expected: String,
        found: String,
    },
}

/// A loaded policy set, as the flight software flies it: an inspection
/// set (planner + NNCS) or a docking policy, by its manifest's task.
#[derive(Debug, Clone)]
pub enum PolicySet {
    Inspection(planner::Nets),
    Docking(docking::DockingNet),
}

impl PolicySet {
    /// Load set `name` (a name under a models directory, or a path): a
    /// manifest with task `docking` is a docking policy, any other an
    /// inspection set; each network is checked against this build's spec.
    pub fn load(name: &str) -> Result<PolicySet, PolicyError> {
        let p = Policy::open(name)?;
        Ok(if p.manifest.task == "docking" {
            PolicySet::Docking(docking::DockingNet::from_policy(&p)?)
        } else {
            PolicySet::Inspection(planner::Nets::from_policy(&p)?)
        })
    }

    pub fn name(&self) -> &str {
        match self {
            PolicySet::Inspection(n) => &n.name,
            PolicySet::Docking(d) => &d.name,
        }
    }

    /// The mission task this set flies (`mission.task`).
    pub fn task(&self) -> halo_world::scenario::Task {
        match self {
            PolicySet::Inspection(_) => halo_world::scenario::Task::Inspection,
            PolicySet::Docking(_) => halo_world::scenario::Task::Docking,
        }
    }

    /// The inspection networks, if this is an inspection set.
    pub fn inspection(&self) -> Option<&planner::Nets> {
        match self {
            PolicySet::Inspection(n) => Some(n),
            PolicySet::Docking(_) => None,
        }
    }

    /// The control step its low-level network flies at, s.
    pub fn step_s(&self) -> f64 {
        match self {
            PolicySet::Inspection(_) => planner::nncs_spec().step_s,
            PolicySet::Docking(_) => docking::DOCKING_STEP_S,
        }
    }
}

impl From<planner::Nets> for PolicySet {
    fn from(n: planner::Nets) -> Self {
        PolicySet::Inspection(n)
    }
}

/// What a network consumes and produces. Two specs must be equal for a
/// network trained against one to be used by code built for the other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSpec {
    /// Name and version of the observation layout, e.g. `nncs-v1`.
    pub obs: String,
    pub obs_len: usize,
    /// Name of the action layout, e.g. `thrust-3x3`.
    pub action: String,
    /// Categorical head sizes (policies) or `[1]` (a Q-value per candidate).
    pub heads: Vec<usize>,
    /// Decision period the network was trained at, s (0: event-driven).
    pub step_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkEntry {
    pub spec: NetworkSpec,
    /// Layer sizes, input first.
    pub sizes: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub name: String,
    /// Task the policy is for (`inspection-multi`, `docking`, …).
    pub task: String,
    pub description: String,
    pub networks: BTreeMap<String, NetworkEntry>,
    /// Reward weights and learner settings, per network.
    pub training: serde_json::Value,
    pub seed: u64,
    pub git_rev: String,
    /// Evaluation results (`halo eval --json`), filled after training.
    pub metrics: serde_json::Value,
    pub weights_sha256: String,
    /// Hop durations the planner chooses among, s (absent: the default set).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner_hop_times_s: Option<Vec<f64>>,
}

/// A loaded policy set.
#[derive(Debug, Clone)]
pub struct Policy {
    pub dir: PathBuf,
    pub manifest: Manifest,
    nets: BTreeMap<String, Mlp>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PolicyError + '_ {
    move |source| PolicyError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format_err(path: &Path, msg: impl std::fmt::Display) -> PolicyError {
    PolicyError::Format {
        path: path.to_path_buf(),
        msg: msg.to_string(),
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One named F64 tensor.
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// The tensors of an MLP under `prefix` (`prefix.L.weight`, `prefix.L.bias`).
pub fn mlp_tensors(prefix: &str, mlp: &Mlp) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    let mut o = 0;
    for (l, w) in mlp.sizes().windows(2).enumerate() {
        let (i, n) = (w[0], w[1]);
        out.push((
            format!("{prefix}.{l}.weight"),
            Tensor {
                shape: vec![n, i],
                data: mlp.params[o..o + n * i].to_vec(),
            },
        ));
        o += n * i;
        out.push((
            format!("{prefix}.{l}.bias"),
            Tensor {
                shape: vec![n],
                data: mlp.params[o..o + n].to_vec(),
            },
        ));
        o += n;
    }
    out
}

/// Rebuild an MLP of `sizes` from the tensors under `prefix`.
pub fn mlp_from_tensors(
    path: &Path,
    prefix: &str,
    sizes: &[usize],
    tensors: &BTreeMap<String, Tensor>,
) -> Result<Mlp, PolicyError> {
    let mut params = Vec::with_capacity(Mlp::param_count(sizes));
    for (l, w) in sizes.windows(2).enumerate() {
        let (i, n) = (w[0], w[1]);
        for (part, shape) in [("weight", vec![n, i]), ("bias", vec![n])] {
            let key = format!("{prefix}.{l}.{part}");
            let t = tensors
                .get(&key)
                .ok_or_else(|| format_err(path, format!("missing tensor {key}")))?;
            if t.shape != shape {
                return Err(format_err(
                    path,
                    format!("tensor {key} has shape {:?}, expected {shape:?}", t.shape),
                ));
            }
            params.extend_from_slice(&t.data);
        }
    }
    Mlp::from_parts(sizes, params).ok_or_else(|| {
        format_err(
            path,
            format!("network {prefix}: bad layer sizes {sizes:?} or non-finite weights"),
        )
    })
}

/// Write F64 tensors (and string metadata) as one safetensors file.
pub fn write_tensors(
    path: &Path,
    tensors: &[(String, Tensor)],
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>, PolicyError> {
    let bytes: Vec<(String, Vec<u8>, Vec<usize>)> = tensors
        .iter()
        .map(|(k, t)| {
            (
                k.clone(),
                t.data.iter().flat_map(|x| x.to_le_bytes()).collect(),
                t.shape.clone(),
            )
        })
        .collect();
    let views = bytes
        .iter()
        .map(|(k, b, s)| {
            TensorView::new(Dtype::F64, s.clone(), b)
                .map(|v| (k.clone(), v))
                .map_err(|e| format_err(path, e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let buf = safetensors::serialize(views, Some(metadata)).map_err(|e| format_err(path, e))?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    // Write-then-rename: an interrupted save never leaves a torn file.
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, &buf).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))?;
    Ok(buf)
}

/// Named tensors and string metadata of one safetensors file.
pub type TensorFile = (BTreeMap<String, Tensor>, HashMap<String, String>);

/// Read every F64 tensor and the metadata of a safetensors buffer.
pub fn parse_tensors(path: &Path, buf: &[u8]) -> Result<TensorFile, PolicyError> {
    let (_, meta) = SafeTensors::read_metadata(buf).map_err(|e| format_err(path, e))?;
    let st = SafeTensors::deserialize(buf).map_err(|e| format_err(path, e))?;
    let mut out = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != Dtype::F64 {
            return Err(format_err(
                path,
                format!("tensor {name} is {:?}, expected F64", view.dtype()),
            ));
        }
        let data = view
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        out.insert(
            name,
            Tensor {
                shape: view.shape().to_vec(),
                data,
            },
        );
    }
    Ok((out, meta.metadata().clone().unwrap_or_default()))
}

impl Policy {
    /// Write `nets` and the manifest (its hash filled in here) into `dir`.
    pub fn save(
        dir: &Path,
        mut manifest: Manifest,
        nets: &BTreeMap<String, Mlp>,
    ) -> Result<Policy, PolicyError> {
        let weights = dir.join(WEIGHTS_FILE);
        let mut tensors = Vec::new();
        manifest.networks.retain(|k, _| nets.contains_key(k));
        for (name, mlp) in nets {
            match manifest.networks.get(name) {
                Some(e) if e.sizes == mlp.sizes() => {}
                _ => {
                    return Err(format_err(
                        &weights,
                        format!("network {name} has no matching manifest entry"),
                    ))
                }
            }
            tensors.extend(mlp_tensors(name, mlp));
        }
        let meta = HashMap::from([("format".to_string(), FORMAT.to_string())]);
        let buf = write_tensors(&weights, &tensors, meta)?;
        manifest.format = FORMAT.into();
        manifest.weights_sha256 = sha256_hex(&buf);
        let path = dir.join(MANIFEST_FILE);
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| format_err(&path, e))?;
        std::fs::write(&path, text + "\n").map_err(io(&path))?;
        Ok(Policy {
            dir: dir.to_path_buf(),
            manifest,
            nets: nets.clone(),
        })
    }

    /// Only the manifest (for listings).
    pub fn read_manifest(dir: &Path) -> Result<Manifest, PolicyError> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| format_err(&path, e))?;
        if m.format != FORMAT {
            return Err(format_err(
                &path,
                format!("format {:?}, expected {FORMAT:?}", m.format),
            ));
        }
        Ok(m)
    }

    /// Load and verify policy `name`: a name under a models directory, or
    /// a path ([`resolve`]).
    pub fn open(name: &str) -> Result<Policy, PolicyError> {
        Self::load(&resolve(name)?)
    }

    /// Load and verify a policy directory.
    pub fn load(dir: &Path) -> Result<Policy, PolicyError> {
        let manifest = Self::read_manifest(dir)?;
        let path = dir.join(WEIGHTS_FILE);
        let buf = std::fs::read(&path).map_err(io(&path))?;
        let found = sha256_hex(&buf);
        if found != manifest.weights_sha256 {
            return Err(PolicyError::Hash {
                path,
                expected: manifest.weights_sha256.clone(),
                found,
            });
        }
        let (tensors, _) = parse_tensors(&path, &buf)?;
        let mut nets = BTreeMap::new();
        for (name, e) in &manifest.networks {
            nets.insert(
                name.clone(),
                mlp_from_tensors(&path, name, &e.sizes, &tensors)?,
            );
        }
        Ok(Policy {
            dir: dir.to_path_buf(),
            manifest,
            nets,
        })
    }

    /// The network `name`, if its spec is exactly `expected`.
    pub fn network(&self, name: &str, expected: &NetworkSpec) -> Result<&Mlp, PolicyError> {
        let policy = self.manifest.name.clone();
        let (Some(entry), Some(mlp)) = (self.manifest.networks.get(name), self.nets.get(name))
        else {
            return Err(PolicyError::MissingNetwork {
                policy,
                network: name.into(),
                have: self
                    .manifest
                    .networks
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        };
        let s = &entry.spec;
        let mismatch = |field, e: String, f: String| PolicyError::SpecMismatch {
            policy: policy.clone(),
            network: name.into(),
            field,
            expected: e,
            found: f,
        };
        if s.obs != expected.obs {
            return Err(mismatch("observation", expected.obs.clone(), s.obs.clone()));
        }
        if s.obs_len != expected.obs_len || mlp.inputs() != expected.obs_len {
            return Err(mismatch(
                "observation length",
                expected.obs_len.to_string(),
                s.obs_len.to_string(),
            ));
        }
        if s.action != expected.action {
            return Err(mismatch(
                "action",
                expected.action.clone(),
                s.action.clone(),
            ));
        }
        if s.heads != expected.heads || mlp.outputs() != expected.heads.iter().sum::<usize>() {
            return Err(mismatch(
                "action heads",
                format!("{:?}", expected.heads),
                format!("{:?}", s.heads),
            ));
        }
        if s.step_s != expected.step_s {
            return Err(mismatch(
                "decision step (s)",
                expected.step_s.to_string(),
                s.step_s.to_string(),
            ));
        }
        Ok(mlp)
    }

    /// Store one evaluation result under `metrics.<key>` and rewrite the manifest.
    pub fn set_metric(&mut self, key: &str, value: serde_json::Value) -> Result<(), PolicyError> {
        if !self.manifest.metrics.is_object() {
            self.manifest.metrics = serde_json::json!({});
        }
        if let Some(o) = self.manifest.metrics.as_object_mut() {
            o.insert(key.into(), value);
        }
        let path = self.dir.join(MANIFEST_FILE);
        let text =
            serde_json::to_string_pretty(&self.manifest).map_err(|e| format_err(&path, e))?;
        std::fs::write(&path, text + "\n").map_err(io(&path))
    }
}

/// Where policies are looked for, in order: `$HALO_MODELS`, `./models`, the
/// `models/` folder of the checkout this binary was built from,
/// `<bin>/../share/halo/models`, and `models/` beside (or above) the
/// running executable. A name found in none of them is an error listing
/// every place searched. [`list`] shows the first folder that holds any.
pub fn model_dirs() -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Some(d) = std::env::var_os("HALO_MODELS").filter(|d| !d.is_empty()) {
        v.push(PathBuf::from(d));
    }
    v.push(PathBuf::from("models"));
    // The checkout this build came from: an installed binary
    // (`cargo install --path deploy`) still finds the shipped sets.
    v.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models"));
    if let Ok(exe) = std::env::current_exe() {
        if let Some(bin) = exe.parent() {
            v.push(bin.join("../share/halo/models"));
        }
        for a in exe.ancestors().skip(1).take(4) {
            v.push(a.join("models"));
        }
    }
    v
}

/// A policy name (`balanced`) or directory (`models/balanced`, `/tmp/p`).
pub fn resolve(name: &str) -> Result<PathBuf, PolicyError> {
    let p = Path::new(name);
    if p.join(MANIFEST_FILE).is_file() {
        return Ok(p.to_path_buf());
    }
    let dirs = model_dirs();
    if !name.contains(['/', '\\']) {
        for d in &dirs {
            let c = d.join(name);
            if c.join(MANIFEST_FILE).is_file() {
                return Ok(c);
            }
        }
    }
    Err(PolicyError::NotFound {
        name: name.into(),
        searched: dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// Every policy under the first models directory that has any.
pub fn list() -> Vec<(PathBuf, Result<Manifest, PolicyError>)> {
    for d in model_dirs() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        let mut v: Vec<_> = rd
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.join(MANIFEST_FILE).is_file())
            .map(|p| {
                let m = Policy::read_manifest(&p);
                (p, m)
            })
            .collect();
        if !v.is_empty() {
            v.sort_by(|a, b| a.0.cmp(&b.0));
            return v;
        }
    }
    Vec::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> NetworkSpec {
        NetworkSpec {
            obs: "test-v1".into(),
            obs_len: 4,
            action: "three".into(),
            heads: vec![3],
            step_s: 1.0,
        }
    }

    fn manifest(sizes: &[usize]) -> Manifest {
        Manifest {
            format: String::new(),
            name: "t".into(),
            task: "test".into(),
            description: String::new(),
            networks: BTreeMap::from([(
                "pi".to_string(),
                NetworkEntry {
                    spec: spec(),
                    sizes: sizes.to_vec(),
                },
            )]),
            training: serde_json::json!({}),
            seed: 1,
            git_rev: "x".into(),
            metrics: serde_json::json!({}),
            weights_sha256: String::new(),
            planner_hop_times_s: None,
        }
    }

    #[test]
    fn save_load_round_trips_bit_for_bit_and_checks_specs_and_hash() {
        let dir = std::env::temp_dir().join(format!("halo-policy-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // Non-trivial, exactly representable parameters.
        let params = (0..Mlp::param_count(&[4, 8, 3]))
            .map(|i| ((i * 37 % 101) as f64 - 50.0) / 64.0)
            .collect();
        let mlp = Mlp::from_parts(&[4, 8, 3], params).unwrap();
        let nets = BTreeMap::from([("pi".to_string(), mlp.clone())]);
        Policy::save(&dir, manifest(&[4, 8, 3]), &nets).unwrap();
        let p = Policy::load(&dir).unwrap();
        assert_eq!(p.network("pi", &spec()).unwrap(), &mlp);
        // A different observation, action layout or step is refused, naming the field.
        for (bad, field) in [
            (
                NetworkSpec {
                    obs: "test-v2".into(),
                    ..spec()
                },
                "observation",
            ),
            (
                NetworkSpec {
                    obs_len: 5,
                    ..spec()
                },
                "observation length",
            ),
            (
                NetworkSpec {
                    heads: vec![3, 3],
                    ..spec()
                },
                "action heads",
            ),
            (
                NetworkSpec {
                    step_s: 10.0,
                    ..spec()
                },
                "decision step (s)",
            ),
        ] {
            match p.network("pi", &bad) {
                Err(PolicyError::SpecMismatch { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
        assert!(matches!(
            p.network("vf", &spec()),
            Err(PolicyError::MissingNetwork { .. })
        ));
        // A changed weights file is caught by the hash.
        let w = dir.join(WEIGHTS_FILE);
        let mut bytes = std::fs::read(&w).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&w, &bytes).unwrap();
        assert!(matches!(Policy::load(&dir), Err(PolicyError::Hash { .. })));
        // Manifest sizes that do not match the tensors are a format error.
        let mut m = Policy::read_manifest(&dir).unwrap();
        m.networks.get_mut("pi").unwrap().sizes = vec![4, 9, 3];
        let buf = write_tensors(&w, &mlp_tensors("pi", &mlp), HashMap::new()).unwrap();
        m.weights_sha256 = sha256_hex(&buf);
        std::fs::write(dir.join(MANIFEST_FILE), serde_json::to_string(&m).unwrap()).unwrap();
        assert!(matches!(
            Policy::load(&dir),
            Err(PolicyError::Format { .. })
        ));
        // Garbage is an error, not a panic.
        std::fs::write(&w, b"not a safetensors file").unwrap();
        assert!(Policy::load(&dir).is_err());
        std::fs::write(dir.join(MANIFEST_FILE), b"{").unwrap();
        assert!(Policy::load(&dir).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unknown_names_say_where_they_were_looked_for() {
        let e = resolve("no-such-policy-xyz").unwrap_err().to_string();
        assert!(e.contains("models"), "{e}");
    }
}

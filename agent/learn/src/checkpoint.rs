//! Training checkpoints: a learner's networks, optimiser moments and
//! counters in one safetensors file, so `--resume` continues exactly.

use crate::dqn::Dqn;
use crate::error::LearnError;
use crate::ppo::Ppo;
use halo_flight::policy::{mlp_from_tensors, mlp_tensors, parse_tensors, write_tensors, Tensor};
use std::collections::HashMap;
use std::path::Path;

fn missing(path: &Path, key: &str) -> LearnError {
    LearnError::Checkpoint {
        path: path.to_path_buf(),
        msg: format!("missing {key}"),
    }
}

fn wrong_length(path: &Path, key: &str) -> LearnError {
    LearnError::Checkpoint {
        path: path.to_path_buf(),
        msg: format!("{key} has the wrong length"),
    }
}

pub fn ppo_checkpoint(path: &Path, ppo: &Ppo) -> Result<(), LearnError> {
    let mut t = mlp_tensors("policy", &ppo.policy);
    t.extend(mlp_tensors("value", &ppo.value));
    for (k, opt) in [("pi_opt", &ppo.pi_opt), ("v_opt", &ppo.v_opt)] {
        for (part, data) in [("m", &opt.m), ("v", &opt.v)] {
            t.push((
                format!("{k}.{part}"),
                Tensor {
                    shape: vec![data.len()],
                    data: data.clone(),
                },
            ));
        }
    }
    let meta = HashMap::from([
        ("steps_done".into(), ppo.steps_done.to_string()),
        ("episodes_done".into(), ppo.episodes_done.to_string()),
        ("pi_opt_t".into(), ppo.pi_opt.t.to_string()),
        ("v_opt_t".into(), ppo.v_opt.t.to_string()),
    ]);
    write_tensors(path, &t, meta)?;
    Ok(())
}

pub(crate) fn meta_u64(
    meta: &HashMap<String, String>,
    k: &str,
    path: &Path,
) -> Result<u64, LearnError> {
    meta.get(k)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| LearnError::Checkpoint {
            path: path.to_path_buf(),
            msg: format!("checkpoint metadata lacks {k}"),
        })
}

pub fn ppo_restore(path: &Path, ppo: &mut Ppo) -> Result<(), LearnError> {
    let buf = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    let (t, meta) = parse_tensors(path, &buf)?;
    ppo.policy = mlp_from_tensors(path, "policy", ppo.policy.sizes(), &t)?;
    ppo.value = mlp_from_tensors(path, "value", ppo.value.sizes(), &t)?;
    for (k, opt) in [("pi_opt", &mut ppo.pi_opt), ("v_opt", &mut ppo.v_opt)] {
        for part in ["m", "v"] {
            let key = format!("{k}.{part}");
            let data = t
                .get(&key)
                .map(|x| x.data.clone())
                .ok_or_else(|| missing(path, &key))?;
            if data.len() != opt.m.len() {
                return Err(wrong_length(path, &key));
            }
            if part == "m" {
                opt.m = data;
            } else {
                opt.v = data;
            }
        }
    }
    ppo.steps_done = meta_u64(&meta, "steps_done", path)?;
    ppo.episodes_done = meta_u64(&meta, "episodes_done", path)?;
    ppo.pi_opt.t = meta_u64(&meta, "pi_opt_t", path)?;
    ppo.v_opt.t = meta_u64(&meta, "v_opt_t", path)?;
    Ok(())
}

pub fn dqn_checkpoint(
    path: &Path,
    d: &Dqn,
    decisions: u64,
    episodes: u64,
) -> Result<(), LearnError> {
    let mut t = mlp_tensors("q", &d.q);
    t.extend(mlp_tensors("target", &d.target));
    t.push((
        "opt.m".into(),
        Tensor {
            shape: vec![d.opt.m.len()],
            data: d.opt.m.clone(),
        },
    ));
    t.push((
        "opt.v".into(),
        Tensor {
            shape: vec![d.opt.v.len()],
            data: d.opt.v.clone(),
        },
    ));
    let meta = HashMap::from([
        ("decisions".into(), decisions.to_string()),
        ("episodes".into(), episodes.to_string()),
        ("grad_steps".into(), d.grad_steps.to_string()),
        ("opt_t".into(), d.opt.t.to_string()),
    ]);
    write_tensors(path, &t, meta)?;
    Ok(())
}

pub fn dqn_restore(path: &Path, d: &mut Dqn) -> Result<(u64, u64), LearnError> {
    let buf = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    let (t, meta) = parse_tensors(path, &buf)?;
    d.q = mlp_from_tensors(path, "q", d.q.sizes(), &t)?;
    d.target = mlp_from_tensors(path, "target", d.target.sizes(), &t)?;
    for part in ["m", "v"] {
        let key = format!("opt.{part}");
        let data = t
            .get(&key)
            .map(|x| x.data.clone())
            .ok_or_else(|| missing(path, &key))?;
        if data.len() != d.opt.m.len() {
            return Err(wrong_length(path, &key));
        }
        if part == "m" {
            d.opt.m = data;
        } else {
            d.opt.v = data;
        }
    }
    d.grad_steps = meta_u64(&meta, "grad_steps", path)?;
    d.opt.t = meta_u64(&meta, "opt_t", path)?;
    Ok((
        meta_u64(&meta, "decisions", path)?,
        meta_u64(&meta, "episodes", path)?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::{new_nncs, new_planner};

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("halo-ckpt-{}-{name}", std::process::id()))
    }

    #[test]
    fn checkpoints_restore_networks_moments_and_counters_exactly() {
        let mut a = new_nncs(3);
        (a.steps_done, a.episodes_done, a.pi_opt.t, a.v_opt.t) = (4096, 7, 5, 6);
        for (i, m) in a.pi_opt.m.iter_mut().enumerate() {
            *m = i as f64 * 1e-3;
        }
        let path = temp("ppo");
        ppo_checkpoint(&path, &a).unwrap();
        let mut b = new_nncs(9);
        ppo_restore(&path, &mut b).unwrap();
        assert_eq!((&b.policy, &b.value), (&a.policy, &a.value));
        assert_eq!((&b.pi_opt.m, &b.v_opt.v), (&a.pi_opt.m, &a.v_opt.v));
        assert_eq!(
            (b.steps_done, b.episodes_done, b.pi_opt.t, b.v_opt.t),
            (4096, 7, 5, 6)
        );
        // A truncated file is an error, not a panic.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        assert!(ppo_restore(&path, &mut b).is_err());
        let mut d = new_planner(4);
        d.grad_steps = 11;
        let path = temp("dqn");
        dqn_checkpoint(&path, &d, 300, 12).unwrap();
        let mut e = new_planner(5);
        assert_eq!(dqn_restore(&path, &mut e).unwrap(), (300, 12));
        assert_eq!((&e.q, &e.target, e.grad_steps), (&d.q, &d.target, 11));
        let _ = std::fs::remove_file(temp("ppo"));
        let _ = std::fs::remove_file(path);
    }
}

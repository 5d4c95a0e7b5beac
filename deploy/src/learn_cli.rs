//! `halo train`, `halo eval`, `halo policies` and `halo bench nncs`.

use crate::cli::{EvalArgs, TrainAlgo, TrainArgs, TrainTask};
use anyhow::{bail, Context};
use halo_flight::policy::planner::{nncs_spec, planner_spec, Nets};
use halo_flight::policy::{
    self, mlp_from_tensors, mlp_tensors, parse_tensors, write_tensors, Manifest, NetworkEntry,
    Policy, Tensor,
};
use halo_learn::dqn::Dqn;
use halo_learn::mlp::{Mlp, Workspace};
use halo_learn::ppo::Ppo;
use halo_learn::train::{
    self, episode, new_nncs, new_planner, planner_episode, summarize, EpisodeOutcome, Objective,
    Task,
};
use halo_proto::ControllerKind;
use halo_world::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} ({{per_sec}}, eta {{eta}}) {{msg}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// The git revision of the checkout this binary was built from (not the
/// working directory's), with `+dirty` when it has uncommitted changes;
/// `unknown` without git or the checkout.
fn git_rev() -> String {
    let src = env!("CARGO_MANIFEST_DIR");
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(src)
            .args(args)
            .output()
            .ok()
    };
    let Some(rev) = git(&["rev-parse", "--short=12", "HEAD"])
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    else {
        return "unknown".into();
    };
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|o| o.status.success() && !o.stdout.is_empty());
    if dirty {
        format!("{rev}+dirty")
    } else {
        rev
    }
}

/// The networks and manifest already in `dir` (no spec check), if any.
fn existing(dir: &Path) -> anyhow::Result<Option<(Manifest, BTreeMap<String, Mlp>)>> {
    if !dir.join(policy::MANIFEST_FILE).is_file() {
        return Ok(None);
    }
    let m = Policy::read_manifest(dir)?;
    let w = dir.join(policy::WEIGHTS_FILE);
    let buf = std::fs::read(&w).with_context(|| format!("reading {}", w.display()))?;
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

/// Add or replace network `name` in the policy directory.
#[allow(clippy::too_many_arguments)]
fn store_network(
    dir: &Path,
    obj: &Objective,
    task: &str,
    name: &str,
    entry: NetworkEntry,
    mlp: &Mlp,
    training: serde_json::Value,
    seed: u64,
    hop_times_s: Option<Vec<f64>>,
) -> anyhow::Result<Policy> {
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
                seed,
                git_rev: String::new(),
                metrics: json!({}),
                weights_sha256: String::new(),
                planner_hop_times_s: None,
            },
            BTreeMap::new(),
        )
    });
    m.networks.insert(name.into(), entry);
    nets.insert(name.into(), mlp.clone());
    if let Some(t) = m.training.as_object_mut() {
        t.insert(name.into(), training);
    }
    m.git_rev = git_rev();
    m.seed = seed;
    if hop_times_s.is_some() {
        m.planner_hop_times_s = hop_times_s;
    }
    Ok(Policy::save(dir, m, &nets)?)
}

/// The training log at `path`: continued when `resumed` (the run picks up
/// from a checkpoint), else started afresh so one log is one training.
fn csv_log(path: &Path, header: &str, resumed: bool) -> anyhow::Result<std::fs::File> {
    let new = !resumed || !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(resumed)
        .truncate(!resumed)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    if new {
        writeln!(f, "{header}")?;
    }
    Ok(f)
}

fn ppo_checkpoint(path: &Path, ppo: &Ppo) -> anyhow::Result<()> {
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

fn meta_u64(meta: &HashMap<String, String>, k: &str, path: &Path) -> anyhow::Result<u64> {
    meta.get(k)
        .and_then(|v| v.parse().ok())
        .with_context(|| format!("{}: checkpoint metadata lacks {k}", path.display()))
}

fn ppo_restore(path: &Path, ppo: &mut Ppo) -> anyhow::Result<()> {
    let buf = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (t, meta) = parse_tensors(path, &buf)?;
    ppo.policy = mlp_from_tensors(path, "policy", ppo.policy.sizes(), &t)?;
    ppo.value = mlp_from_tensors(path, "value", ppo.value.sizes(), &t)?;
    for (k, opt) in [("pi_opt", &mut ppo.pi_opt), ("v_opt", &mut ppo.v_opt)] {
        for part in ["m", "v"] {
            let key = format!("{k}.{part}");
            let data = t
                .get(&key)
                .map(|x| x.data.clone())
                .with_context(|| format!("{}: missing {key}", path.display()))?;
            if data.len() != opt.m.len() {
                bail!("{}: {key} has the wrong length", path.display());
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

fn dqn_checkpoint(path: &Path, d: &Dqn, decisions: u64, episodes: u64) -> anyhow::Result<()> {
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

fn dqn_restore(path: &Path, d: &mut Dqn) -> anyhow::Result<(u64, u64)> {
    let buf = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (t, meta) = parse_tensors(path, &buf)?;
    d.q = mlp_from_tensors(path, "q", d.q.sizes(), &t)?;
    d.target = mlp_from_tensors(path, "target", d.target.sizes(), &t)?;
    for part in ["m", "v"] {
        let key = format!("opt.{part}");
        let data = t
            .get(&key)
            .map(|x| x.data.clone())
            .with_context(|| format!("{}: missing {key}", path.display()))?;
        if data.len() != d.opt.m.len() {
            bail!("{}: {key} has the wrong length", path.display());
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

/// Train (or resume) a PPO policy on `env` and store it as network `net`.
#[allow(clippy::too_many_arguments)]
fn run_ppo<E: halo_learn::ppo::DiscreteEnv>(
    a: &TrainArgs,
    mut env: E,
    mut ppo: Ppo,
    net: &str,
    task: &str,
    spec: halo_flight::policy::NetworkSpec,
    mut training: serde_json::Value,
    obj: &Objective,
    t0: Instant,
) -> anyhow::Result<Ppo> {
    let ckpt = a.out.join(format!("{net}.checkpoint.safetensors"));
    let resumed = a.resume && ckpt.is_file();
    if resumed {
        ppo_restore(&ckpt, &mut ppo)?;
        eprintln!(
            "resuming from {} at step {}",
            ckpt.display(),
            ppo.steps_done
        );
    }
    let mut log = csv_log(
        &a.out.join(format!("train-{net}.csv")),
        "steps,episodes,mean_return,wall_s",
        resumed,
    )?;
    let pb = bar(a.steps, &format!("train {net} (PPO)"));
    pb.set_position(ppo.steps_done.min(a.steps));
    let mut updates = 0u64;
    let mut err = None;
    let mut last_ret = f64::NAN;
    ppo.train(&mut env, a.steps, |p, prog| {
        updates += 1;
        if let Some(r) = prog.mean_return {
            last_ret = r;
        }
        pb.set_position(prog.steps.min(a.steps));
        pb.set_message(format!("return {last_ret:.3}"));
        let _ = writeln!(
            log,
            "{},{},{},{:.1}",
            prog.steps,
            p.episodes_done,
            prog.mean_return.map(|r| r.to_string()).unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
        if updates.is_multiple_of(a.checkpoint_every.max(1)) {
            if let Err(e) = ppo_checkpoint(&ckpt, p) {
                err = Some(e);
            }
        }
    });
    pb.finish();
    if let Some(e) = err {
        return Err(e.context("writing the checkpoint"));
    }
    ppo_checkpoint(&ckpt, &ppo)?;
    if let Some(t) = training.as_object_mut() {
        t.insert("algo".into(), json!("ppo"));
        t.insert("steps".into(), json!(ppo.steps_done));
        t.insert("seed".into(), json!(a.seed));
        t.insert("ppo".into(), json!(format!("{:?}", ppo.cfg)));
        t.insert("wall_s".into(), json!(t0.elapsed().as_secs_f64()));
        t.insert(
            "command".into(),
            json!(std::env::args().collect::<Vec<_>>().join(" ")),
        );
    }
    let entry = NetworkEntry {
        spec,
        sizes: ppo.policy.sizes().to_vec(),
    };
    store_network(
        &a.out,
        obj,
        task,
        net,
        entry,
        &ppo.policy,
        training,
        a.seed,
        None,
    )?;
    Ok(ppo)
}

pub fn train_cmd(a: TrainArgs) -> anyhow::Result<ExitCode> {
    let obj = Objective::preset(&a.objective).with_context(|| {
        format!(
            "unknown objective {:?}; expected one of {}",
            a.objective,
            train::OBJECTIVES.join(", ")
        )
    })?;
    anyhow::ensure!(a.steps >= 1, "--steps must be ≥ 1");
    let flat = matches!(a.task, TrainTask::Inspection | TrainTask::Inspection6dof);
    anyhow::ensure!(
        a.rta.is_none() || flat,
        "--rta is for the flat tasks (inspection, inspection-6dof); waypoint trains with inspection-1v1 and docking with docking in the loop"
    );
    anyhow::ensure!(
        a.agents.is_empty() || a.task == TrainTask::InspectionMulti,
        "--agents is for --task inspection-multi (the planner's missions)"
    );
    if let Some(w) = a.rta_weight {
        anyhow::ensure!(
            a.task == TrainTask::Docking,
            "--rta-weight is for --task docking; the NNCS and the planner take theirs from --objective"
        );
        anyhow::ensure!(
            w.is_finite() && (0.0..=100.0).contains(&w),
            "--rta-weight must be in [0, 100], got {w}"
        );
    }
    // The policy kind a task's network belongs to (the manifest's `task`).
    let kind = match a.task {
        TrainTask::Waypoint | TrainTask::InspectionMulti => "inspection-multi",
        TrainTask::Docking => "docking",
        TrainTask::Inspection => "inspection",
        TrainTask::Inspection6dof => "inspection-6dof",
    };
    if let Some((m, _)) = existing(&a.out)? {
        anyhow::ensure!(
            m.task == kind,
            "{} holds a policy of task {}; train this {kind} network into another --out directory",
            a.out.display(),
            m.task
        );
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let t0 = Instant::now();
    match (a.task, a.algo) {
        (TrainTask::Waypoint, TrainAlgo::Ppo) if a.continuous => train_continuous(&a, &obj, t0),
        (TrainTask::Waypoint, TrainAlgo::Ppo) => {
            let env = halo_learn::waypoint::WaypointEnv::new(obj.nncs.clone())?;
            let training = json!({"task": "waypoint", "objective": obj});
            let ppo = run_ppo(&a, env, new_nncs(a.seed), "nncs", "inspection-multi", nncs_spec(), training, &obj, t0)?;

            eprintln!("nncs trained: {} steps in {:.0} s → {}", ppo.steps_done, t0.elapsed().as_secs_f64(), a.out.display());
            Ok(ExitCode::SUCCESS)
        }
        (TrainTask::Docking, TrainAlgo::Ppo) => {
            use halo_learn::docking::{docking_spec, DockingConfig, DockingEnv, DOCKING_OBS_LEN};
            let default = DockingConfig::default();
            let cfg = DockingConfig {
                rta_weight: a.rta_weight.unwrap_or(default.rta_weight),
                ..default
            };
            let env = DockingEnv::new(cfg.clone())?;
            let ppo = Ppo::new(DOCKING_OBS_LEN, &halo_flight::policy::nncs::NNCS_HEADS, train::nncs_ppo_config(a.seed));
            let training = json!({"task": "docking", "docking": cfg});
            let ppo = run_ppo(&a, env, ppo, "docking", "docking", docking_spec(), training, &obj, t0)?;
            eprintln!("docking policy trained: {} steps in {:.0} s → {}", ppo.steps_done, t0.elapsed().as_secs_f64(), a.out.display());
            Ok(ExitCode::SUCCESS)
        }
        (task @ (TrainTask::Inspection | TrainTask::Inspection6dof), TrainAlgo::Ppo) => {
            use halo_learn::flat;
            let six = task == TrainTask::Inspection6dof;
            let name = flat::task_name(six);
            let cfg = halo_learn::env::InspectionConfig {
                dv_adaptive: Some(flat::DV_ADAPTIVE),
                ..flat_config(a.tumble)
            };
            let rta = a.rta.as_deref().filter(|s| *s != "off");
            let env = flat::make_env(six, &cfg, rta)?;
            let spec = flat::spec(six, cfg.step_s);
            let ppo = Ppo::new(spec.obs_len, &spec.heads, train::flat_ppo_config(a.seed));
            let training = json!({"task": name, "reward": "reference (physics-and-safety.md §5), adaptive Δv scale", "dv_adaptive": cfg.dv_adaptive, "tumble": cfg.tumble,
                "rta": rta, "rta_weight": rta.map(|_| flat::RTA_WEIGHT)});
            let ppo = run_ppo(&a, env, ppo, name, name, spec, training, &obj, t0)?;
            eprintln!("flat {name} policy trained: {} steps in {:.0} s → {}", ppo.steps_done, t0.elapsed().as_secs_f64(), a.out.display());
            Ok(ExitCode::SUCCESS)
        }
        (TrainTask::InspectionMulti, TrainAlgo::Dqn) => train_planner(a, obj, t0),
        (task, algo) => bail!(
            "--task {task:?} --algo {algo:?} is not a combination halo trains; use `--task waypoint --algo ppo` (the NNCS) then `--task inspection-multi --algo dqn` (the planner); docking, inspection and inspection-6dof train with --algo ppo"
        ),
    }
}

/// `--continuous`: Gaussian PPO on the same waypoint task, for comparison
/// with the multi-discrete NNCS (the flight software flies the discrete one).
fn train_continuous(a: &TrainArgs, obj: &Objective, t0: Instant) -> anyhow::Result<ExitCode> {
    use halo_learn::ppo::GaussianPpo;
    let mut env = halo_learn::waypoint::WaypointEnv::new(obj.nncs.clone())?;
    let mut ppo = GaussianPpo::new(
        halo_flight::policy::nncs::NNCS_OBS_LEN,
        3,
        train::nncs_ppo_config(a.seed),
    );
    let pb = bar(a.steps, "train nncs-continuous (Gaussian PPO)");
    let mut log = csv_log(
        &a.out.join("train-nncs-continuous.csv"),
        "steps,mean_return,wall_s",
        false,
    )?;
    ppo.train(&mut env, a.steps, |p| {
        pb.set_position(p.steps.min(a.steps));
        let _ = writeln!(
            log,
            "{},{},{:.1}",
            p.steps,
            p.mean_return.map(|r| r.to_string()).unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
    });
    pb.finish();
    let mut ws = Workspace::default();
    let learned = train::eval_waypoint(&obj.nncs, 100, |o| {
        let m = ppo.mean(o, &mut ws);
        nalgebra::Vector3::new(m[0], m[1], m[2]).map(|x| x.clamp(-1.0, 1.0))
    })?;
    let v = json!({"task": "waypoint", "actions": "continuous", "steps": ppo.steps_done, "seed": a.seed,
        "log_std": ppo.log_std, "wall_s": t0.elapsed().as_secs_f64(), "eval": learned});
    std::fs::write(
        a.out.join("continuous-eval.json"),
        serde_json::to_string_pretty(&v)? + "\n",
    )?;
    eprintln!("continuous NNCS, 100 held-out waypoint episodes: {learned:?} (not a flyable network; see {})", a.out.join("continuous-eval.json").display());
    Ok(ExitCode::SUCCESS)
}

/// Missions flown (in parallel) between DQN updates.
const PLANNER_MISSIONS_PER_BATCH: usize = 2;
/// Largest fleet a training mission may fly.
const MAX_TRAIN_AGENTS: u32 = 16;

/// Deputies of training mission `mission` under `--agents K,K,…`: the
/// list is cycled mission by mission (none given: the task's default, 3).
fn agents_of_mission(agents: &[u32], mission: u64) -> Option<u32> {
    (!agents.is_empty()).then(|| agents[(mission % agents.len() as u64) as usize])
}

fn train_planner(a: TrainArgs, obj: Objective, t0: Instant) -> anyhow::Result<ExitCode> {
    if let Some(from) = &a.nncs_from {
        // Share another set's low level: copy its NNCS (and how it was trained).
        let src = policy::resolve(&from.to_string_lossy())?;
        let (m, nets) =
            existing(&src)?.with_context(|| format!("{} has no policy", src.display()))?;
        let (Some(net), Some(entry)) = (nets.get("nncs"), m.networks.get("nncs")) else {
            bail!("{} has no nncs network", src.display());
        };
        let mut training = m.training.get("nncs").cloned().unwrap_or(json!({}));
        if let Some(t) = training.as_object_mut() {
            t.insert("shared_from".into(), json!(m.name));
        }
        store_network(
            &a.out,
            &obj,
            "inspection-multi",
            "nncs",
            entry.clone(),
            net,
            training,
            a.seed,
            None,
        )?;
    }
    let hop_times = a
        .hop_times
        .clone()
        .unwrap_or_else(|| halo_flight::policy::planner::HOP_TIMES_S.to_vec());
    halo_flight::policy::planner::validate_hop_times(&hop_times)
        .map_err(|e| anyhow::anyhow!("--hop-times: {e}"))?;
    if let Some(k) = a
        .agents
        .iter()
        .find(|&&k| !(1..=MAX_TRAIN_AGENTS).contains(&k))
    {
        bail!("--agents: {k} deputies per mission is outside 1..={MAX_TRAIN_AGENTS}");
    }
    let Some((_, nets)) = existing(&a.out)? else {
        bail!(
            "{} has no policy yet: train its NNCS first (`halo train --task waypoint --algo ppo --out {}`)",
            a.out.display(),
            a.out.display()
        );
    };
    let nncs = nets
        .get("nncs")
        .context("the policy has no nncs network; train it first with --task waypoint")?
        .clone();
    let ckpt = a.out.join("planner.checkpoint.safetensors");
    let mut dqn = new_planner(a.seed);
    let (mut decisions, mut episodes) = (0u64, 0u64);
    let resumed = a.resume && ckpt.is_file();
    if resumed {
        (decisions, episodes) = dqn_restore(&ckpt, &mut dqn)?;
        eprintln!("resuming from {} at decision {decisions}", ckpt.display());
    }
    let mut log = csv_log(
        &a.out.join("train-planner.csv"),
        "decisions,episodes,coverage,delta_v_mps,mean_reward,loss,epsilon,wall_s",
        resumed,
    )?;
    let base = Scenario::default();
    let pb = bar(a.steps, "train planner (DQN, inspection-multi)");
    pb.set_position(decisions.min(a.steps));
    // Missions per batch: fixed (not the core count) so that the same
    // command trains the same weights on any machine.
    let threads = PLANNER_MISSIONS_PER_BATCH;
    let mut batch = 0u64;
    while decisions < a.steps {
        let frac = (decisions as f64 / (0.6 * a.steps as f64)).min(1.0);
        let eps = 1.0 + (0.05 - 1.0) * frac;
        let snapshot = train::nets("training", &dqn.q, &nncs, &hop_times);
        let results: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads as u64)
                .map(|k| {
                    let mission = episodes + k;
                    let sc = Task::InspectionMulti.scenario(
                        &base,
                        a.seed.wrapping_mul(100_000).wrapping_add(mission),
                        agents_of_mission(&a.agents, mission),
                        a.tumble,
                    );
                    let nets = snapshot.clone();
                    let reward = obj.planner.clone();
                    s.spawn(move || planner_episode(&sc, &nets, eps, &reward))
                })
                .collect();
            hs.into_iter().map(|h| h.join()).collect()
        });
        let (mut cov, mut dv, mut rsum, mut n) = (0.0, 0.0, 0.0, 0usize);
        let mut new = 0u64;
        for r in results {
            let (ts, run) = r
                .map_err(|_| anyhow::anyhow!("a training episode panicked"))?
                .context("training episode")?;
            cov += run.coverage_fraction;
            dv += run.agents.iter().map(|x| x.delta_v_mps).sum::<f64>();
            episodes += 1;
            new += ts.len() as u64;
            for t in ts {
                rsum += t.reward;
                n += 1;
                dqn.push(t);
            }
        }
        decisions += new;
        let mut loss = 0.0;
        let mut k = 0;
        for _ in 0..(new * a.grad_steps_per_decision) {
            if let Some(l) = dqn.train_step() {
                loss += l;
                k += 1;
            }
        }
        let eps_n = threads as f64;
        batch += 1;
        pb.set_position(decisions.min(a.steps));
        pb.set_message(format!(
            "coverage {:.3} Δv {:.2} m/s ε {eps:.2}",
            cov / eps_n,
            dv / eps_n
        ));
        writeln!(
            log,
            "{decisions},{episodes},{:.4},{:.4},{:.5},{:.5},{eps:.3},{:.1}",
            cov / eps_n,
            dv / eps_n,
            rsum / n.max(1) as f64,
            loss / k.max(1) as f64,
            t0.elapsed().as_secs_f64()
        )?;
        if batch.is_multiple_of(a.checkpoint_every.max(1)) {
            dqn_checkpoint(&ckpt, &dqn, decisions, episodes)?;
        }
    }
    pb.finish();
    dqn_checkpoint(&ckpt, &dqn, decisions, episodes)?;
    let training = json!({
        "task": "inspection-multi", "algo": "dqn", "decisions": decisions, "episodes": episodes,
        "seed": a.seed, "objective": obj, "dqn": dqn.cfg, "wall_s": t0.elapsed().as_secs_f64(),
        "hop_times_s": hop_times, "agents": a.agents,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    });
    let entry = NetworkEntry {
        spec: planner_spec(),
        sizes: dqn.q.sizes().to_vec(),
    };
    store_network(
        &a.out,
        &obj,
        "inspection-multi",
        "planner",
        entry,
        &dqn.q,
        training,
        a.seed,
        Some(hop_times),
    )?;
    eprintln!(
        "planner trained: {decisions} decisions, {episodes} missions in {:.0} s → {}",
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Run `episodes` seeded episodes on all cores; outcomes in seed order.
pub fn run_episodes(
    scs: Vec<Scenario>,
    nets: Option<&Nets>,
    pb: &ProgressBar,
) -> anyhow::Result<Vec<EpisodeOutcome>> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 8);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: Vec<std::sync::Mutex<Option<anyhow::Result<EpisodeOutcome>>>> =
        scs.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(sc) = scs.get(i) else { break };
                let r = episode(sc, nets).map_err(anyhow::Error::from);
                if let Ok(mut slot) = out[i].lock() {
                    *slot = Some(r);
                }
                pb.inc(1);
            });
        }
    });
    out.into_iter()
        .map(|m| {
            m.into_inner()
                .ok()
                .flatten()
                .unwrap_or_else(|| Err(anyhow::anyhow!("an evaluation episode panicked")))
        })
        .collect()
}

/// `--per-episode FILE`: one JSON line per episode outcome.
fn write_per_episode<T: serde::Serialize>(path: Option<&Path>, outs: &[T]) -> anyhow::Result<()> {
    let Some(path) = path else {
        return Ok(());
    };
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    for o in outs {
        serde_json::to_writer(&mut f, o)?;
        writeln!(f)?;
    }
    f.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `f` of every seed, on two threads (the machines have 2 cores); results
/// in seed order.
fn par_seeds<T: Send>(seeds: &[u64], f: impl Fn(u64) -> T + Sync) -> anyhow::Result<Vec<T>> {
    let f = &f;
    let results: Vec<T> = std::thread::scope(|s| {
        let hs: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2).max(1))
            .map(|c| s.spawn(move || c.iter().map(|&sd| f(sd)).collect::<Vec<_>>()))
            .collect();
        hs.into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    anyhow::ensure!(
        results.len() == seeds.len(),
        "an evaluation episode panicked"
    );
    Ok(results)
}

/// `halo eval --policy NAME --task inspection|inspection-6dof` for a flat
/// policy: greedy episodes on the reference environment, RTA off unless
/// `--rta SET` (crashes and leaving the bounds end an episode and count
/// as violations).
fn eval_flat(a: &EvalArgs, mut pol: Policy) -> anyhow::Result<ExitCode> {
    use halo_learn::flat::{self, flat_episode};
    let six = a.task == Task::Inspection6dof;
    if a.agents.is_some_and(|k| k != 1) {
        bail!(
            "a flat {} policy flies one deputy; drop --agents",
            a.task.as_str()
        );
    }
    anyhow::ensure!(
        a.scenario.is_none() && a.controller.is_none(),
        "a flat policy flies its training environment, not a mission: drop --scenario and --controller"
    );
    let rta = a.rta.as_deref().filter(|s| *s != "off");
    let cfg = flat_config(a.tumble);
    let net = pol
        .network(flat::task_name(six), &flat::spec(six, cfg.step_s))?
        .clone();
    let t0 = Instant::now();
    let seeds: Vec<u64> = (0..a.episodes as u64)
        .map(|k| a.seed.wrapping_add(k))
        .collect();
    let outs = par_seeds(&seeds, |sd| flat_episode(&net, six, &cfg, rta, sd))?
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let n = outs.len() as f64;
    let cov: Vec<f64> = outs.iter().map(|o| o.coverage).collect();
    let dv: Vec<f64> = outs.iter().map(|o| o.delta_v_mps).collect();
    let t95: Vec<f64> = outs.iter().filter_map(|o| o.time_to_95_s).collect();
    let crashes = outs.iter().filter(|o| o.crash).count();
    let oob = outs.iter().filter(|o| o.out_of_bounds).count();
    let v = json!({
        "task": a.task.as_str(), "controller": "flat", "policy": pol.manifest.name, "agents": 1,
        "tumble": format!("{:?}", cfg.tumble), "episodes": outs.len(), "seed": a.seed, "rta": rta.unwrap_or("off"),
        "success_rate": outs.iter().filter(|o| o.success).count() as f64 / n,
        "coverage_mean": cov.iter().sum::<f64>() / n,
        "coverage_iqm": train::iqm(&cov),
        "delta_v_mean_mps": dv.iter().sum::<f64>() / n,
        "delta_v_p90_mps": train::percentile(&dv, 90.0),
        "time_to_95_s": (!t95.is_empty()).then(|| train::percentile(&t95, 50.0)),
        "crashes": crashes, "out_of_bounds": oob, "violations": crashes + oob,
        "rate_limit_exceedances": outs.iter().map(|o| o.rate_exceedances as u64).sum::<u64>(),
        "rta_interventions_mean": outs.iter().map(|o| o.interventions as f64).sum::<f64>() / n,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    if a.write_metrics {
        pol.set_metric(a.task.as_str(), v.clone())?;
    }
    if a.json {
        println!("{v}");
    } else {
        println!(
            "flat policy {} × {} episodes of {} (chief {:?}, RTA {}): success {:.1} %, coverage mean {:.2} % (IQM {:.2} %), \
Δv mean {:.3} m/s (p90 {:.3}), time to 95 % {}, crashes {crashes}, out of bounds {oob}{}",
            pol.manifest.name, outs.len(), a.task.as_str(), cfg.tumble, rta.unwrap_or("off"),
            100.0 * v["success_rate"].as_f64().unwrap_or(f64::NAN),
            100.0 * v["coverage_mean"].as_f64().unwrap_or(f64::NAN),
            100.0 * v["coverage_iqm"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_mean_mps"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_p90_mps"].as_f64().unwrap_or(f64::NAN),
            v["time_to_95_s"].as_f64().map(|t| format!("{t:.0} s")).unwrap_or_else(|| "never".into()),
            if six { format!(", steps above 2°/s {}", v["rate_limit_exceedances"]) } else { String::new() },
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The flat inspection tasks' settings: the reference task, chief tumbling as asked.
fn flat_config(
    tumble: Option<halo_physics::chief::TumbleMode>,
) -> halo_learn::env::InspectionConfig {
    let mut cfg = halo_learn::env::InspectionConfig::default();
    if let Some(t) = tumble {
        cfg.tumble = t;
    }
    cfg
}

/// `halo eval --task docking`: greedy episodes of a docking policy.
fn eval_docking(a: &EvalArgs) -> anyhow::Result<ExitCode> {
    use halo_learn::docking::{docking_episode, docking_spec, DockingConfig, DockingOutcome};
    let name = a.policy.as_deref().unwrap_or("docking");
    let pol = Policy::open(name)?;
    let net = pol.network("docking", &docking_spec())?.clone();
    let cfg = DockingConfig {
        rta: match a.rta.as_deref() {
            Some("off") => None,
            Some(s) => Some(s.to_string()),
            None => Some("docking".into()),
        },
        ..DockingConfig::default()
    };
    let t0 = Instant::now();
    let seeds: Vec<u64> = (0..a.episodes as u64)
        .map(|k| a.seed.wrapping_add(k))
        .collect();
    let results = par_seeds(&seeds, |sd| docking_episode(&net, sd, &cfg))?;
    let mut outs = Vec::new();
    for r in results {
        outs.push(r?);
    }
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let n = outs.len() as f64;
    let dv: Vec<f64> = outs.iter().map(|o| o.delta_v_mps).collect();
    let docked: Vec<f64> = outs
        .iter()
        .filter(|o| o.outcome == DockingOutcome::Docked)
        .map(|o| o.t_s)
        .collect();
    let v = json!({
        "task": "docking", "policy": pol.manifest.name, "episodes": outs.len(), "seed": a.seed,
        "rta": cfg.rta,
        "success_rate": docked.len() as f64 / n,
        "crashes": outs.iter().filter(|o| o.outcome == DockingOutcome::Crash).count(),
        "out_of_bounds": outs.iter().filter(|o| o.outcome == DockingOutcome::OutOfBounds).count(),
        "timeouts": outs.iter().filter(|o| o.outcome == DockingOutcome::Timeout).count(),
        "delta_v_mean_mps": dv.iter().sum::<f64>() / n,
        "delta_v_p90_mps": train::percentile(&dv, 90.0),
        "delta_v_max_mps": dv.iter().copied().fold(0.0, f64::max),
        "time_to_dock_median_s": (!docked.is_empty()).then(|| train::percentile(&docked, 50.0)),
        "violations": outs.iter().map(|o| o.violations as u64).sum::<u64>(),
        "initial_excess_steps": outs.iter().map(|o| o.initial_excess_steps as u64).sum::<u64>(),
        "max_violation_mps": outs.iter().map(|o| o.max_violation_mps).fold(0.0, f64::max),
        "rta_interventions_mean": outs.iter().map(|o| o.interventions as f64).sum::<f64>() / n,
        "coverage_mean": null, "coverage_iqm": null, "time_to_95_s": null,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    if a.write_metrics {
        let mut pol = pol;
        pol.set_metric("docking", v.clone())?;
    }
    if a.json {
        println!("{v}");
    } else {
        println!(
            "policy {} × {} docking episodes: success {:.1} %, crashes {}, Δv mean {:.3} m/s (p90 {:.3}), time to dock (median) {}, speed-limit violations {}",
            name, outs.len(), 100.0 * docked.len() as f64 / n, v["crashes"], v["delta_v_mean_mps"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_p90_mps"].as_f64().unwrap_or(f64::NAN),
            v["time_to_dock_median_s"].as_f64().map(|t| format!("{t:.0} s")).unwrap_or_else(|| "–".into()),
            v["violations"],
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `halo eval --task waypoint`: a policy's NNCS on held-out waypoint
/// episodes, against the hand-written quantised CW law.
fn eval_waypoint_cmd(a: &EvalArgs) -> anyhow::Result<ExitCode> {
    let name = a.policy.as_deref().unwrap_or("balanced");
    let mut pol = Policy::open(name)?;
    let net = pol.network("nncs", &nncs_spec())?.clone();
    let obj = pol
        .manifest
        .training
        .get("nncs")
        .and_then(|t| t.get("objective"))
        .and_then(|o| serde_json::from_value::<Objective>(o.clone()).ok())
        .or_else(|| Objective::preset("balanced"))
        .context("no objective")?;
    let episodes = a.episodes.min(100_000) as u32;
    let mut ws = Workspace::default();
    let heads = halo_flight::policy::nncs::NNCS_HEADS;
    let learned = train::eval_waypoint(&obj.nncs, episodes, |o| {
        halo_flight::policy::nncs::nncs_thrust(
            halo_learn::ppo::greedy_action(net.forward(o, &mut ws), &heads),
            halo_physics::constants::THRUST_MAX_N,
        )
    })?;
    let hand = train::eval_waypoint(&obj.nncs, episodes, train::quantised_cw)?;
    let v = json!({"task": "waypoint", "policy": pol.manifest.name, "episodes": episodes,
        "learned": learned, "quantised_cw": hand});
    if a.write_metrics {
        pol.set_metric("waypoint", v.clone())?;
    }
    if a.json {
        println!("{v}");
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(ExitCode::SUCCESS)
}

pub fn eval_cmd(a: EvalArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(a.episodes >= 1, "--episodes must be ≥ 1");
    if a.task == Task::Docking {
        return eval_docking(&a);
    }
    if a.task == Task::Waypoint {
        anyhow::ensure!(
            a.per_episode.is_none(),
            "--per-episode is for the mission tasks; --task waypoint reports per hop"
        );
        return eval_waypoint_cmd(&a);
    }
    let given = match a.policy.as_deref().map(Policy::open).transpose()? {
        Some(pol) if matches!(pol.manifest.task.as_str(), "inspection" | "inspection-6dof") => {
            let flat_task = pol.manifest.task.as_str();
            if flat_task != a.task.as_str() {
                bail!(
                    "policy {} is a flat {flat_task} policy: evaluate it with --task {flat_task}",
                    pol.manifest.name
                );
            }
            return eval_flat(&a, pol);
        }
        given => given,
    };
    let mut base = match &a.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default(),
    };
    if let Some(set) = &a.rta {
        base.rta.set = set.clone();
    }
    let (kind, pol) = match (given, a.controller) {
        (Some(_), Some(c)) if c != ControllerKind::Nncs => {
            bail!("--policy goes with the nncs controller, not --controller {c}")
        }
        (Some(pol), _) => (ControllerKind::Nncs, Some(pol)),
        (None, Some(ControllerKind::Nncs)) => (
            ControllerKind::Nncs,
            Some(Policy::open(&base.agents.policy)?),
        ),
        (None, Some(c)) => (c, None),
        (None, None) => {
            bail!("say what to evaluate: --policy NAME, or --controller baseline|nmt|none")
        }
    };
    let nets = pol.as_ref().map(Nets::from_policy).transpose()?;
    base.agents.controller = kind;
    let scs: Vec<Scenario> = (0..a.episodes as u64)
        .map(|k| {
            a.task
                .scenario(&base, a.seed.wrapping_add(k), a.agents, a.tumble)
        })
        .collect();
    if let Some(sc) = scs.first() {
        sc.validate()?;
    }
    let pb = if a.json {
        ProgressBar::hidden()
    } else {
        bar(a.episodes as u64, "eval")
    };
    let t0 = Instant::now();
    let outs = run_episodes(scs.clone(), nets.as_ref(), &pb)?;
    pb.finish_and_clear();
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let summary = summarize(
        a.task,
        &scs[0],
        nets.as_ref().map(|n| n.name.clone()),
        &outs,
    );
    let mut v = serde_json::to_value(&summary)?;
    if let Some(o) = v.as_object_mut() {
        o.insert("seed".into(), json!(a.seed));
        o.insert("wall_s".into(), json!(t0.elapsed().as_secs_f64()));
    }
    if a.write_metrics {
        let mut pol = pol.context("--write-metrics needs --policy")?;
        pol.set_metric(a.task.as_str(), v.clone())?;
    }
    if a.json {
        println!("{v}");
    } else {
        println!(
            "{} × {} episodes of {} ({} deputies, chief {}): success {:.1} %, coverage mean {:.2} % (IQM {:.2} %), \
fleet Δv mean {:.3} m/s (p90 {:.3}), time to 95 % {}, crashes {}, hard violations {}, RTA interventions {:.0}/deputy",
            nets.as_ref().map(|n| format!("policy {}", n.name)).unwrap_or_else(|| format!("controller {kind}")),
            summary.episodes,
            summary.task,
            summary.agents,
            summary.tumble,
            100.0 * summary.success_rate,
            100.0 * summary.coverage_mean,
            100.0 * summary.coverage_iqm,
            summary.delta_v_mean_mps,
            summary.delta_v_p90_mps,
            summary.time_to_95_s.map(|t| format!("{t:.0} s")).unwrap_or_else(|| "never".into()),
            summary.crashes,
            summary.violations,
            summary.rta_interventions_mean,
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub fn policies_cmd(json_out: bool) -> anyhow::Result<ExitCode> {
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

/// Time the NNCS forward pass (and count heap allocations per call).
pub fn bench_nncs(policy_name: &str, calls: u64, json_out: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(calls >= 1000, "--calls must be ≥ 1000");
    let nets = Nets::from_policy(&Policy::open(policy_name)?)?;
    let net = nets.nncs.clone();
    let mut ws = Workspace::default();
    let n = halo_physics::constants::MEAN_MOTION_RADPS;
    let mut times = Vec::with_capacity(calls as usize);
    let mut sink = 0usize;
    // Warm-up sizes the workspace once.
    let _ = net.forward(&[0.0; 14], &mut ws);
    let allocs_before = crate::alloc_count();
    for k in 0..calls {
        let phase = k as f64 * 1e-3;
        let r = nalgebra::Vector3::new(60.0 * phase.cos(), 60.0 * phase.sin(), 10.0);
        let v = nalgebra::Vector3::new(0.01, -0.02, 0.0);
        let wp = nalgebra::Vector3::new(0.0, 60.0, 0.0);
        let obs = halo_flight::policy::nncs::nncs_obs(n, &r, &v, &wp, 600.0 - (k % 500) as f64);
        let t = Instant::now();
        let a = halo_learn::ppo::greedy_action(
            net.forward(&obs, &mut ws),
            &halo_flight::policy::nncs::NNCS_HEADS,
        );
        times.push(t.elapsed().as_secs_f64() * 1e6);
        sink = sink.wrapping_add(a);
    }
    let allocs = crate::alloc_count() - allocs_before;
    // `times` was reserved up front, so the loop itself allocates nothing.
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((p * times.len() as f64) as usize).min(times.len() - 1)];
    let v = json!({
        "policy": nets.name, "sizes": net.sizes(), "calls": calls,
        "median_us": q(0.5), "p99_us": q(0.99), "max_us": times[times.len() - 1],
        "allocations_per_call": allocs as f64 / calls as f64,
        "release_build": !cfg!(debug_assertions), "checksum": sink,
    });
    if json_out {
        println!("{v}");
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(ExitCode::SUCCESS)
}

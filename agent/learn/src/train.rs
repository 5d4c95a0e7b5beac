//! Training orchestration: one request ([`TrainRequest`], the options of
//! `halo train`) trains one network of a policy directory, with
//! checkpoints (`--resume` continues exactly), a CSV log, and the
//! manifest recording how and where from. Any front end (the command
//! line, a Python binding) drives training through [`train`].
//!
//! * the NNCS: PPO on the `waypoint` task (RTA in the loop);
//! * the planner: DQN on full missions ([`crate::planner`]);
//! * a docking policy: PPO on the docking task (its RTA in the loop);
//! * the flat comparisons: PPO on the reference inspection tasks.

use crate::checkpoint::{ppo_checkpoint, ppo_restore};
use crate::docking::{docking_spec, DockingConfig, DockingEnv, DOCKING_OBS_LEN};
use crate::error::LearnError;
use crate::eval::{eval_waypoint, flat_config};
use crate::flat;
use crate::mlp::Workspace;
use crate::objective::{apply_ppo_overrides, flat_ppo_config, nncs_ppo_config, Objective};
use crate::ppo::{DiscreteEnv, GaussianPpo, Ppo};
use crate::progress::Progress;
use crate::request::{TrainAlgo, TrainRequest, TrainTask};
use crate::store::{csv_log, store_network, Provenance, Stored};
use crate::waypoint::WaypointEnv;
use halo_flight::policy::nncs::{NNCS_HEADS, NNCS_OBS_LEN};
use halo_flight::policy::planner::nncs_spec;
use halo_flight::policy::{NetworkEntry, NetworkSpec};
use serde_json::json;
use std::io::Write;
use std::time::Instant;

/// Train what `a` asks for; returns one line on what was trained.
pub fn train(
    a: &TrainRequest,
    prov: &Provenance,
    progress: &dyn Progress,
) -> Result<String, LearnError> {
    let obj = a.check()?;
    // The task's PPO preset with the request's `--ppo` overrides.
    let ppo_config = |mut cfg: crate::ppo::PpoConfig| {
        apply_ppo_overrides(&mut cfg, &a.ppo, a.steps).map(|()| cfg)
    };
    std::fs::create_dir_all(&a.out).map_err(|e| LearnError::io(&a.out, e))?;
    let t0 = Instant::now();
    let run = Run {
        a,
        obj: &obj,
        t0,
        prov,
        progress,
    };
    match (a.task, a.algo) {
        (TrainTask::Waypoint, TrainAlgo::Ppo) if a.continuous => {
            train_continuous(&run, ppo_config(nncs_ppo_config(a.seed))?)
        }
        (TrainTask::Waypoint, TrainAlgo::Ppo) => {
            let env = WaypointEnv::new(obj.nncs.clone())?;
            let training = json!({"task": "waypoint", "objective": obj});
            let ppo = Ppo::new(NNCS_OBS_LEN, &NNCS_HEADS, ppo_config(nncs_ppo_config(a.seed))?);
            let ppo = run.ppo(env, ppo, ("nncs", "inspection-multi"), nncs_spec(), training)?;
            Ok(format!(
                "nncs trained: {} steps in {:.0} s → {}",
                ppo.steps_done,
                t0.elapsed().as_secs_f64(),
                a.out.display()
            ))
        }
        (TrainTask::Docking, TrainAlgo::Ppo) => {
            let default = DockingConfig::default();
            let cfg = DockingConfig {
                rta_weight: a.rta_weight.unwrap_or(default.rta_weight),
                margin_weight: a.margin_weight.unwrap_or(default.margin_weight),
                rta_margin_mps: a.rta_margin.unwrap_or(default.rta_margin_mps),
                ..default
            };
            let env = DockingEnv::new(cfg.clone())?;
            let ppo = Ppo::new(DOCKING_OBS_LEN, &NNCS_HEADS, ppo_config(nncs_ppo_config(a.seed))?);
            let training = json!({"task": "docking", "docking": cfg});
            let ppo = run.ppo(env, ppo, ("docking", "docking"), docking_spec(), training)?;
            Ok(format!(
                "docking policy trained: {} steps in {:.0} s → {}",
                ppo.steps_done,
                t0.elapsed().as_secs_f64(),
                a.out.display()
            ))
        }
        (TrainTask::Inspection, TrainAlgo::Ppo) if a.continuous => {
            train_flat_continuous(&run, ppo_config(flat_ppo_config(a.seed))?)
        }
        (task @ (TrainTask::Inspection | TrainTask::Inspection6dof), TrainAlgo::Ppo) => {
            let six = task == TrainTask::Inspection6dof;
            let name = flat::task_name(six);
            let cfg = flat_training_config(a);
            let rta = a.rta.as_deref().filter(|s| *s != "off");
            let env = flat::make_env(six, &cfg, rta)?;
            let spec = flat::spec(six, cfg.step_s);
            let ppo = Ppo::new(spec.obs_len, &spec.heads, ppo_config(flat_ppo_config(a.seed))?);
            let training = json!({"task": name, "reward": "reference (physics-and-safety.md §5), adaptive Δv scale", "dv_adaptive": cfg.dv_adaptive, "tumble": cfg.tumble,
                "rta": rta, "rta_weight": rta.map(|_| flat::RTA_WEIGHT)});
            let ppo = run.ppo(env, ppo, (name, name), spec, training)?;
            Ok(format!(
                "flat {name} policy trained: {} steps in {:.0} s → {}",
                ppo.steps_done,
                t0.elapsed().as_secs_f64(),
                a.out.display()
            ))
        }
        (TrainTask::InspectionMulti, TrainAlgo::Dqn) => {
            crate::planner::train_planner(a, &obj, t0, prov, progress)
        }
        (task, algo) => Err(LearnError::Invalid(format!(
            "--task {} --algo {} is not a combination halo trains; use `--task waypoint --algo ppo` (the NNCS) then `--task inspection-multi --algo dqn` (the planner); docking, inspection and inspection-6dof train with --algo ppo",
            task.as_str(),
            algo.as_str()
        ))),
    }
}

/// One run's settings, shared by its steps.
struct Run<'a> {
    a: &'a TrainRequest,
    obj: &'a Objective,
    t0: Instant,
    prov: &'a Provenance,
    progress: &'a dyn Progress,
}

impl Run<'_> {
    /// Store `mlp` as network `net` of a policy of kind `task` in `--out`,
    /// with how it was trained.
    fn store(
        &self,
        (task, net): (&str, &str),
        spec: NetworkSpec,
        mlp: &crate::mlp::Mlp,
        training: serde_json::Value,
    ) -> Result<(), LearnError> {
        let entry = NetworkEntry {
            spec,
            sizes: mlp.sizes().to_vec(),
        };
        let stored = Stored {
            task,
            name: net,
            entry,
            mlp,
            training,
            seed: self.a.seed,
            hop_times_s: None,
        };
        store_network(&self.a.out, self.obj, stored, self.prov)?;
        Ok(())
    }

    /// Train (or resume) a PPO policy on `env` and store it as network
    /// `net` of a policy of kind `task`.
    fn ppo<E: DiscreteEnv>(
        &self,
        mut env: E,
        mut ppo: Ppo,
        (net, task): (&str, &str),
        spec: NetworkSpec,
        mut training: serde_json::Value,
    ) -> Result<Ppo, LearnError> {
        let (a, t0, progress) = (self.a, self.t0, self.progress);
        let ckpt = a.out.join(format!("{net}.checkpoint.safetensors"));
        let resumed = a.resume && ckpt.is_file();
        if resumed {
            ppo_restore(&ckpt, &mut ppo)?;
            progress.note(&format!(
                "resuming from {} at step {}",
                ckpt.display(),
                ppo.steps_done
            ));
        }
        let mut log = csv_log(
            &a.out.join(format!("train-{net}.csv")),
            "steps,episodes,mean_return,wall_s",
            resumed,
        )?;
        // PPO has no schedule on the total, so a replay is a shorter run.
        let total = a
            .replay_rows
            .map_or(a.steps, |k| a.steps.min(k * ppo.cfg.n_steps as u64));
        progress.start(&format!("train {net} (PPO)"), total);
        progress.set_position(ppo.steps_done.min(total));
        let mut updates = 0u64;
        let mut err = None;
        let mut last_ret = f64::NAN;
        ppo.train(&mut env, total, |p, prog| {
            updates += 1;
            if let Some(r) = prog.mean_return {
                last_ret = r;
            }
            progress.set_position(prog.steps.min(total));
            progress.message(format!("return {last_ret:.3}"));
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
        progress.finish();
        if let Some(e) = err {
            return Err(e);
        }
        if a.replay_rows.is_some() {
            return Ok(ppo);
        }
        ppo_checkpoint(&ckpt, &ppo)?;
        if let Some(t) = training.as_object_mut() {
            t.insert("algo".into(), json!("ppo"));
            t.insert("steps".into(), json!(ppo.steps_done));
            t.insert("seed".into(), json!(a.seed));
            t.insert("ppo".into(), json!(format!("{:?}", ppo.cfg)));
            t.insert("wall_s".into(), json!(t0.elapsed().as_secs_f64()));
            t.insert("command".into(), json!(self.prov.command));
        }
        self.store((task, net), spec, &ppo.policy, training)?;
        Ok(ppo)
    }
}

/// `--continuous`: Gaussian PPO on the same waypoint task, for comparison
/// with the multi-discrete NNCS (the flight software flies the discrete one).
fn train_continuous(run: &Run<'_>, cfg: crate::ppo::PpoConfig) -> Result<String, LearnError> {
    let (a, obj, t0, progress) = (run.a, run.obj, run.t0, run.progress);
    let mut env = WaypointEnv::new(obj.nncs.clone())?;
    let mut ppo = GaussianPpo::new(NNCS_OBS_LEN, 3, cfg);
    progress.start("train nncs-continuous (Gaussian PPO)", a.steps);
    let mut log = csv_log(
        &a.out.join("train-nncs-continuous.csv"),
        "steps,mean_return,wall_s",
        false,
    )?;
    ppo.train(&mut env, a.steps, |p| {
        progress.set_position(p.steps.min(a.steps));
        let _ = writeln!(
            log,
            "{},{},{:.1}",
            p.steps,
            p.mean_return.map(|r| r.to_string()).unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
    });
    progress.finish();
    let mut ws = Workspace::default();
    let learned = eval_waypoint(&obj.nncs, 100, |o| {
        let m = ppo.mean(o, &mut ws);
        nalgebra::Vector3::new(m[0], m[1], m[2]).map(|x| x.clamp(-1.0, 1.0))
    })?;
    let v = json!({"task": "waypoint", "actions": "continuous", "steps": ppo.steps_done, "seed": a.seed,
        "log_std": ppo.log_std, "wall_s": t0.elapsed().as_secs_f64(), "eval": learned});
    let path = a.out.join("continuous-eval.json");
    std::fs::write(&path, serde_json::to_string_pretty(&v)? + "\n")
        .map_err(|e| LearnError::io(&path, e))?;
    Ok(format!(
        "continuous NNCS, 100 held-out waypoint episodes: {learned:?} (not a flyable network; see {})",
        path.display()
    ))
}

/// `--task inspection --continuous`: the flat translational policy with
/// the reference's continuous thrust (a diagonal Gaussian; it flies the
/// mean), stored as a network evaluation flies (`flat::spec_continuous`).
fn train_flat_continuous(run: &Run<'_>, cfg: crate::ppo::PpoConfig) -> Result<String, LearnError> {
    let (a, t0, progress) = (run.a, run.t0, run.progress);
    let env_cfg = flat_training_config(a);
    let mut env = crate::env::InspectionEnv::new(env_cfg.clone());
    let spec = flat::spec_continuous(env_cfg.step_s);
    let mut ppo = GaussianPpo::new(spec.obs_len, 3, cfg);
    let total = a
        .replay_rows
        .map_or(a.steps, |k| a.steps.min(k * ppo.cfg.n_steps as u64));
    let mut log = csv_log(
        &a.out.join("train-inspection.csv"),
        "steps,episodes,mean_return,wall_s",
        false,
    )?;
    progress.start("train inspection (Gaussian PPO, continuous thrust)", total);
    let mut episodes = 0u64;
    ppo.train(&mut env, total, |p| {
        episodes += p.episodes;
        progress.set_position(p.steps.min(total));
        let _ = writeln!(
            log,
            "{},{},{},{:.1}",
            p.steps,
            episodes,
            p.mean_return.map(|r| r.to_string()).unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
    });
    progress.finish();
    if a.replay_rows.is_some() {
        return Ok(String::new());
    }
    let training = json!({"task": "inspection", "actions": "continuous", "algo": "ppo-gaussian",
        "reward": "reference (physics-and-safety.md §5), adaptive Δv scale", "dv_adaptive": env_cfg.dv_adaptive,
        "tumble": env_cfg.tumble, "rta": null, "steps": ppo.steps_done, "seed": a.seed,
        "ppo": format!("{:?}", ppo.cfg), "log_std": ppo.log_std, "wall_s": t0.elapsed().as_secs_f64(),
        "command": run.prov.command});
    run.store(("inspection", "inspection"), spec, &ppo.policy, training)?;
    Ok(format!(
        "flat inspection policy (continuous thrust) trained: {} steps in {:.0} s → {}",
        ppo.steps_done,
        t0.elapsed().as_secs_f64(),
        a.out.display()
    ))
}

/// The flat tasks' training environment: the reference task with the
/// adaptive Δv scale ([`flat::DV_ADAPTIVE`]).
fn flat_training_config(a: &TrainRequest) -> crate::env::InspectionConfig {
    crate::env::InspectionConfig {
        dv_adaptive: Some(flat::DV_ADAPTIVE),
        ..flat_config(a.tumble)
    }
}

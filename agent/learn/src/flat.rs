//! Flat (end-to-end) PPO policies on the reference inspection tasks: one
//! network maps the environment's observation straight to thrust (and,
//! in 6-DOF, torque) every 10 s policy step, as in van Wijk et al. 2023.
//! They are the comparison for the hierarchical sets (planner + NNCS) the
//! flight software flies; `halo train --task inspection|inspection-6dof
//! --algo ppo` trains one and `halo eval --policy NAME --task …` evaluates
//! it on the same environment.
//!
//! * `inspection`: [`InspectionEnv`], 3 thrust levels per axis (heads
//!   `[3, 3, 3]`, the action space Hamilton et al. 2024 found best).
//! * `inspection-6dof`: [`Inspection6Env`], the same thrust heads plus 3
//!   torque levels per axis, {−1, 0, +1} × [`TORQUE_LEVEL`] × τ_max (heads
//!   `[3; 6]`, thrust heads first). Full torque held for a 10 s step would
//!   spin the deputy to 10°/s, five times the rate limit, so the level is
//!   scaled to reach 1°/s in one step.
//!
//! Training uses the reference reward with the Δv scale adapting from
//! 0.001 to 0.1 as episodes succeed ([`DV_ADAPTIVE`]), as the reference's
//! does (it steps its scale by the fraction inspected). With the full 0.1
//! from the start, PPO once learned to coast out of bounds, but that was
//! on the environment before 774bd98, whose static-hill chief let only 51
//! points ever be lit, so no episode could succeed; it is not re-measured.

use crate::env::{Action, InspectionConfig, InspectionEnv, Outcome, OBS_LEN};
use crate::env6::{Action6, Inspection6Env, OBS6_LEN};
use crate::mlp::{Mlp, Workspace};
use crate::ppo::{greedy_action, split_action, ContinuousEnv, DiscreteEnv};
use halo_flight::policy::NetworkSpec;
use halo_rta::RtaError;
use serde::Serialize;

/// Heads of the translational task: per axis −u_max, 0, +u_max.
pub const THRUST_HEADS: [usize; 3] = [3, 3, 3];
/// Heads of the 6-DOF task: thrust per axis, then torque per axis.
pub const HEADS6: [usize; 6] = [3, 3, 3, 3, 3, 3];
/// Torque of a non-zero torque level, × τ_max: 0.1 · 1 mN·m held 10 s on
/// 0.0573 kg·m² gives 0.0175 rad/s = 1°/s (ω = τt/J).
pub const TORQUE_LEVEL: f64 = 0.1;
/// The Δv scale flat training adapts between (see
/// [`InspectionConfig::dv_adaptive`]): the reference's −0.001 … −0.1.
pub const DV_ADAPTIVE: (f64, f64) = (0.001, 0.1);
/// Reward cost of RTA intervention when an RTA set is in the loop
/// (−weight·mean ‖u_act − u_des‖/u_max per step; as the NNCS's).
pub const RTA_WEIGHT: f64 = 0.1;
/// Points seen for the 95 % coverage time (of the reference 100).
const POINTS_95: u32 = 95;

/// Action layout of a continuous flat policy: the network's 3 outputs are
/// the thrust per axis in [−1, 1] × u_max (the mean of its Gaussian in
/// training, clamped), the reference's own action space (van Wijk et al.
/// 2023; safe-autonomy-sims' `RateController` thrust).
pub const CONTINUOUS_ACTION: &str = "thrust-continuous-per-axis";

/// Spec of a continuous translational flat network (`--continuous`): one
/// "head" of 3 means.
pub fn spec_continuous(step_s: f64) -> NetworkSpec {
    NetworkSpec {
        action: CONTINUOUS_ACTION.into(),
        heads: vec![3],
        ..spec(false, step_s)
    }
}

/// Network (and task) name of a flat policy.
pub fn task_name(six_dof: bool) -> &'static str {
    if six_dof {
        "inspection-6dof"
    } else {
        "inspection"
    }
}

/// Spec of a flat network: `inspection` (translational) or
/// `inspection-6dof`.
pub fn spec(six_dof: bool, step_s: f64) -> NetworkSpec {
    if six_dof {
        NetworkSpec {
            obs: "inspection6-v2".into(),
            obs_len: OBS6_LEN,
            action: "thrust-3-levels-torque-3-levels-per-axis".into(),
            heads: HEADS6.to_vec(),
            step_s,
        }
    } else {
        NetworkSpec {
            obs: "inspection-v2".into(),
            obs_len: OBS_LEN,
            action: "thrust-3-levels-per-axis".into(),
            heads: THRUST_HEADS.to_vec(),
            step_s,
        }
    }
}

/// The 6-DOF action of a joint index over [`HEADS6`].
pub fn action6(action: usize) -> Action6 {
    let mut p = [0usize; 6];
    split_action(action, &HEADS6, &mut p);
    let thrust = Action::Discrete((9 * p[0] + 3 * p[1] + p[2]) as u8);
    let level = |i: usize| (i as f64 - 1.0) * TORQUE_LEVEL;
    Action6 {
        thrust,
        torque: [level(p[3]), level(p[4]), level(p[5])],
    }
}

impl DiscreteEnv for InspectionEnv {
    fn obs_len(&self) -> usize {
        OBS_LEN
    }
    fn n_actions(&self) -> usize {
        Action::DISCRETE_COUNT as usize
    }
    fn heads(&self) -> Vec<usize> {
        THRUST_HEADS.to_vec()
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        obs.copy_from_slice(&InspectionEnv::reset(self, seed));
    }
    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        // The joint index over [3, 3, 3] is exactly Action::Discrete's 9·ix + 3·iy + iz.
        let (o, info) = InspectionEnv::step(self, Action::Discrete(action.min(26) as u8));
        obs.copy_from_slice(&o);
        (info.reward, info.terminated, info.truncated)
    }
}

impl ContinuousEnv for InspectionEnv {
    fn obs_len(&self) -> usize {
        OBS_LEN
    }
    fn act_dim(&self) -> usize {
        3
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        obs.copy_from_slice(&InspectionEnv::reset(self, seed));
    }
    fn step(&mut self, action: &[f64], obs: &mut [f64]) -> (f64, bool, bool) {
        let a = [0, 1, 2].map(|k| action.get(k).copied().unwrap_or(0.0));
        let (o, info) = InspectionEnv::step(self, Action::Continuous(a));
        obs.copy_from_slice(&o);
        (info.reward, info.terminated, info.truncated)
    }
}

impl DiscreteEnv for Inspection6Env {
    fn obs_len(&self) -> usize {
        OBS6_LEN
    }
    fn n_actions(&self) -> usize {
        HEADS6.iter().product()
    }
    fn heads(&self) -> Vec<usize> {
        HEADS6.to_vec()
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        obs.copy_from_slice(&Inspection6Env::reset(self, seed));
    }
    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        let (o, info) = Inspection6Env::step(self, action6(action));
        obs.copy_from_slice(&o);
        (info.reward, info.terminated, info.truncated)
    }
}

/// One greedy episode of a flat policy.
#[derive(Debug, Clone, Serialize)]
pub struct FlatOutcome {
    pub seed: u64,
    pub success: bool,
    pub crash: bool,
    pub out_of_bounds: bool,
    /// Fraction of the points seen at the end.
    pub coverage: f64,
    pub delta_v_mps: f64,
    pub time_to_95_s: Option<f64>,
    /// 6-DOF: policy steps that ended above the 2°/s body-rate limit.
    pub rate_exceedances: u32,
    /// 1 s sub-steps on which the RTA in the loop intervened (0 without one).
    pub interventions: u64,
    pub t_s: f64,
}

/// A flat task's environment: what training steps and what an
/// evaluation reads off after each step.
pub trait FlatEnv: DiscreteEnv + Send {
    fn translational(&self) -> &InspectionEnv;
    /// The environment a continuous policy steps (the translational task
    /// only; None for 6-DOF).
    fn continuous_mut(&mut self) -> Option<&mut InspectionEnv> {
        None
    }
    fn rate_exceedances(&self) -> u32 {
        0
    }
}

impl FlatEnv for InspectionEnv {
    fn translational(&self) -> &InspectionEnv {
        self
    }
    fn continuous_mut(&mut self) -> Option<&mut InspectionEnv> {
        Some(self)
    }
}

impl FlatEnv for Inspection6Env {
    fn translational(&self) -> &InspectionEnv {
        Inspection6Env::translational(self)
    }
    fn rate_exceedances(&self) -> u32 {
        self.rate_exceedances
    }
}

fn fly(env: &mut dyn FlatEnv, net: &Mlp, continuous: bool, seed: u64) -> FlatOutcome {
    let heads = env.heads();
    let mut ws = Workspace::default();
    let mut obs = vec![0.0; env.obs_len()];
    DiscreteEnv::reset(env, seed, &mut obs);
    let mut t95 = None;
    loop {
        let out = net.forward(&obs, &mut ws);
        let (_, term, trunc) = if continuous {
            // The Gaussian's mean (the environment clamps it to [−1, 1]).
            let a = [out[0], out[1], out[2]];
            let t = env
                .continuous_mut()
                .expect("flat_episode flies continuous policies on the translational task only");
            let (o, info) = t.step(Action::Continuous(a));
            obs.copy_from_slice(&o);
            (info.reward, info.terminated, info.truncated)
        } else {
            let a = greedy_action(out, &heads);
            DiscreteEnv::step(env, a, &mut obs)
        };
        let t = env.translational();
        if t95.is_none() && t.points_seen() >= POINTS_95 {
            t95 = Some(t.t_s());
        }
        if term || trunc {
            break;
        }
    }
    let t = env.translational();
    FlatOutcome {
        seed,
        success: t.outcome() == Outcome::Success,
        crash: t.outcome() == Outcome::Crash,
        out_of_bounds: t.outcome() == Outcome::OutOfBounds,
        coverage: t.points_seen() as f64 / t.seen().len().max(1) as f64,
        delta_v_mps: t.episode_delta_v_mps(),
        time_to_95_s: t95,
        rate_exceedances: env.rate_exceedances(),
        interventions: t.interventions(),
        t_s: t.t_s(),
    }
}

/// The environment of a flat task: translational (`six_dof` false) or
/// 6-DOF, with RTA set `rta` in the loop if given.
pub fn make_env(
    six_dof: bool,
    cfg: &InspectionConfig,
    rta: Option<&str>,
) -> Result<Box<dyn FlatEnv>, RtaError> {
    Ok(match (six_dof, rta) {
        (false, None) => Box::new(InspectionEnv::new(cfg.clone())),
        (false, Some(set)) => Box::new(InspectionEnv::new(cfg.clone()).with_rta(set, RTA_WEIGHT)?),
        (true, None) => Box::new(Inspection6Env::new(cfg.clone())),
        (true, Some(set)) => Box::new(Inspection6Env::new(cfg.clone()).with_rta(set, RTA_WEIGHT)?),
    })
}

/// Fly episode `seed` greedily with `net` on the translational task
/// (`six_dof` false) or the 6-DOF one, RTA set `rta` in the loop if given;
/// a `continuous` network (translational only) flies its mean thrust.
pub fn flat_episode(
    net: &Mlp,
    (six_dof, continuous): (bool, bool),
    cfg: &InspectionConfig,
    rta: Option<&str>,
    seed: u64,
) -> Result<FlatOutcome, RtaError> {
    assert!(
        !(six_dof && continuous),
        "continuous flat policies are translational"
    );
    Ok(fly(
        make_env(six_dof, cfg, rta)?.as_mut(),
        net,
        continuous,
        seed,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_physics::constants::{DEPUTY_INERTIA_KGM2, TORQUE_MAX_NM};

    #[test]
    fn joint_indices_map_to_the_environment_actions() {
        // Thrust heads first: index 0 is full negative thrust and torque on every axis.
        let a = action6(0);
        assert_eq!(a.thrust, Action::Discrete(0));
        assert_eq!(a.torque, [-TORQUE_LEVEL; 3]);
        // 13 = coast in [3, 3, 3]; ×27 + 13 = coast and no torque.
        let coast = action6(13 * 27 + 13);
        assert_eq!(coast.thrust, Action::Discrete(13));
        assert_eq!(coast.torque, [0.0; 3]);
        let last = action6(728);
        assert_eq!(last.thrust, Action::Discrete(26));
        assert_eq!(last.torque, [TORQUE_LEVEL; 3]);
        // The translational DiscreteEnv step is Action::Discrete of the same index.
        for k in [0usize, 5, 13, 22, 26] {
            let mut a = InspectionEnv::new(InspectionConfig::default());
            let mut b = InspectionEnv::new(InspectionConfig::default());
            let mut obs = [0.0; OBS_LEN];
            DiscreteEnv::reset(&mut a, 4, &mut obs);
            InspectionEnv::reset(&mut b, 4);
            let (r, term, trunc) = DiscreteEnv::step(&mut a, k, &mut obs);
            let (o, info) = InspectionEnv::step(&mut b, Action::Discrete(k as u8));
            assert_eq!(
                (obs, r, term, trunc),
                (o, info.reward, info.terminated, info.truncated)
            );
        }
    }

    #[test]
    fn one_torque_level_held_one_step_reaches_one_degree_per_second() {
        let mut env = Inspection6Env::new(InspectionConfig::default());
        let mut obs = [0.0; OBS6_LEN];
        DiscreteEnv::reset(&mut env, 2, &mut obs);
        // +z torque level, coast: ω_z = τ t / J (body starts at rest; rate is obs[OBS_LEN + 8]·2°/s).
        DiscreteEnv::step(&mut env, 13 * 27 + 14, &mut obs);
        let w = obs[OBS_LEN + 8] * halo_physics::constants::BODY_RATE_MAX_RADPS;
        let expect = TORQUE_LEVEL * TORQUE_MAX_NM * 10.0 / DEPUTY_INERTIA_KGM2;
        assert!((w - expect).abs() < 1e-9, "{w} vs {expect}");
        assert!((expect.to_degrees() - 1.0).abs() < 0.01);
        assert_eq!(env.rate_exceedances, 0);
    }

    #[test]
    fn flat_episodes_repeat_and_report_what_the_environment_saw() {
        let net = crate::mlp::init(&[OBS_LEN, 16, 27], 7, 0.01);
        let cfg = InspectionConfig::default();
        let a = flat_episode(&net, (false, false), &cfg, None, 11).unwrap();
        let b = flat_episode(&net, (false, false), &cfg, None, 11).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        // Replay the greedy actions by hand: same end time, Δv and points.
        let mut env = InspectionEnv::new(cfg.clone());
        let mut ws = Workspace::default();
        let mut obs = InspectionEnv::reset(&mut env, 11);
        loop {
            let k = greedy_action(net.forward(&obs, &mut ws), &THRUST_HEADS);
            let (o, info) = InspectionEnv::step(&mut env, Action::Discrete(k as u8));
            obs = o;
            if info.terminated || info.truncated {
                assert_eq!(a.success, info.outcome == Outcome::Success);
                assert_eq!(a.crash, info.outcome == Outcome::Crash);
                assert_eq!(a.out_of_bounds, info.outcome == Outcome::OutOfBounds);
                break;
            }
        }
        assert_eq!(a.t_s, env.t_s());
        assert_eq!(a.delta_v_mps, env.episode_delta_v_mps());
        assert_eq!(a.coverage, env.points_seen() as f64 / 100.0);
        assert_eq!(a.time_to_95_s.is_some(), env.points_seen() >= 95);
        let six = crate::mlp::init(&[OBS6_LEN, 16, 18], 7, 0.01);
        let c = flat_episode(&six, (true, false), &cfg, None, 11).unwrap();
        let d = flat_episode(&six, (true, false), &cfg, None, 11).unwrap();
        assert_eq!(format!("{c:?}"), format!("{d:?}"));
    }
}

//! Primary controllers. Each maps an observation (and what the deputy
//! knows) to a thrust in Hill's axes and a body torque. None of them is a
//! safety function: that is the RTA's job.

use crate::guidance::{Flyer, Guidance, LearnedPlanner, Planner};
use crate::knowledge::Knowledge;
use crate::observation::Observation;
use crate::pointing::{PointFromObservation, Pointing};
use crate::policy::docking::DockingPilot;
use crate::policy::planner::Nets;
use crate::policy::PolicySet;
use halo_proto::fleet::Intent;
use halo_proto::ControllerKind;
use halo_world::scenario::{AdversarialTarget, NncsPrecision, Scenario, Task};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub enum Primary {
    /// Viewpoint guidance: the baseline (greedy + CW) or a learned policy
    /// set (Q-network planner + NNCS).
    Guided(Box<Guidance>),
    /// Passive natural-motion circumnavigation: trim onto the closed,
    /// drift-free relative orbit through the current position and coast.
    Nmt,
    /// A docking policy (`mission.task = "docking"`).
    Docking(Box<DockingPilot>),
    None,
    /// Deliberately unsafe; `held` is the first command of `HoldFirst`.
    Adversarial {
        target: AdversarialTarget,
        held: Option<Vector3<f64>>,
    },
}

/// Half-period of the bang-bang adversary, s.
const BANG_BANG_HALF_PERIOD_S: f64 = 60.0;

/// Velocity corrections the NMT controller ignores, m/s.
const NMT_DEADBAND_MPS: f64 = 0.002;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ControllerError {
    #[error("controller nncs needs a policy (agents.policy / --policy); none is loaded")]
    NoPolicy,
    #[error("{what} cannot fly mission.task = {task:?}: {why}")]
    NotForTask {
        what: String,
        task: &'static str,
        why: &'static str,
    },
}

/// A primary translational controller plus camera pointing.
#[derive(Debug, Clone)]
pub struct Controller {
    pub kind: ControllerKind,
    primary: Primary,
    pub pointing: Pointing,
    thrust_max_n: f64,
    n: f64,
    mass_kg: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct Command {
    pub thrust_hill_n: Vector3<f64>,
    pub torque_body_nm: Vector3<f64>,
}

impl Controller {
    /// Any controller but `nncs` (which needs its networks: [`Self::with_policy`]).
    pub fn new(kind: ControllerKind, sc: &Scenario) -> Result<Self, ControllerError> {
        Self::with_policy(kind, sc, None)
    }

    /// Controller `kind` for the scenario's task; `nncs` flies `policy`
    /// (an inspection set or a docking policy, matching the task).
    pub fn with_policy(
        kind: ControllerKind,
        sc: &Scenario,
        policy: Option<&PolicySet>,
    ) -> Result<Self, ControllerError> {
        match (kind, policy) {
            (ControllerKind::Nncs, Some(PolicySet::Docking(d))) => {
                if sc.mission.task != Task::Docking {
                    return Err(ControllerError::NotForTask {
                        what: format!("docking policy {:?}", d.name),
                        task: sc.mission.task.as_str(),
                        why: "it only docks; fly an inspection set (balanced, fuel-saver, fast)",
                    });
                }
                let f64_precision = sc.guidance.nncs_precision == NncsPrecision::F64;
                Ok(Self::around(
                    kind,
                    sc,
                    Primary::Docking(Box::new(DockingPilot::new(d, f64_precision))),
                ))
            }
            (_, p) => {
                Self::with_planner(kind, sc, p.and_then(PolicySet::inspection), 0.0, 0, false)
            }
        }
    }

    /// As [`Self::with_policy`] for inspection, with the learned planner exploring
    /// ε-greedily and logging its decisions (training).
    pub fn with_planner(
        kind: ControllerKind,
        sc: &Scenario,
        nets: Option<&Nets>,
        epsilon: f64,
        seed: u64,
        record: bool,
    ) -> Result<Self, ControllerError> {
        // (nncs without a policy is `NoPolicy`, below.)
        let inspection_only = matches!(kind, ControllerKind::Baseline | ControllerKind::Nmt)
            || (kind == ControllerKind::Nncs && nets.is_some());
        if sc.mission.task == Task::Docking && inspection_only {
            return Err(ControllerError::NotForTask {
                what: match nets {
                    Some(n) if kind == ControllerKind::Nncs => {
                        format!("inspection set {:?}", n.name)
                    }
                    _ => format!("controller {kind}"),
                },
                task: sc.mission.task.as_str(),
                why:
                    "docking flies a docking policy (nncs with policy docking), none or adversarial",
            });
        }
        let primary = match kind {
            ControllerKind::Baseline => Primary::Guided(Box::new(Guidance::baseline(sc))),
            ControllerKind::Nncs => {
                let nets = nets.ok_or(ControllerError::NoPolicy)?;
                let planner = LearnedPlanner::new(
                    nets.planner.clone(),
                    nets.hop_times_s.clone(),
                    epsilon,
                    seed,
                    record,
                );
                Primary::Guided(Box::new(Guidance::new(
                    sc,
                    Planner::Learned(Box::new(planner)),
                    match sc.guidance.nncs_precision {
                        NncsPrecision::F32 => Flyer::Nncs {
                            net: nets.nncs_f32.clone(),
                            ws: Default::default(),
                        },
                        NncsPrecision::F64 => Flyer::NncsF64 {
                            net: nets.nncs.clone(),
                            ws: Default::default(),
                        },
                    },
                )))
            }
            ControllerKind::Nmt => Primary::Nmt,
            ControllerKind::None => Primary::None,
            ControllerKind::Adversarial => Primary::Adversarial {
                target: sc.agents.adversarial_target,
                held: None,
            },
        };
        Ok(Self::around(kind, sc, primary))
    }

    /// `primary` with the scenario's camera pointing and limits.
    fn around(kind: ControllerKind, sc: &Scenario, primary: Primary) -> Self {
        let d = &sc.deputy;
        Self {
            kind,
            primary,
            pointing: Pointing {
                inertia_kgm2: Vector3::from(d.inertia_kgm2),
                wheel_inertia_kgm2: d.wheel_inertia_kgm2,
                torque_max_nm: d.torque_max_nm,
                rate_max_radps: d.body_rate_max_radps,
                pointing_gain_per_s: sc.guidance.pointing_gain_per_s,
                rate_gain_per_s: sc.guidance.rate_gain_per_s,
                w_hill_radps: Vector3::new(0.0, 0.0, sc.dynamics.mean_motion_radps),
            },
            thrust_max_n: d.thrust_max_n,
            n: sc.dynamics.mean_motion_radps,
            mass_kg: d.mass_kg,
        }
    }

    /// The guidance, if this controller is viewpoint guidance.
    pub fn guidance_mut(&mut self) -> Option<&mut Guidance> {
        match &mut self.primary {
            Primary::Guided(g) => Some(g),
            _ => None,
        }
    }

    pub fn command(&mut self, obs: &Observation, know: &Knowledge) -> Command {
        self.command_ahead(obs, obs, know)
    }

    /// [`Self::command`] with the thrust chosen from `thrust_obs`, the
    /// observation predicted to when the thrust will start to act
    /// ([`Observation::ahead`], with a thrust latency), the torque from `obs`.
    pub fn command_ahead(
        &mut self,
        obs: &Observation,
        thrust_obs: &Observation,
        know: &Knowledge,
    ) -> Command {
        let thrust = self.thrust(thrust_obs, know);
        let torque = match self.primary {
            Primary::None => Vector3::zeros(),
            _ => self.pointing.torque(obs),
        };
        Command {
            thrust_hill_n: thrust,
            torque_body_nm: torque,
        }
    }

    fn thrust(&mut self, obs: &Observation, know: &Knowledge) -> Vector3<f64> {
        match &mut self.primary {
            Primary::Guided(g) => g.thrust(obs, know, know.me()),
            Primary::Nmt => {
                // Closed, centred CW ellipse through r: ẋ = n·y/2, ẏ = −2n·x
                // (no drift, no offset; Clohessy & Wiltshire 1960); z is
                // harmonic already and is left alone.
                let r = obs.r_hill_m;
                let v_nmt = Vector3::new(self.n * r.y / 2.0, -2.0 * self.n * r.x, obs.v_hill_mps.z);
                let dv = v_nmt - obs.v_hill_mps;
                if dv.norm() < obs.deadband_mps(NMT_DEADBAND_MPS) {
                    Vector3::zeros()
                } else {
                    let u = dv * (self.mass_kg / obs.dt_s);
                    let peak = u.amax();
                    if peak > self.thrust_max_n {
                        u * (self.thrust_max_n / peak)
                    } else {
                        u
                    }
                }
            }
            Primary::Docking(p) => p.thrust(&obs.r_hill_m, &obs.v_hill_mps, self.thrust_max_n),
            Primary::None => Vector3::zeros(),
            Primary::Adversarial { target, held } => {
                let full = |a: Vector3<f64>| {
                    if a.amax() > 0.0 {
                        a * (self.thrust_max_n / a.amax())
                    } else {
                        Vector3::zeros()
                    }
                };
                match target {
                    AdversarialTarget::Chief => full(-obs.r_hill_m),
                    AdversarialTarget::NearestDeputy => full(
                        obs.neighbors
                            .iter()
                            .map(|n| n.r_hill_m - obs.r_hill_m)
                            .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                            .unwrap_or(-obs.r_hill_m),
                    ),
                    AdversarialTarget::Outward => full(obs.r_hill_m),
                    AdversarialTarget::BangBang => {
                        let t_s = obs.tick as f64 * obs.dt_s;
                        let inward =
                            ((t_s / BANG_BANG_HALF_PERIOD_S).floor() as u64).is_multiple_of(2);
                        full(if inward { -obs.r_hill_m } else { obs.r_hill_m })
                    }
                    AdversarialTarget::HoldFirst => {
                        *held.get_or_insert_with(|| full(-obs.r_hill_m))
                    }
                }
            }
        }
    }

    /// Where the guidance is going, for telemetry and the fleet channel.
    pub fn intent(&self) -> Option<Intent> {
        match &self.primary {
            // Holding before any viewpoint was its own, it claims none.
            Primary::Guided(b) => b.target.as_ref().and_then(|t| {
                Some(Intent {
                    viewpoint: t.viewpoint?,
                    r_target_hill_m: [t.r_hill_m[0], t.r_hill_m[1], t.r_hill_m[2]],
                    arrival_t_s: t.arrival_t_s,
                })
            }),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::test_observation;

    fn adversary(t: AdversarialTarget) -> (Controller, Knowledge) {
        let mut sc = Scenario::default();
        sc.agents.adversarial_target = t;
        let c = Controller::new(ControllerKind::Adversarial, &sc).unwrap();
        (
            c,
            Knowledge::new(halo_proto::DeputyId(1), sc.inspection.points, 0),
        )
    }

    #[test]
    fn each_adversary_thrusts_as_documented() {
        let r = Vector3::new(30.0, -40.0, 0.0);
        let at = |tick| test_observation(tick, r, Vector3::zeros());
        let inward = -r * (1.0 / 40.0);
        let (mut c, k) = adversary(AdversarialTarget::Chief);
        assert_eq!(c.command(&at(0), &k).thrust_hill_n, inward);
        let (mut c, k) = adversary(AdversarialTarget::Outward);
        assert_eq!(c.command(&at(0), &k).thrust_hill_n, -inward);
        // Bang-bang: at the chief for 60 s, then away for 60 s.
        let (mut c, k) = adversary(AdversarialTarget::BangBang);
        assert_eq!(c.command(&at(59), &k).thrust_hill_n, inward);
        assert_eq!(c.command(&at(60), &k).thrust_hill_n, -inward);
        assert_eq!(c.command(&at(120), &k).thrust_hill_n, inward);
        // Hold-first: its first command, whatever the state does after.
        let (mut c, k) = adversary(AdversarialTarget::HoldFirst);
        assert_eq!(c.command(&at(0), &k).thrust_hill_n, inward);
        let moved = test_observation(5, Vector3::new(-80.0, 10.0, 3.0), Vector3::zeros());
        assert_eq!(c.command(&moved, &k).thrust_hill_n, inward);
        // Full thrust on the largest axis.
        assert_eq!(inward.amax(), 1.0);
    }
}

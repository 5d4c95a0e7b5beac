//! Primary controllers. Each maps an observation (and what the deputy
//! knows) to a thrust in Hill's axes and a body torque. None of them is a
//! safety function: that is the RTA's job (next issue).

use crate::guidance::Baseline;
use crate::knowledge::Knowledge;
use crate::observation::Observation;
use crate::pointing::Pointing;
use halo_dynamics::scenario::{AdversarialTarget, Scenario};
use halo_proto::fleet::Intent;
use halo_proto::ControllerKind;
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub enum Primary {
    Baseline(Box<Baseline>),
    None,
    Adversarial(AdversarialTarget),
}

/// A primary translational controller plus camera pointing.
#[derive(Debug, Clone)]
pub struct Controller {
    pub kind: ControllerKind,
    primary: Primary,
    pub pointing: Pointing,
    thrust_max_n: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct Command {
    pub thrust_hill_n: Vector3<f64>,
    pub torque_body_nm: Vector3<f64>,
}

impl Controller {
    pub fn new(kind: ControllerKind, sc: &Scenario) -> Self {
        let primary = match kind {
            ControllerKind::Baseline => Primary::Baseline(Box::new(Baseline::new(sc))),
            ControllerKind::None => Primary::None,
            ControllerKind::Adversarial => Primary::Adversarial(sc.agents.adversarial_target),
        };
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
        }
    }

    pub fn command(&mut self, obs: &Observation, know: &Knowledge) -> Command {
        let thrust = match &mut self.primary {
            Primary::Baseline(b) => b.thrust(obs, know, know.me()),
            Primary::None => Vector3::zeros(),
            Primary::Adversarial(target) => {
                let aim = match target {
                    AdversarialTarget::Chief => Some(-obs.r_hill_m),
                    AdversarialTarget::NearestDeputy => obs
                        .neighbors
                        .iter()
                        .map(|n| n.r_hill_m - obs.r_hill_m)
                        .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                        .or(Some(-obs.r_hill_m)),
                };
                match aim {
                    Some(a) if a.amax() > 0.0 => a * (self.thrust_max_n / a.amax()),
                    _ => Vector3::zeros(),
                }
            }
        };
        let torque = match self.primary {
            Primary::None => Vector3::zeros(),
            _ => self.pointing.torque(obs),
        };
        Command {
            thrust_hill_n: thrust,
            torque_body_nm: torque,
        }
    }

    /// Where the guidance is going, for telemetry and the fleet channel.
    pub fn intent(&self) -> Option<Intent> {
        match &self.primary {
            Primary::Baseline(b) => b.target.as_ref().map(|t| Intent {
                viewpoint: t.viewpoint,
                r_target_hill_m: [t.r_hill_m[0], t.r_hill_m[1], t.r_hill_m[2]],
                arrival_t_s: t.arrival_t_s,
            }),
            _ => None,
        }
    }
}

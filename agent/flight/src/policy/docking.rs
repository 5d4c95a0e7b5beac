//! The docking policy's contract (reference §5): what it observes, what it
//! commands, and the loaded network. The training environment
//! (`halo_learn::docking`) and the flight software both observe through
//! [`docking_obs`], so a policy flies in a mission what it learned on.
//!
//! **Observation** ([`DOCKING_OBS_LEN`]): r (/100 m), v (/0.5 m/s), ‖r‖
//! (/100 m), ‖v‖ (/0.5 m/s), the speed-limit margin (/0.2 m/s), the
//! closing speed −v·r̂ (/0.5 m/s), all in Hill's frame.
//! **Action**: the NNCS action layout (5 thrust levels per axis,
//! [`crate::policy::nncs::nncs_thrust`]).

use crate::policy::actions::greedy_action;
use crate::policy::mlp::{Mlp, MlpF32, Workspace, Workspace32};
use crate::policy::nncs::{nncs_thrust, NNCS_HEADS};
use crate::policy::{NetworkSpec, Policy, PolicyError};
use halo_physics::docking::speed_limit_mps;
use nalgebra::Vector3;
use std::sync::Arc;

pub const DOCKING_OBS_LEN: usize = 10;
/// Control step the docking policy is trained and flown at, s.
pub const DOCKING_STEP_S: f64 = 1.0;
/// The network's name in a docking policy set.
pub const DOCKING_NET: &str = "docking";
/// How far inside the task's speed limit the `docking` RTA set flies, m/s:
/// a margin for sensing and model error (its v0 is 0.2 − 0.01 m/s).
pub const RTA_SPEED_MARGIN_MPS: f64 = 0.01;

pub fn docking_spec() -> NetworkSpec {
    NetworkSpec {
        obs: "docking-v1".into(),
        obs_len: DOCKING_OBS_LEN,
        action: "thrust-5-levels-per-axis".into(),
        heads: NNCS_HEADS.to_vec(),
        step_s: DOCKING_STEP_S,
    }
}

/// The docking observation of a deputy at `r_hill_m`, `v_hill_mps`.
pub fn docking_obs(r_hill_m: &Vector3<f64>, v_hill_mps: &Vector3<f64>) -> [f64; DOCKING_OBS_LEN] {
    let (r, v) = (r_hill_m, v_hill_mps);
    let d = r.norm();
    let closing = if d > 0.0 { -v.dot(r) / d } else { 0.0 };
    [
        r.x / 100.0,
        r.y / 100.0,
        r.z / 100.0,
        v.x / 0.5,
        v.y / 0.5,
        v.z / 0.5,
        d / 100.0,
        v.norm() / 0.5,
        (speed_limit_mps(d) - v.norm()) / 0.2,
        closing / 0.5,
    ]
}

/// A docking policy set's network, as trained (f64) and as flown by
/// default (f32, [`MlpF32`]).
#[derive(Debug, Clone)]
pub struct DockingNet {
    pub name: String,
    pub net: Arc<Mlp>,
    pub net_f32: Arc<MlpF32>,
}

impl DockingNet {
    pub fn from_policy(p: &Policy) -> Result<DockingNet, PolicyError> {
        let net = p.network(DOCKING_NET, &docking_spec())?;
        Ok(DockingNet {
            name: p.manifest.name.clone(),
            net: Arc::new(net.clone()),
            net_f32: Arc::new(MlpF32::new(net)),
        })
    }
}

/// The docking policy in flight: observe, take each thrust axis's most
/// likely level, thrust. In f32 ([`MlpF32`], the default) or in f64 (the
/// trained network exactly, `guidance.nncs_precision = "f64"`).
#[derive(Debug, Clone)]
pub enum DockingPilot {
    F32 { net: Arc<MlpF32>, ws: Workspace32 },
    F64 { net: Arc<Mlp>, ws: Workspace },
}

impl DockingPilot {
    pub fn new(net: &DockingNet, f64_precision: bool) -> DockingPilot {
        if f64_precision {
            DockingPilot::F64 {
                net: net.net.clone(),
                ws: Workspace::default(),
            }
        } else {
            DockingPilot::F32 {
                net: net.net_f32.clone(),
                ws: Workspace32::default(),
            }
        }
    }

    /// Thrust in Hill's axes, N, for a deputy at `r_hill_m`, `v_hill_mps`
    /// with per-axis saturation `u_max_n`.
    pub fn thrust(
        &mut self,
        r_hill_m: &Vector3<f64>,
        v_hill_mps: &Vector3<f64>,
        u_max_n: f64,
    ) -> Vector3<f64> {
        let obs = docking_obs(r_hill_m, v_hill_mps);
        let logits = match self {
            DockingPilot::F32 { net, ws } => net.forward(&obs, ws),
            DockingPilot::F64 { net, ws } => net.forward(&obs, ws),
        };
        nncs_thrust(greedy_action(logits, &NNCS_HEADS), u_max_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_observation_scales_each_term_as_documented() {
        let r = Vector3::new(0.0, 100.5, 0.0);
        let v = Vector3::new(0.0, -0.25, 0.0);
        let o = docking_obs(&r, &v);
        assert_eq!(o[1], 1.005);
        assert_eq!(o[4], -0.5);
        assert_eq!(o[6], 1.005);
        assert_eq!(o[7], 0.5);
        // Closing at 0.25 m/s.
        assert_eq!(o[9], 0.5);
        let margin = speed_limit_mps(100.5) - 0.25;
        assert!((o[8] - margin / 0.2).abs() < 1e-15);
        // At the chief's centre the closing speed is defined as 0.
        assert_eq!(docking_obs(&Vector3::zeros(), &v)[9], 0.0);
    }
}

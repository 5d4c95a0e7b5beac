//! The high-level planner's learned part: the features a Q-network scores
//! each candidate hop by, the decision log DQN learns from, and the
//! network specs of a hierarchical policy set (planner + NNCS).
//!
//! **Candidates** ([`Candidate`]) are what the guidance offers: every feasible
//! (viewpoint, hop time) pair, hop time in the policy set's hop times
//! (manifest `planner_hop_times_s`, default [`HOP_TIMES_S`]). The Q-network
//! sees one candidate at a time (an "action-in" Q-network: Q(s, a) =
//! MLP(φ(s, a)) → 1), so it generalises over viewpoints and copes with a
//! varying number of feasible hops.
//!
//! **Features** φ(s, a) ([`PLANNER_FEAT_LEN`]): lit unseen points in view
//! on arrival (/20), unlit unseen points in view (/20), first-burn Δv
//! (/0.2 m/s), hop time (/1200 s), hop angle (/π), distance from the
//! viewpoint to the nearest sensed neighbour (/100 m, capped at 3),
//! fleet-known coverage, mission time (/max time), sun direction x and y
//! in Hill's frame, and the number of peers heard on the fleet channel (/3).
//! Without radio the planner still works: the peer terms are zero and
//! coverage is its own.
//!
//! **Reward** of a decision (computed by the trainer from the log, per
//! deputy, over the hop it chose): `points_weight`·(points newly known
//! seen) − `dv_weight`·Δv − `time_weight`·(hop time / 600 s) −
//! `rta_weight`·(RTA interventions / 100) − `crash_weight`·(entries into
//! the 15 m crash radius), and `success_bonus` when the fleet reaches the
//! coverage target.

use crate::knowledge::Knowledge;
use crate::observation::Observation;
use crate::policy::mlp::{Mlp, MlpF32};
use crate::policy::nncs::{COAST_S, NNCS_HEADS, NNCS_OBS_LEN, NNCS_STEP_S};
use crate::policy::{NetworkSpec, Policy, PolicyError};
use nalgebra::Vector3;
use std::sync::Arc;

pub use crate::policy::nncs::HOP_TIMES_S;

/// A feasible next hop, with what the planner scores it by.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub viewpoint: u16,
    pub r_hill_m: Vector3<f64>,
    pub hop_s: f64,
    /// Points not yet known seen that will be in view and lit on arrival.
    pub lit: f64,
    /// Points not yet known seen in view but unlit on arrival.
    pub unlit: f64,
    /// Δv of the first transfer burn, m/s.
    pub dv_mps: f64,
    /// Angle between the current position and the viewpoint, rad.
    pub angle_rad: f64,
    /// Distance from the viewpoint to the nearest sensed neighbour, m (∞ if none).
    pub neighbor_m: f64,
}

pub const PLANNER_FEAT_LEN: usize = 12;

/// Spec of the NNCS network this build flies.
pub fn nncs_spec() -> NetworkSpec {
    NetworkSpec {
        obs: "nncs-v1".into(),
        obs_len: NNCS_OBS_LEN,
        action: "thrust-5-levels-per-axis".into(),
        heads: NNCS_HEADS.to_vec(),
        step_s: NNCS_STEP_S,
    }
}

/// Spec of the planner Q-network this build runs.
pub fn planner_spec() -> NetworkSpec {
    NetworkSpec {
        obs: "planner-candidate-v1".into(),
        obs_len: PLANNER_FEAT_LEN,
        action: "q-value-per-candidate".into(),
        heads: vec![1],
        step_s: 0.0,
    }
}

/// φ(s, a) of one candidate (see the module documentation).
pub fn candidate_features(
    c: &Candidate,
    obs: &Observation,
    know: &Knowledge,
    max_time_s: f64,
) -> [f64; PLANNER_FEAT_LEN] {
    [
        c.lit / 20.0,
        c.unlit / 20.0,
        (c.dv_mps / 0.2).min(5.0),
        c.hop_s / 1200.0,
        c.angle_rad / std::f64::consts::PI,
        (c.neighbor_m / 100.0).min(3.0),
        know.coverage(),
        obs.t_s / max_time_s.max(1.0),
        obs.sun_hill.x,
        obs.sun_hill.y,
        know.peers().count() as f64 / 3.0,
        1.0,
    ]
}

/// One planner decision, for learning. The trainer fills the outcome
/// fields at the tick the decision was taken.
#[derive(Debug, Clone, Default)]
pub struct PlannerDecision {
    pub t_s: f64,
    /// Features of every candidate, row-major (candidates × PLANNER_FEAT_LEN).
    pub candidates: Vec<f32>,
    pub chosen: usize,
    /// Snapshot at decision time: points known seen, Δv used, RTA interventions.
    pub known_points: u32,
    pub delta_v_mps: f64,
    pub interventions: u64,
    pub keep_out_entries: u32,
}

/// The networks of a hierarchical policy set, shared by every deputy of
/// a process.
#[derive(Debug, Clone)]
pub struct Nets {
    pub name: String,
    pub planner: Arc<Mlp>,
    pub nncs: Arc<Mlp>,
    /// The NNCS in f32, as flown ([`MlpF32`]).
    pub nncs_f32: Arc<MlpF32>,
    /// Hop durations the planner chooses among, s.
    pub hop_times_s: Vec<f64>,
}

/// Check a planner hop-time set: 1–8 values, each in (2·30 s, 3000 s]
/// (the CW transfer is singular near kπ/n = 3059 s).
pub fn validate_hop_times(h: &[f64]) -> Result<(), String> {
    if h.is_empty() || h.len() > 8 {
        return Err(format!("need 1 to 8 hop times, got {}", h.len()));
    }
    for &t in h {
        if !(t.is_finite() && t > 2.0 * COAST_S && t <= 3000.0) {
            return Err(format!("hop time {t} s is outside (60, 3000] s"));
        }
    }
    Ok(())
}

impl Nets {
    /// Load policy `name` (a name under a models directory, or a path) and
    /// check both networks against this build's specs.
    pub fn load(name: &str) -> Result<Nets, PolicyError> {
        let p = Policy::open(name)?;
        Self::from_policy(&p)
    }

    pub fn from_policy(p: &Policy) -> Result<Nets, PolicyError> {
        let hop_times_s = p
            .manifest
            .planner_hop_times_s
            .clone()
            .unwrap_or_else(|| HOP_TIMES_S.to_vec());
        validate_hop_times(&hop_times_s).map_err(|msg| PolicyError::Format {
            path: p.dir.join(crate::policy::MANIFEST_FILE),
            msg: format!("planner_hop_times_s: {msg}"),
        })?;
        Ok(Self::new(
            &p.manifest.name,
            p.network("planner", &planner_spec())?,
            p.network("nncs", &nncs_spec())?,
            &hop_times_s,
        ))
    }

    /// The set `name` of these networks (the NNCS also in f32).
    pub fn new(name: &str, planner: &Mlp, nncs: &Mlp, hop_times_s: &[f64]) -> Nets {
        Nets {
            name: name.into(),
            planner: Arc::new(planner.clone()),
            nncs: Arc::new(nncs.clone()),
            nncs_f32: Arc::new(MlpF32::new(nncs)),
            hop_times_s: hop_times_s.to_vec(),
        }
    }
}

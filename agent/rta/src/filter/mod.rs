//! The RTA filter: ASIF on the barrier rows, switching fuel limit, backup
//! fallback, the sampled-data guard, and the decision record.
//!
//! * this module: the [`Rta`] itself, its constraint slots and what an
//!   operator may change (enable, parameters, priority);
//! * [`channel`]: what both actuator channels share (barrier rows to QP
//!   half-spaces with priority-weighted slack, the decision record);
//! * [`thrust`]: one thrust step (fuel limit, fallbacks);
//! * [`guard`]: the thrust channel's sampled-data guard;
//! * [`torque`]: one torque step (switching attitude constraints, wheel-aware box);
//! * [`decision`]: the explainable record of a step.

mod channel;
mod decision;
mod guard;
#[cfg(test)]
mod tests;
mod thrust;
mod torque;

pub use decision::{Decision, RowReport, SolverPath};

use crate::barrier::{Barrier, Channel, Hardness, Row};
use crate::params::{Param, ParamError};
use crate::qp::{HalfSpace, Qp};
use crate::sets;
use crate::state::{FailedThrust, Model, RtaState};
use halo_physics::cwh::CwhStep;
use nalgebra::Vector3;
use serde::Serialize;

/// ‖u_act − u_des‖ above which the filter counts as intervening, N
/// (the reference's epsilon).
pub const INTERVENTION_EPS_N: f64 = 1e-2;
/// Slack weight of the rank-1 soft constraint; each lower rank is 10×
/// cheaper to relax (1e9 … 1e3 for 7 soft constraints). The wide spread
/// makes the weighted relaxation follow the priority order closely (a
/// higher-ranked constraint takes ~10× less slack than the one below it).
const TOP_SLACK_WEIGHT: f64 = 1e9;
const SLACK_WEIGHT_RATIO: f64 = 10.0;
/// Slack weight on hard rows in the least-violation fallback (only used when
/// the hard barriers cannot all hold).
const HARD_FALLBACK_WEIGHT: f64 = 1e12;
/// Bisection steps of the sampled-data guard's blend toward coasting or
/// braking (resolution 2⁻¹⁰ of the way).
const GUARD_BISECTIONS: u32 = 10;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RtaError {
    #[error("unknown constraint set `{0}`; known sets: inspection-1v1, multi, docking, off")]
    UnknownSet(String),
    #[error("constraint set has no constraint `{0}`")]
    UnknownConstraint(String),
    #[error("`{0}` is a hard constraint (collision): it cannot be disabled")]
    HardCannotBeDisabled(String),
    #[error("priority order must list every soft constraint exactly once; expected {expected:?}, got {got:?}")]
    BadPriority {
        expected: Vec<String>,
        got: Vec<String>,
    },
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// One constraint as the operator sees it ([`Rta::config`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintConfig {
    pub name: &'static str,
    pub hardness: Hardness,
    pub enabled: bool,
    /// Rank among the soft constraints (1 = relaxed last); none for hard ones.
    pub rank: Option<u32>,
    pub params: Vec<Param>,
}

/// The fuel limit's settings and state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FuelLimit {
    pub enabled: bool,
    pub budget_mps: f64,
    /// The natural-motion parking backup is flying (for the rest of the mission).
    pub latched: bool,
    /// Δv kept back at the latch for corrections on the parking orbit, m/s
    /// (plus 9σ of the velocity estimate).
    pub reserve_mps: f64,
    /// Closest approach to the chief of the parking orbit, m (the crash
    /// radius plus a margin, plus 3σ of the position estimate).
    pub park_clearance_m: f64,
    /// Parked, the backup coasts while its motion as it is passes the coast
    /// check; else it corrects, unless the correction is under this (‖·‖₁, m/s).
    pub park_deadband_mps: f64,
}

/// Δv the fuel limit keeps back at the latch for corrections on the parking orbit, m/s (halo design).
pub const FUEL_RESERVE_MPS: f64 = 0.5;
/// Margin of the parking orbit over the crash radius, m (halo design).
pub const PARK_MARGIN_M: f64 = 2.0;
/// Smallest correction the parking backup flies, m/s (‖·‖₁; halo design:
/// the guidance's smallest, `guidance.deadband_mps`). Small, because an
/// along-track drift rate left uncorrected moves a coasting deputy 3·δ·t:
/// 2 mm/s is 37 m in one orbit. Noise is not chased: a motion whose coast,
/// drift included, passes the check is not corrected.
pub const PARK_DEADBAND_MPS: f64 = 1e-4;
/// A parked deputy whose coast is verified to keep the collision distance
/// (plus [`PARK_MARGIN_M`]) for an orbit, and the crash radius for this
/// long (s), flies its parking backup without the chief's collision row
/// (halo design: twelve re-checks of the orbit).
pub const PARKED_KEEP_OUT_HORIZON_S: f64 = 120.0;
/// Steps a parked deputy coasts before it re-verifies its parking orbit
/// against the chief and the neighbours' coasting motion (halo design).
pub const PARK_RECHECK_STEPS: u64 = 10;
/// Steps after the fuel latch for which a latched deputy still enforces
/// its share of the condition with cooperating neighbours (the default of
/// [`Rta::set_latch_handover_steps`]); after them the neighbours, told of
/// the latch by its fleet messages, count it as non-cooperative and take
/// the whole condition, assuming it coasts. A neighbour that stops hearing
/// it does the same. The latched deputy's own thrust (its parking burns)
/// then keeps L_g h·u ≥ −α(h) on the non-cooperative barrier: with the
/// neighbour's ḣ ≥ −α(h) for the coast, the pair keeps ḣ ≥ −2α(h), still a
/// barrier condition, and coasting always satisfies it.
pub const LATCH_HANDOVER_STEPS: u64 = 30;

/// The whole filter configuration: constraints in priority order, the
/// sampled-data guard, the fuel limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Config {
    pub set: String,
    pub constraints: Vec<ConstraintConfig>,
    pub sampled_data_guard: bool,
    pub fuel_limit: FuelLimit,
}

/// Run-time state of one constraint.
#[derive(Debug)]
pub(super) struct Slot {
    pub(super) barrier: Box<dyn Barrier>,
    pub(super) enabled: bool,
}

/// The deputy's RTA.
#[derive(Debug)]
pub struct Rta {
    set: String,
    model: Model,
    slots: Vec<Slot>,
    fuel_enabled: bool,
    pub fuel_budget_mps: f64,
    fuel_latched: bool,
    /// The latch was asked for ([`Rta::park`]), not forced by the budget.
    parked_on_request: bool,
    /// Steps flown latched (see [`LATCH_HANDOVER_STEPS`]).
    latched_steps: u64,
    latch_handover_steps: u64,
    /// Per thrust row of the step: handed over to a cooperating neighbour.
    waived: Vec<bool>,
    /// Δv this filter has commanded so far (‖u‖₁/m·dt summed), m/s: the
    /// spend it counts is the larger of this and the sensed one, so
    /// commands still in flight (actuator latency) are never spent twice.
    dv_commanded_mps: f64,
    fuel_reserve_mps: f64,
    park_clearance_m: f64,
    park_deadband_mps: f64,
    /// Neighbours' coasting motion over one orbit, for the parking choice.
    drift: crate::backup::DriftTable,
    /// The same at 6 s spacing, for the parked coast's clearance.
    drift_fine: crate::backup::DriftTable,
    /// On the J2 truth: the chief's orbit, propagated on board from the
    /// scenario's (time, ECI state), for the truth's coast table.
    chief_eci: Option<(f64, halo_physics::orbit::EciState)>,
    /// Steps left before a coasting parked deputy re-verifies its orbit.
    park_coast_steps: u64,
    /// The parking orbit a manoeuvre is under way to (Hill state of a body
    /// on it, where the deputy was last step) and the steps flown to it.
    park_target: Option<(halo_physics::cwh::State6, u64)>,
    rows: Vec<Row>,
    half: Vec<HalfSpace>,
    decision: Decision,
    torque_rows: Vec<Row>,
    torque_half: Vec<HalfSpace>,
    torque_decision: Decision,
    /// Reused per-step buffers (no allocation on the pass and exact paths).
    slack_buf: Vec<f64>,
    torque_slack_buf: Vec<f64>,
    /// The QP solver with its cached clarabel workspaces.
    qp: Qp,
    /// Per slot: a switching constraint's backup is flying.
    switched: Vec<bool>,
    /// The sampled-data guard: the exact one-step CWH transition of the
    /// model, the predicted state and its rows (reused buffers).
    cwh: CwhStep,
    /// The sun's turn over one step, −n·dt about ẑ.
    sun_turn: nalgebra::Rotation3<f64>,
    pred: RtaState,
    pred_rows: Vec<Row>,
    /// Rows (indices into `rows`) the guard holds: satisfied at the sample
    /// and not relaxed by the QP.
    guarded: Vec<usize>,
    guard_on: bool,
    /// With a thrust latency: the last `thrust_latency_ticks` commands
    /// (oldest first), still on their way to the thrusters, and the state
    /// predicted over them (a reused buffer).
    in_flight: std::collections::VecDeque<Vector3<f64>>,
    delayed: RtaState,
    /// The state with the neighbours a latched deputy has handed the
    /// shared condition to counted as non-cooperative (a reused buffer).
    handed: RtaState,
}

/// Write a row's name into a reused buffer (no allocation once it has capacity).
pub(super) fn write_row_name(out: &mut String, slots: &[Slot], r: &Row) {
    use std::fmt::Write;
    out.clear();
    out.push_str(slots[r.constraint].barrier.spec().name);
    if let Some(p) = r.peer {
        let _ = write!(out, "({p})");
    }
}

pub(super) fn row_name(slots: &[Slot], r: &Row) -> String {
    let mut s = String::new();
    write_row_name(&mut s, slots, r);
    s
}

impl Rta {
    pub fn new(set: &str, model: Model, fuel_budget_mps: f64) -> Result<Self, RtaError> {
        let (barriers, fuel) =
            sets::build(set, &model).ok_or_else(|| RtaError::UnknownSet(set.to_string()))?;
        Ok(Self {
            set: set.to_string(),
            model,
            slots: barriers
                .into_iter()
                .map(|barrier| Slot {
                    barrier,
                    enabled: true,
                })
                .collect(),
            fuel_enabled: fuel,
            fuel_budget_mps,
            fuel_latched: false,
            parked_on_request: false,
            latched_steps: 0,
            latch_handover_steps: LATCH_HANDOVER_STEPS,
            waived: Vec::new(),
            dv_commanded_mps: 0.0,
            fuel_reserve_mps: FUEL_RESERVE_MPS,
            park_clearance_m: model.limits.keep_out_m + PARK_MARGIN_M,
            park_deadband_mps: PARK_DEADBAND_MPS,
            drift: crate::backup::DriftTable::new(model.n),
            drift_fine: crate::backup::DriftTable::with_samples(
                model.n,
                crate::backup::FINE_DRIFT_SAMPLES,
            ),
            chief_eci: None,
            park_coast_steps: 0,
            park_target: None,
            rows: Vec::with_capacity(32),
            half: Vec::with_capacity(40),
            decision: Decision::default(),
            torque_rows: Vec::with_capacity(16),
            torque_half: Vec::with_capacity(24),
            torque_decision: Decision::default(),
            slack_buf: Vec::with_capacity(40),
            torque_slack_buf: Vec::with_capacity(24),
            qp: Qp::default(),
            switched: Vec::new(),
            cwh: CwhStep::new(model.n, model.dt_s, model.mass_kg),
            // Reference sun model ŝ = (cos θ, −sin θ, 0), θ = θ0 + n·t: a turn by −n·dt about ẑ per step.
            sun_turn: nalgebra::Rotation3::from_axis_angle(
                &Vector3::z_axis(),
                -model.n * model.dt_s,
            ),
            pred: RtaState::default(),
            pred_rows: Vec::with_capacity(32),
            guarded: Vec::with_capacity(32),
            guard_on: true,
            in_flight: std::collections::VecDeque::with_capacity(
                model.thrust_latency_ticks as usize + 1,
            ),
            delayed: RtaState::default(),
            handed: RtaState::default(),
        })
    }

    /// Slack QPs that needed clarabel (the exact active set did not conclude).
    pub fn clarabel_solves(&self) -> u64 {
        self.qp.clarabel_solves
    }

    pub fn set_name(&self) -> &str {
        &self.set
    }
    pub fn model(&self) -> &Model {
        &self.model
    }
    pub fn fuel_latched(&self) -> bool {
        self.fuel_latched
    }

    /// Park now: fly the passively safe parking orbit exactly as the fuel
    /// latch does (neighbours are told by the fleet messages' advert), until
    /// [`Rta::unpark`]. The flight software asks for it when the ground has
    /// been out of reach for `links.ground_lost_park_s`. A deputy already
    /// latched by its budget stays so.
    pub fn park(&mut self) {
        if !self.fuel_latched {
            self.fuel_latched = true;
            self.parked_on_request = true;
            self.latched_steps = 0;
            self.park_coast_steps = 0;
            self.park_target = None;
        }
    }

    /// Leave a parking orbit [`Rta::park`] asked for; `false` (and still
    /// parked) if the fuel limit latched it, which holds for the mission.
    /// The budget is checked again from the next step.
    pub fn unpark(&mut self) -> bool {
        if !self.parked_on_request {
            return false;
        }
        self.parked_on_request = false;
        self.fuel_latched = false;
        self.latched_steps = 0;
        self.park_coast_steps = 0;
        self.park_target = None;
        true
    }

    /// Parked on request ([`Rta::park`]), not by the budget.
    pub fn parked_on_request(&self) -> bool {
        self.parked_on_request
    }

    /// Steps after the fuel latch before the shared deputy–deputy condition
    /// is left to cooperating neighbours: flight software sets its
    /// cooperation window (fleet delay + 3 fleet periods), by which time
    /// every neighbour has heard of the latch or stopped counting on it.
    pub fn set_latch_handover_steps(&mut self, steps: u64) {
        self.latch_handover_steps = steps;
    }

    /// Thrust directions known to be failed off (flight software's fault
    /// detection): from the next step the thrust box shuts them, the
    /// braking barriers count only the authority left, and every backup is
    /// clamped to what can still fire.
    pub fn set_failed_thrust(&mut self, failed: FailedThrust) {
        self.model.failed_thrust = failed;
        self.park_coast_steps = 0;
        self.park_target = None;
    }

    /// Turn the sampled-data guard on (the default) or off. Off, the
    /// filter is exactly the continuous-time ASIF of the reference
    /// run-time-assurance package (for case-by-case comparisons).
    pub fn set_sampled_data_guard(&mut self, on: bool) {
        self.guard_on = on;
    }

    /// Start a new episode of a training or evaluation environment: clear
    /// the fuel latch and the switching constraints' backup flags, which
    /// belong to the episode that set them. (Flight software never calls
    /// this: a latch holds for the rest of a mission.)
    pub fn new_episode(&mut self) {
        self.fuel_latched = false;
        self.parked_on_request = false;
        self.latched_steps = 0;
        self.dv_commanded_mps = 0.0;
        self.park_coast_steps = 0;
        self.park_target = None;
        self.in_flight.clear();
        self.switched.iter_mut().for_each(|s| *s = false);
    }

    /// The configuration an operator sees: every constraint in priority
    /// order with its hardness, whether it is on, its rank among the soft
    /// ones (1 = relaxed last) and its parameters; and the fuel limit.
    pub fn config(&self) -> Config {
        let mut rank = 0;
        let constraints = self
            .slots
            .iter()
            .map(|s| {
                let hardness = s.barrier.spec().hardness;
                if hardness == Hardness::Soft {
                    rank += 1;
                }
                ConstraintConfig {
                    name: s.barrier.spec().name,
                    hardness,
                    enabled: s.enabled,
                    rank: (hardness == Hardness::Soft).then_some(rank),
                    params: s.barrier.params(),
                }
            })
            .collect();
        Config {
            set: self.set.clone(),
            constraints,
            sampled_data_guard: self.guard_on,
            fuel_limit: FuelLimit {
                enabled: self.fuel_enabled,
                budget_mps: self.fuel_budget_mps,
                latched: self.fuel_latched,
                reserve_mps: self.fuel_reserve_mps,
                park_clearance_m: self.park_clearance_m,
                park_deadband_mps: self.park_deadband_mps,
            },
        }
    }

    /// Is constraint `name` in this set and enabled?
    pub fn is_enabled(&self, name: &str) -> bool {
        self.slots
            .iter()
            .any(|s| s.enabled && s.barrier.spec().name == name)
    }

    /// Constraint names in priority order.
    pub fn constraint_names(&self) -> Vec<&'static str> {
        self.slots.iter().map(|s| s.barrier.spec().name).collect()
    }

    fn slot_mut(&mut self, name: &str) -> Result<&mut Slot, RtaError> {
        self.slots
            .iter_mut()
            .find(|s| s.barrier.spec().name == name)
            .ok_or_else(|| RtaError::UnknownConstraint(name.to_string()))
    }

    /// Turn a constraint on or off. Hard constraints stay on.
    pub fn set_enabled(&mut self, name: &str, enabled: bool) -> Result<(), RtaError> {
        let slot = self.slot_mut(name)?;
        if !enabled && slot.barrier.spec().hardness == Hardness::Hard {
            return Err(RtaError::HardCannotBeDisabled(name.to_string()));
        }
        slot.enabled = enabled;
        Ok(())
    }

    /// Set a parameter (validated; a bad value keeps the old one).
    pub fn set_param(&mut self, name: &str, param: &str, value: f64) -> Result<(), RtaError> {
        Ok(self.slot_mut(name)?.barrier.set_param(param, value)?)
    }

    /// Parameters of one constraint.
    pub fn params(&self, name: &str) -> Result<Vec<Param>, RtaError> {
        self.slots
            .iter()
            .find(|s| s.barrier.spec().name == name)
            .map(|s| s.barrier.params())
            .ok_or_else(|| RtaError::UnknownConstraint(name.to_string()))
    }

    /// Reorder the soft constraints (first = rank 1, relaxed last). Hard ones keep their place ahead.
    pub fn set_priority(&mut self, order: &[String]) -> Result<(), RtaError> {
        let soft: Vec<String> = self
            .slots
            .iter()
            .filter(|s| s.barrier.spec().hardness == Hardness::Soft)
            .map(|s| s.barrier.spec().name.to_string())
            .collect();
        let mut a = soft.clone();
        let mut b = order.to_vec();
        a.sort();
        b.sort();
        if a != b {
            return Err(RtaError::BadPriority {
                expected: soft,
                got: order.to_vec(),
            });
        }
        let (mut hard, mut rest): (Vec<Slot>, Vec<Slot>) = self
            .slots
            .drain(..)
            .partition(|s| s.barrier.spec().hardness == Hardness::Hard);
        for name in order {
            if let Some(i) = rest.iter().position(|s| s.barrier.spec().name == name) {
                hard.push(rest.remove(i));
            }
        }
        self.slots = hard;
        Ok(())
    }

    /// Help cards: name, hardness, text, parameters.
    pub fn help(&self) -> Vec<(&'static str, Hardness, &'static str, Vec<Param>)> {
        self.slots
            .iter()
            .map(|s| {
                (
                    s.barrier.spec().name,
                    s.barrier.spec().hardness,
                    s.barrier.spec().help,
                    s.barrier.params(),
                )
            })
            .collect()
    }

    /// Rows at `s` of the enabled constraints on `channel`, into `out`.
    fn build(&self, s: &RtaState, channel: Channel, out: &mut Vec<Row>) {
        out.clear();
        for (i, slot) in self.slots.iter().enumerate() {
            if slot.enabled && slot.barrier.spec().channel == channel {
                slot.barrier.rows(i, s, &self.model, out);
            }
        }
    }

    /// Thrust-channel rows at `s`; `rows()` reads them.
    fn build_rows(&mut self, s: &RtaState) {
        let mut rows = std::mem::take(&mut self.rows);
        self.build(s, Channel::Thrust, &mut rows);
        // Model mismatch: an unmodelled acceleration d (‖d‖ ≤ d_max) adds
        // ∇ᵥh·d to ḣ, so each row keeps |∇ᵥh|·d_max = ‖L_g h‖·m·d_max in
        // hand (robust CBF, Jankovic, Automatica 96, 2018, eq. 9). A row
        // about a neighbour covers its mismatch too (relative motion).
        let m = &self.model;
        if m.truth != crate::state::Truth::Cwh {
            let d =
                |r: &Vector3<f64>, v: &Vector3<f64>| m.truth.mismatch_mps2(m.n, r.norm(), v.norm());
            let own = d(&s.r_hill_m, &s.v_hill_mps);
            for row in rows.iter_mut() {
                let peer = row
                    .peer
                    .and_then(|id| s.peers.iter().find(|p| p.id == id))
                    .map_or(0.0, |p| d(&p.r_hill_m, &p.v_hill_mps));
                row.lf -= row.lg.norm() * m.mass_kg * (own + peer);
            }
        }
        self.rows = rows;
    }

    /// Does the set constrain torque at all?
    pub fn has_torque_constraints(&self) -> bool {
        self.slots
            .iter()
            .any(|s| s.barrier.spec().channel == Channel::Torque)
    }

    /// The torque-channel rows of the last torque step.
    pub fn torque_rows(&self) -> &[Row] {
        &self.torque_rows
    }

    /// The rows of the last filter step.
    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// h of every enabled row at `s`, named (for monitoring violations).
    pub fn evaluate(&mut self, s: &RtaState) -> Vec<(String, f64, Hardness)> {
        self.build_rows(s);
        self.rows
            .iter()
            .map(|r| {
                (
                    row_name(&self.slots, r),
                    r.h,
                    self.slots[r.constraint].barrier.spec().hardness,
                )
            })
            .collect()
    }
}

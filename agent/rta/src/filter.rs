//! The RTA filter: ASIF on the barrier rows, switching fuel limit, backup
//! fallback, and the decision record.

use crate::backup::{attitude_backup_torque, braking, nmt_entry, nmt_entry_cost, rate_damping};
use crate::constraint::{Barrier, Channel, Hardness, Model, Param, ParamError, Row, RtaState};
use crate::qp::{box_rows, HalfSpace, Qp, Solved};
use crate::sets;
use halo_physics::cwh::CwhStep;
use nalgebra::Vector3;
use serde::Serialize;
use std::time::Instant;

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

/// How the filter produced u_act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverPath {
    /// u_des satisfied every row: passed through without a solve.
    Pass,
    /// Exact small-QP projection (every constraint held).
    Exact,
    /// Weighted slack QP (some soft constraints relaxed): exact active set,
    /// clarabel if that does not conclude.
    Slack,
    /// A backup controller flew instead.
    Backup,
}

/// One constraint row at the decision.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowReport {
    pub name: String,
    pub h: f64,
    pub slack: f64,
}

/// The explainable record of one filter step.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Decision {
    pub intervened: bool,
    pub u_des: [f64; 3],
    pub u_act: [f64; 3],
    /// ‖u_act − u_des‖, N.
    pub deviation_n: f64,
    /// Constraints binding at u_act (or violated by u_des), with h.
    pub binding: Vec<RowReport>,
    /// Total slack used on soft constraints.
    pub slack_used: f64,
    pub path: Option<SolverPath>,
    /// Why a backup flew, if one did.
    pub fallback: Option<String>,
    /// How far (0–1) the sampled-data guard moved the command toward
    /// coasting or braking, if it acted.
    pub guard_blend: Option<f64>,
    pub solve_time_us: f64,
    /// Lowest h among the rows, and whose.
    pub min_h: f64,
    pub min_h_name: String,
}

impl Decision {
    pub fn binding_names(&self) -> Vec<String> {
        self.binding.iter().map(|b| b.name.clone()).collect()
    }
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
}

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
struct Slot {
    barrier: Box<dyn Barrier>,
    enabled: bool,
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
}

/// Write a row's name into a reused buffer (no allocation once it has capacity).
fn write_row_name(out: &mut String, slots: &[Slot], r: &Row) {
    use std::fmt::Write;
    out.clear();
    out.push_str(slots[r.constraint].barrier.name());
    if let Some(p) = r.peer {
        let _ = write!(out, "({p})");
    }
}

fn row_name(slots: &[Slot], r: &Row) -> String {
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
                let hardness = s.barrier.hardness();
                if hardness == Hardness::Soft {
                    rank += 1;
                }
                ConstraintConfig {
                    name: s.barrier.name(),
                    hardness,
                    enabled: s.enabled,
                    rank: (hardness == Hardness::Soft).then_some(rank),
                    params: s.barrier.params().to_vec(),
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
            },
        }
    }

    /// Constraint names in priority order.
    pub fn constraint_names(&self) -> Vec<&'static str> {
        self.slots.iter().map(|s| s.barrier.name()).collect()
    }

    fn slot_mut(&mut self, name: &str) -> Result<&mut Slot, RtaError> {
        self.slots
            .iter_mut()
            .find(|s| s.barrier.name() == name)
            .ok_or_else(|| RtaError::UnknownConstraint(name.to_string()))
    }

    /// Turn a constraint on or off. Hard constraints stay on.
    pub fn set_enabled(&mut self, name: &str, enabled: bool) -> Result<(), RtaError> {
        let slot = self.slot_mut(name)?;
        if !enabled && slot.barrier.hardness() == Hardness::Hard {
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
    pub fn params(&self, name: &str) -> Result<&[Param], RtaError> {
        self.slots
            .iter()
            .find(|s| s.barrier.name() == name)
            .map(|s| s.barrier.params())
            .ok_or_else(|| RtaError::UnknownConstraint(name.to_string()))
    }

    /// Reorder the soft constraints (first = rank 1, relaxed last). Hard ones keep their place ahead.
    pub fn set_priority(&mut self, order: &[String]) -> Result<(), RtaError> {
        let soft: Vec<String> = self
            .slots
            .iter()
            .filter(|s| s.barrier.hardness() == Hardness::Soft)
            .map(|s| s.barrier.name().to_string())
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
            .partition(|s| s.barrier.hardness() == Hardness::Hard);
        for name in order {
            if let Some(i) = rest.iter().position(|s| s.barrier.name() == name) {
                hard.push(rest.remove(i));
            }
        }
        self.slots = hard;
        Ok(())
    }

    /// Help cards: name, hardness, text, parameters.
    pub fn help(&self) -> Vec<(&'static str, Hardness, &'static str, &[Param])> {
        self.slots
            .iter()
            .map(|s| {
                (
                    s.barrier.name(),
                    s.barrier.hardness(),
                    s.barrier.help(),
                    s.barrier.params(),
                )
            })
            .collect()
    }

    /// Rows at `s` of the enabled constraints on `channel`, into `out`.
    fn build(&self, s: &RtaState, channel: Channel, out: &mut Vec<Row>) {
        out.clear();
        for (i, slot) in self.slots.iter().enumerate() {
            if slot.enabled && slot.barrier.channel() == channel {
                slot.barrier.rows(i, s, &self.model, out);
            }
        }
    }

    /// Thrust-channel rows at `s`; `rows()` reads them.
    fn build_rows(&mut self, s: &RtaState) {
        let mut rows = std::mem::take(&mut self.rows);
        self.build(s, Channel::Thrust, &mut rows);
        self.rows = rows;
    }

    /// Fill `self.pred` with the model's state one step after `s` under
    /// the thrust `u` held for `dt`: own motion by the exact CWH transition,
    /// each sensed peer by free drift, the sun turned by −n·dt, the clock
    /// and the Δv spent advanced. Attitude and the thermal/power state are
    /// kept (no thrust-channel barrier reads them).
    fn predict(&mut self, s: &RtaState, u: &Vector3<f64>) {
        let m = self.model;
        let zero = Vector3::zeros();
        let p = &mut self.pred;
        (p.r_hill_m, p.v_hill_mps) = self.cwh.step_rv(&s.r_hill_m, &s.v_hill_mps, u);
        p.peers.clear();
        p.peers.extend(s.peers.iter().map(|q| {
            let (r_hill_m, v_hill_mps) = self.cwh.step_rv(&q.r_hill_m, &q.v_hill_mps, &zero);
            crate::Peer {
                r_hill_m,
                v_hill_mps,
                ..q.clone()
            }
        }));
        p.sun_hill = self.sun_turn * s.sun_hill;
        // Per-axis Δv bookkeeping Σ‖u‖₁·dt/m (reference §2).
        p.delta_v_used_mps = s.delta_v_used_mps + u.abs().sum() * m.dt_s / m.mass_kg;
        p.t_s = s.t_s + m.dt_s;
        p.q_body_to_hill = s.q_body_to_hill;
        p.w_body_radps = s.w_body_radps;
        p.h_wheel_nms = s.h_wheel_nms;
        p.temperature_k = s.temperature_k;
        p.battery_j = s.battery_j;
        p.battery_capacity_j = s.battery_capacity_j;
    }

    /// The first guarded row whose barrier is negative one step after `s`
    /// under `u`, if any; with `only`, among that constraint's rows alone.
    fn breach(&mut self, s: &RtaState, u: &Vector3<f64>, only: Option<usize>) -> Option<usize> {
        self.predict(s, u);
        let mut pred_rows = std::mem::take(&mut self.pred_rows);
        match only {
            None => self.build(&self.pred, Channel::Thrust, &mut pred_rows),
            Some(c) => {
                pred_rows.clear();
                self.slots[c]
                    .barrier
                    .rows(c, &self.pred, &self.model, &mut pred_rows);
            }
        }
        let found = self.guarded.iter().copied().find(|&i| {
            let r = &self.rows[i];
            if only.is_some_and(|c| c != r.constraint) {
                return false;
            }
            let same = |q: &&Row| q.constraint == r.constraint && q.peer == r.peer;
            // Rows come in slot order, so the same index usually matches.
            let at_next = pred_rows
                .get(i)
                .filter(same)
                .or_else(|| pred_rows.iter().find(same));
            at_next.is_some_and(|q| q.h < 0.0)
        });
        self.pred_rows = pred_rows;
        found
    }

    /// The sampled-data guard. The barrier rows are continuous-time
    /// conditions at the sample, but the thrust is held for `dt` (zero-order
    /// hold). For a barrier on a norm, such as the speed limit, thrust across
    /// the velocity raises ‖v‖ by about ‖a⊥‖²dt²/(2‖v‖) within the step, which
    /// the linear row cannot see (≈ 14 mm/s at 0.5 m/s and full thrust). So:
    /// predict the state one step ahead with the exact CWH transition; if a row
    /// that held at the sample (h ≥ 0) and that the QP did not relax would be
    /// negative there, blend `u` toward coasting (zero thrust), or toward the
    /// braking backup if coasting breaks a row too, by the least fraction
    /// (bisection) that keeps every such row non-negative. Returns the new
    /// command, the fraction, the breached row and whether braking was the
    /// target; `None` if nothing breaks, or if neither target mends it (the
    /// QP's answer then stands).
    fn sampled_data_guard(
        &mut self,
        s: &RtaState,
        u: &Vector3<f64>,
        slack: &[f64],
    ) -> Option<(Vector3<f64>, f64, usize, bool)> {
        self.guarded.clear();
        for (i, r) in self.rows.iter().enumerate() {
            let relaxed = slack.get(6 + i).is_some_and(|x| *x > 1e-9);
            if r.h >= 0.0 && !relaxed && r.lg != Vector3::zeros() {
                self.guarded.push(i);
            }
        }
        if self.guarded.is_empty() {
            return None;
        }
        let row = self.breach(s, u, None)?;
        // Coasting first (it costs nothing), braking if coasting breaks a row too.
        let target = [Vector3::zeros(), braking(s, &self.model)]
            .into_iter()
            .enumerate()
            .find(|(_, t)| self.breach(s, t, None).is_none());
        let Some((k, target)) = target else {
            tracing::debug!(
                row = %row_name(&self.slots, &self.rows[row]),
                "sampled-data guard: neither coasting nor braking keeps the row; the QP's command stands"
            );
            return None;
        };
        // Bisect on the breached constraint's rows alone (breach at lo, none
        // at hi), then check every guarded row at the answer; if another one
        // breaks there, fly the target itself, which keeps them all.
        let c = self.rows[row].constraint;
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..GUARD_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if self.breach(s, &(u + (target - u) * mid), Some(c)).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        if hi < 1.0 && self.breach(s, &(u + (target - u) * hi), None).is_some() {
            hi = 1.0;
        }
        Some((u + (target - u) * hi, hi, row, k == 1))
    }

    /// Does the set constrain torque at all?
    pub fn has_torque_constraints(&self) -> bool {
        self.slots
            .iter()
            .any(|s| s.barrier.channel() == Channel::Torque)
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
                    self.slots[r.constraint].barrier.hardness(),
                )
            })
            .collect()
    }

    /// Filter one torque command (attitude constraints 10, 11, 14 as barrier
    /// rows; 12 and 13 as switching constraints with attitude backups).
    pub fn filter_torque(&mut self, s: &RtaState, tau_des: &Vector3<f64>) -> &Decision {
        let t0 = Instant::now();
        let m = self.model;
        let tau_des_ok = if tau_des.iter().all(|x| x.is_finite()) {
            *tau_des
        } else {
            Vector3::zeros()
        };
        if self.switched.len() != self.slots.len() {
            self.switched = vec![false; self.slots.len()];
        }
        // Switching constraints first: the highest-priority one that trips flies its backup.
        let mut target = tau_des_ok;
        let mut fallback = None;
        for (i, slot) in self.slots.iter().enumerate() {
            if !slot.enabled || slot.barrier.channel() != Channel::Torque {
                self.switched[i] = false;
                continue;
            }
            let sw = slot.barrier.switch(s, &m, self.switched[i]);
            self.switched[i] = sw.is_some();
            if let (Some(b), None) = (sw, &fallback) {
                target = attitude_backup_torque(b, s, &m);
                fallback = Some(format!(
                    "{}: predicted violation; flying the {:?} backup",
                    slot.barrier.name(),
                    b
                ));
            }
        }
        let mut rows = std::mem::take(&mut self.torque_rows);
        self.build(s, Channel::Torque, &mut rows);
        // Torque box, per axis: a wheel at its speed limit cannot push further
        // (body torque +τ spins the wheel by −τ).
        let mut half = std::mem::take(&mut self.torque_half);
        half.clear();
        let wheel_speed = s.h_wheel_nms / m.wheel_inertia_kgm2;
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            let hi = if wheel_speed[k] <= -m.wheel_speed_max_radps {
                0.0
            } else {
                m.torque_max_nm
            };
            let lo = if wheel_speed[k] >= m.wheel_speed_max_radps {
                0.0
            } else {
                -m.torque_max_nm
            };
            half.push(HalfSpace {
                g: -e,
                b: -hi,
                slack_weight: None,
            });
            half.push(HalfSpace {
                g: e,
                b: lo,
                slack_weight: None,
            });
        }
        let mut soft_rank = 0u32;
        let mut last = usize::MAX;
        for r in rows.iter_mut() {
            if !(r.lg.iter().all(|x| x.is_finite()) && r.lf.is_finite() && r.alpha.is_finite()) {
                r.lg = Vector3::zeros();
                r.lf = 0.0;
                r.alpha = 0.0;
            }
            if r.constraint != last {
                soft_rank += 1;
                last = r.constraint;
            }
            // Torque rows are all soft, ranked like the thrust rows.
            let w = TOP_SLACK_WEIGHT / SLACK_WEIGHT_RATIO.powi(soft_rank as i32 - 1);
            half.push(HalfSpace {
                g: r.lg,
                b: -r.lf - r.alpha,
                slack_weight: Some(w),
            });
        }
        let mut slack = std::mem::take(&mut self.torque_slack_buf);
        let (mut tau, path) = match self.qp.solve(&target, &half, &mut slack) {
            Solved::Pass(u) => (u, SolverPath::Pass),
            Solved::Exact(u) => (u, SolverPath::Exact),
            Solved::Slack(u) => (u, SolverPath::Slack),
            Solved::Failed(e) => {
                fallback = Some(format!("rate damping: {e}"));
                (rate_damping(s, &m), SolverPath::Backup)
            }
        };
        if !tau.iter().all(|x| x.is_finite()) {
            tau = rate_damping(s, &m);
            fallback = Some("rate damping: non-finite filter output".to_string());
        }
        tau = tau.map(|x| x.clamp(-m.torque_max_nm, m.torque_max_nm));
        let d = &mut self.torque_decision;
        d.u_des = tau_des_ok.into();
        d.u_act = tau.into();
        d.deviation_n = (tau - tau_des_ok).norm();
        // 1 % of the torque limit counts as an intervention.
        d.intervened = d.deviation_n > 0.01 * m.torque_max_nm || fallback.is_some();
        d.path = Some(path);
        d.fallback = fallback;
        d.slack_used = slack.iter().sum();
        d.binding.clear();
        d.min_h = f64::INFINITY;
        d.min_h_name.clear();
        let mut min_row = None;
        for (i, r) in rows.iter().enumerate() {
            let hs = &half[6 + i];
            let tol = 1e-9 * (1.0 + hs.b.abs());
            if r.phi < d.min_h {
                d.min_h = r.phi;
                min_row = Some(i);
            }
            let active = (hs.g.dot(&tau) - hs.b + slack[6 + i]).abs() <= tol.max(1e-9)
                || hs.g.dot(&tau_des_ok) < hs.b - tol;
            if d.intervened && active && hs.g.norm() > 0.0 {
                d.binding.push(RowReport {
                    name: row_name(&self.slots, r),
                    h: r.h,
                    slack: slack[6 + i],
                });
            }
        }
        if let Some(i) = min_row {
            write_row_name(&mut d.min_h_name, &self.slots, &rows[i]);
        }
        for (i, sw) in self.switched.iter().enumerate() {
            if *sw {
                d.binding.push(RowReport {
                    name: self.slots[i].barrier.name().to_string(),
                    h: 0.0,
                    slack: 0.0,
                });
            }
        }
        d.solve_time_us = t0.elapsed().as_secs_f64() * 1e6;
        self.torque_rows = rows;
        self.torque_half = half;
        self.torque_slack_buf = slack;
        &self.torque_decision
    }

    /// Filter one command.
    pub fn filter(&mut self, s: &RtaState, u_des: &Vector3<f64>) -> &Decision {
        let t0 = Instant::now();
        let m = self.model;
        self.build_rows(s);
        let u_des_ok = if u_des.iter().all(|x| x.is_finite()) {
            *u_des
        } else {
            Vector3::zeros()
        };
        // Thrust box (6 rows), then one row per barrier.
        self.half.clear();
        box_rows(m.u_max_n, &mut self.half);
        let mut soft_rank = 0u32;
        let mut last_constraint = usize::MAX;
        // A row with a non-finite coefficient would poison the QP: replace it
        // with its most conservative reading (no thrust helps, demand nothing
        // more than zero) and say so.
        for r in self.rows.iter_mut() {
            if !(r.lg.iter().all(|x| x.is_finite())
                && r.lf.is_finite()
                && r.alpha.is_finite()
                && r.h.is_finite())
            {
                tracing::warn!(
                    constraint = self.slots[r.constraint].barrier.name(),
                    "non-finite barrier row; ignored this step"
                );
                r.lg = Vector3::zeros();
                r.lf = 0.0;
                r.alpha = 0.0;
                r.h = if r.h.is_finite() { r.h } else { 0.0 };
                r.phi = if r.phi.is_finite() { r.phi } else { 0.0 };
            }
        }
        for r in &self.rows {
            let hard = self.slots[r.constraint].barrier.hardness() == Hardness::Hard;
            if !hard && r.constraint != last_constraint {
                soft_rank += 1;
                last_constraint = r.constraint;
            }
            let w =
                (!hard).then(|| TOP_SLACK_WEIGHT / SLACK_WEIGHT_RATIO.powi(soft_rank as i32 - 1));
            self.half.push(HalfSpace {
                g: r.lg,
                b: -r.lf - r.alpha,
                slack_weight: w,
            });
        }
        // Switching fuel limit: once latched, the natural-motion backup is the
        // command — still filtered below, so collisions stay impossible.
        let mut latched_now = false;
        if self.fuel_enabled && !self.fuel_latched {
            let after = s.delta_v_used_mps + u_des_ok.abs().sum() / m.mass_kg * m.dt_s;
            if after + nmt_entry_cost(s, &m) > self.fuel_budget_mps {
                self.fuel_latched = true;
                latched_now = true;
            }
        }
        let target = if self.fuel_latched {
            nmt_entry(s, &m)
        } else {
            u_des_ok
        };
        let mut slack = std::mem::take(&mut self.slack_buf);
        let (mut u, mut path, mut fallback) = match self.qp.solve(&target, &self.half, &mut slack) {
            Solved::Pass(u) => (u, SolverPath::Pass, None),
            Solved::Exact(u) => (u, SolverPath::Exact, None),
            Solved::Slack(u) => (u, SolverPath::Slack, None),
            Solved::Failed(e) => {
                // The hard barriers cannot all hold (e.g. squeezed between
                // neighbours): fly the thrust that violates them least, with
                // slack even on the hard rows at a weight far above any soft
                // one; only if that fails too, brake.
                let mut all = self.half[..6].to_vec();
                all.extend(self.half[6..].iter().map(|h| HalfSpace {
                    slack_weight: Some(h.slack_weight.unwrap_or(HARD_FALLBACK_WEIGHT)),
                    ..*h
                }));
                match self.qp.solve(&target, &all, &mut slack) {
                    Solved::Pass(u) | Solved::Exact(u) | Solved::Slack(u) => (
                        u,
                        SolverPath::Backup,
                        Some(format!(
                            "least-violation: hard barriers cannot all hold ({e})"
                        )),
                    ),
                    Solved::Failed(e2) => (
                        braking(s, &m),
                        SolverPath::Backup,
                        Some(format!("braking: {e}; {e2}")),
                    ),
                }
            }
        };
        // Never pass an unbounded command, whatever produced it.
        if !u.iter().all(|x| x.is_finite()) {
            u = braking(s, &m);
            path = SolverPath::Backup;
            fallback = Some("braking: non-finite filter output".to_string());
        }
        u = u.map(|x| x.clamp(-m.u_max_n, m.u_max_n));
        let guard = if path == SolverPath::Backup || !self.guard_on {
            None
        } else {
            self.sampled_data_guard(s, &u, &slack)
        };
        if let Some((u_guarded, ..)) = guard {
            u = u_guarded;
        }
        if self.fuel_latched && fallback.is_none() {
            // The natural-motion backup flies, still filtered: `path` keeps the solver used.
            fallback = Some(format!(
                "fuel_limit: predicted Δv exceeds the {:.1} m/s budget{}; parking on a natural-motion trajectory",
                self.fuel_budget_mps,
                if latched_now { " (latched now)" } else { "" }
            ));
        }
        if let Some((_, lambda, i, brake)) = guard {
            let why = format!(
                "{}: sampled-data guard: the thrust held for {} s would cross the barrier before the next sample; blended {:.1} % toward {}",
                row_name(&self.slots, &self.rows[i]),
                m.dt_s,
                100.0 * lambda,
                if brake { "braking" } else { "coasting" }
            );
            fallback = Some(match fallback {
                Some(f) => format!("{f}; {why}"),
                None => why,
            });
        }
        let d = &mut self.decision;
        d.u_des = u_des_ok.into();
        d.u_act = u.into();
        d.deviation_n = (u - u_des_ok).norm();
        d.intervened = d.deviation_n > INTERVENTION_EPS_N || fallback.is_some();
        d.path = Some(path);
        d.fallback = fallback;
        d.guard_blend = guard.map(|g| g.1);
        d.slack_used = slack.iter().sum();
        d.binding.clear();
        d.min_h = f64::INFINITY;
        d.min_h_name.clear();
        let mut min_row = None;
        for (i, r) in self.rows.iter().enumerate() {
            let hs = &self.half[6 + i];
            let tol = 1e-6 * (1.0 + hs.b.abs());
            let margin_act = hs.g.dot(&u) - hs.b + slack[6 + i];
            let violated_by_des = hs.g.dot(&u_des_ok) < hs.b - tol;
            if r.h < d.min_h {
                d.min_h = r.h;
                min_row = Some(i);
            }
            if d.intervened && (margin_act.abs() <= tol.max(1e-6) || violated_by_des) {
                d.binding.push(RowReport {
                    name: row_name(&self.slots, r),
                    h: r.h,
                    slack: slack[6 + i],
                });
            }
        }
        if let Some(i) = min_row {
            write_row_name(&mut d.min_h_name, &self.slots, &self.rows[i]);
        }
        if let Some((_, _, i, _)) = guard {
            let name = row_name(&self.slots, &self.rows[i]);
            if !d.binding.iter().any(|b| b.name == name) {
                d.binding.push(RowReport {
                    name,
                    h: self.rows[i].h,
                    slack: 0.0,
                });
            }
        }
        // The thrust box (actuator limits) outranks every barrier: it is
        // binding when the command sits on it, or when it is what made a
        // relaxation necessary (every barrier row could hold without it).
        let box_forced =
            path == SolverPath::Slack && crate::qp::project(&target, &self.half[6..]).is_some();
        if d.intervened
            && path != SolverPath::Backup
            && (u.amax() >= m.u_max_n * (1.0 - 1e-6) || box_forced)
        {
            d.binding.push(RowReport {
                name: "thrust_limit".to_string(),
                h: 0.0,
                slack: 0.0,
            });
        }
        d.solve_time_us = t0.elapsed().as_secs_f64() * 1e6;
        self.slack_buf = slack;
        &self.decision
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::{model, state};

    #[test]
    fn safe_commands_pass_through_untouched() {
        let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
        let s = state([60.0, 0.0, 0.0], [0.0, -0.1233, 0.0]);
        let d = rta.filter(&s, &Vector3::new(0.01, 0.0, 0.0));
        assert!(!d.intervened);
        assert_eq!(d.path, Some(SolverPath::Pass));
        assert_eq!(d.u_act, [0.01, 0.0, 0.0]);
    }

    #[test]
    fn thrust_at_the_chief_is_cut_and_explained() {
        let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
        // 15 m out, closing at 0.6 m/s, commanding full thrust inward.
        let s = state([15.0, 0.0, 0.0], [-0.6, 0.0, 0.0]);
        let d = rta.filter(&s, &Vector3::new(-1.0, 0.0, 0.0)).clone();
        assert!(d.intervened);
        assert!(d.u_act[0] > -1.0 + 1e-3, "{:?}", d.u_act);
        assert!(
            d.binding.iter().any(|b| b.name == "chief_collision"
                || b.name == "passively_safe"
                || b.name == "speed_limit"),
            "{:?}",
            d.binding
        );
        assert!(d.solve_time_us > 0.0);
    }

    /// h of `name` at `s`.
    fn h_of(rta: &mut Rta, s: &RtaState, name: &str) -> f64 {
        rta.evaluate(s)
            .into_iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, h, _)| h)
            .unwrap()
    }

    fn fly(s: &RtaState, u: &[f64; 3]) -> RtaState {
        let m = model();
        let (r, v) = CwhStep::new(m.n, m.dt_s, m.mass_kg).step_rv(
            &s.r_hill_m,
            &s.v_hill_mps,
            &Vector3::from(*u),
        );
        state(r.into(), v.into())
    }

    #[test]
    fn sampled_data_guard_keeps_the_speed_limit_under_thrust_across_the_velocity() {
        let m = model();
        let mut rta = Rta::new("docking", m, 1e9).unwrap();
        // 100 m out on +y, closing at 0.1 mm/s under the speed limit's barrier.
        let mut s = state([0.0, 100.0, 0.0], [0.0, 0.0, 0.0]);
        // h = A − √(‖v‖² + 1e-5) (smoothed norm), so A = h(v = 0) + √1e-5.
        let a = h_of(&mut rta, &s, "speed_limit") + 1e-5f64.sqrt();
        let speed = ((a - 1e-4).powi(2) - 1e-5).sqrt();
        s.v_hill_mps = Vector3::new(0.0, -speed, 0.0);
        assert!((h_of(&mut rta, &s, "speed_limit") - 1e-4).abs() < 1e-9);
        // Full thrust across the velocity: the continuous-time row has no
        // objection (∇ᵥh·u = 0), but held for 1 s it raises the speed by
        // ≈ (u/m·dt)²/(2‖v‖) ≈ 8.8 mm/s.
        let u_des = Vector3::new(1.0, 0.0, 0.0);
        let unguarded = h_of(&mut rta, &fly(&s, &[1.0, 0.0, 0.0]), "speed_limit");
        assert!(unguarded < -5e-3, "{unguarded}");
        let d = rta.filter(&s, &u_des).clone();
        let why = d.fallback.clone().unwrap_or_default();
        assert!(
            // Coasting would not do: closing at 0.4 m/s, the limit itself
            // shrinks by v1·‖v‖·dt ≈ 0.8 mm/s per step, more than h.
            why.contains("speed_limit: sampled-data guard") && why.contains("toward braking"),
            "{why}"
        );
        assert!(d.intervened);
        assert!(d.binding_names().contains(&"speed_limit".to_string()));
        let after = h_of(&mut rta, &fly(&s, &d.u_act), "speed_limit");
        assert!(after >= 0.0, "h after the guarded step: {after}");
        // The least blend: it keeps most of the command and lands on the boundary.
        assert!(d.u_act[0] > 0.3, "{:?}", d.u_act);
        assert!(after < 1e-3, "{after}");
        // Moving across the line of sight instead, the limit does not shrink:
        // coasting keeps it, and the guard blends toward coasting.
        let s2 = state([0.0, 100.0, 0.0], [speed, 0.0, 0.0]);
        let d = rta.filter(&s2, &Vector3::new(0.0, 0.0, 1.0)).clone();
        let why = d.fallback.clone().unwrap_or_default();
        assert!(why.contains("toward coasting"), "{why}");
        assert!(h_of(&mut rta, &fly(&s2, &d.u_act), "speed_limit") >= 0.0);
        // Closed form: ‖v + a·dt‖ − ‖v‖ ≈ (a·dt)²/(2‖v‖) ≤ h allows
        // u ≤ m·√(2‖v‖h)/dt = 12·√(0.8·1e-4) ≈ 0.107 N across the velocity.
        let u_max_cross = m.mass_kg * (2.0 * speed * 1e-4).sqrt() / m.dt_s;
        assert!(
            (d.u_act[2] - u_max_cross).abs() < 0.01 * u_max_cross,
            "{:?} against {u_max_cross}",
            d.u_act
        );
        // The prediction is the model's: the sun turns as the reference's sun model does.
        let theta0 = 0.7;
        s.sun_hill = halo_physics::sun::sun_hill(theta0, m.n, 0.0);
        rta.predict(&s, &Vector3::zeros());
        let sun1 = halo_physics::sun::sun_hill(theta0, m.n, m.dt_s);
        assert!((rta.pred.sun_hill - sun1).norm() < 1e-15);
    }

    #[test]
    fn sampled_data_guard_leaves_commands_that_keep_every_barrier() {
        let mut rta = Rta::new("docking", model(), 1e9).unwrap();
        // Well under the limit: the same cross-track thrust passes untouched.
        let s = state([0.0, 100.0, 0.0], [0.0, -0.1, 0.0]);
        let d = rta.filter(&s, &Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(d.path, Some(SolverPath::Pass));
        assert!(d.fallback.is_none() && !d.intervened);
        assert_eq!(d.u_act, [1.0, 0.0, 0.0]);
    }

    #[test]
    fn infeasible_qp_falls_back_never_passes_the_command() {
        let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
        // Inside the collision sphere at high closing speed: no thrust satisfies the hard barrier.
        let s = state([10.5, 0.0, 0.0], [-3.0, 0.0, 0.0]);
        let d = rta.filter(&s, &Vector3::new(-1.0, 0.0, 0.0)).clone();
        assert_eq!(d.path, Some(SolverPath::Backup));
        assert!(
            d.fallback
                .as_deref()
                .unwrap_or("")
                .starts_with("least-violation"),
            "{:?}",
            d.fallback
        );
        assert!(
            (d.u_act[0] - 1.0).abs() < 1e-6,
            "the backup pushes outward at full thrust: {:?}",
            d.u_act
        );
        // The braking backup itself also pushes outward.
        assert_eq!(braking(&s, &model())[0], 1.0);
    }

    #[test]
    fn fuel_limit_latches_the_parking_orbit() {
        let mut rta = Rta::new("multi", model(), 20.0).unwrap();
        let mut s = state([60.0, 0.0, 0.0], [0.0, 0.05, 0.0]);
        s.delta_v_used_mps = 19.99;
        let d = rta.filter(&s, &Vector3::new(0.5, 0.5, 0.0)).clone();
        assert!(d
            .fallback
            .as_deref()
            .unwrap_or("")
            .starts_with("fuel_limit"));
        assert!(rta.fuel_latched());
        s.delta_v_used_mps = 0.0;
        let d = rta.filter(&s, &Vector3::zeros()).clone();
        assert!(d.fallback.is_some(), "the latch holds");
    }

    #[test]
    fn directability_validates_and_keeps_old_values() {
        let mut rta = Rta::new("multi", model(), 20.0).unwrap();
        assert!(matches!(
            rta.set_enabled("chief_collision", false),
            Err(RtaError::HardCannotBeDisabled(_))
        ));
        rta.set_enabled("sun_keep_out", false).unwrap();
        let e = rta
            .set_param("speed_limit", "v0_mps", -4.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("v0_mps") && e.contains("keeping 0.2"), "{e}");
        rta.set_param("speed_limit", "v0_mps", 0.3).unwrap();
        assert_eq!(
            rta.params("speed_limit")
                .unwrap()
                .iter()
                .find(|p| p.name == "v0_mps")
                .unwrap()
                .value,
            0.3
        );
        assert!(rta.set_param("nope", "x", 1.0).is_err());
        let mut order: Vec<String> = [
            "sun_keep_out",
            "speed_limit",
            "passively_safe",
            "passively_safe_peer",
            "keep_in_zone",
            "velocity_x",
            "velocity_y",
            "velocity_z",
            "angular_velocity",
            "attitude_sun_exclusion",
            "temperature",
            "battery",
            "comm_pointing",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        rta.set_priority(&order).unwrap();
        assert_eq!(rta.constraint_names()[2], "sun_keep_out");
        order.pop();
        assert!(rta.set_priority(&order).is_err());
        assert!(Rta::new("bogus", model(), 20.0).is_err());
    }

    #[test]
    fn inspection_1v1_is_the_reference_set() {
        let rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
        let mut names = rta.constraint_names();
        names.sort();
        assert_eq!(
            names,
            [
                "chief_collision",
                "keep_in_zone",
                "passively_safe",
                "speed_limit",
                "sun_keep_out",
                "velocity_x",
                "velocity_y",
                "velocity_z"
            ]
        );
        let a = rta.params("chief_collision").unwrap()[4].value;
        assert!((a - 0.07812).abs() < 1e-5);
    }
}

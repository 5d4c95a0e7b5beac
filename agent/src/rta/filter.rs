//! The RTA filter: ASIF on the barrier rows, switching fuel limit, backup
//! fallback, and the decision record.

use crate::rta::backup::{
    attitude_backup_torque, braking, nmt_entry, nmt_entry_cost, rate_damping,
};
use crate::rta::constraint::{Barrier, Channel, Hardness, Model, Param, ParamError, Row, RtaState};
use crate::rta::qp::{box_rows, HalfSpace, Qp, Solved};
use crate::rta::sets;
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
    pub fn config(&self) -> serde_json::Value {
        let mut rank = 0;
        let constraints: Vec<serde_json::Value> = self
            .slots
            .iter()
            .map(|s| {
                let hard = s.barrier.hardness() == Hardness::Hard;
                if !hard {
                    rank += 1;
                }
                serde_json::json!({
                    "name": s.barrier.name(),
                    "hard": hard,
                    "enabled": s.enabled,
                    "rank": (!hard).then_some(rank),
                    "params": s.barrier.params().iter().map(|p| serde_json::json!({
                        "name": p.name, "unit": p.unit, "value": p.value,
                        "default": p.default, "min": p.min, "max": p.max,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        serde_json::json!({
            "set": self.set,
            "constraints": constraints,
            "fuel_limit": {
                "enabled": self.fuel_enabled,
                "budget_mps": self.fuel_budget_mps,
                "latched": self.fuel_latched,
            },
        })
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
        if self.fuel_latched && fallback.is_none() {
            // The natural-motion backup flies, still filtered: `path` keeps the solver used.
            fallback = Some(format!(
                "fuel_limit: predicted Δv exceeds the {:.1} m/s budget{}; parking on a natural-motion trajectory",
                self.fuel_budget_mps,
                if latched_now { " (latched now)" } else { "" }
            ));
        }
        let d = &mut self.decision;
        d.u_des = u_des_ok.into();
        d.u_act = u.into();
        d.deviation_n = (u - u_des_ok).norm();
        d.intervened = d.deviation_n > INTERVENTION_EPS_N || fallback.is_some();
        d.path = Some(path);
        d.fallback = fallback;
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
        // The thrust box (actuator limits) outranks every barrier: it is
        // binding when the command sits on it, or when it is what made a
        // relaxation necessary (every barrier row could hold without it).
        let box_forced = path == SolverPath::Slack
            && crate::rta::qp::project(&target, &self.half[6..]).is_some();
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
    use crate::rta::constraint::test_support::{model, state};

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

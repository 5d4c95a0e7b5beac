//! One step of the thrust channel: the barrier rows and the thrust box,
//! the fuel limit's switching to the natural-motion backup, the fallbacks
//! when the hard barriers cannot all hold, and the sampled-data guard.

use super::channel::{self, ChannelSpec};
use super::{row_name, Decision, RowReport, Rta, SolverPath};
use super::{HARD_FALLBACK_WEIGHT, INTERVENTION_EPS_N};
use crate::backup::{
    braking, coast_clearance_m, correction, parking_cost, parking_target, ParkAmong,
};
use crate::qp::{box_rows, HalfSpace, Solved};
use crate::state::RtaState;
use halo_physics::cwh::state6;
use nalgebra::Vector3;
use std::time::Instant;

/// RK4 step of the on-board chief propagation, s (error per orbit ≈ 10⁻⁸
/// of the orbit radius: a few cm of the chief, nothing of the relative motion).
const CHIEF_STEP_S: f64 = 10.0;

/// The thrust channel's scale: 0.01 N counts as intervening (the
/// reference's epsilon), 1e-6 N as active.
const THRUST: ChannelSpec = ChannelSpec {
    intervene_eps: INTERVENTION_EPS_N,
    active_tol: 1e-6,
};

impl Rta {
    /// On the J2 truth, the parking check's coast table from the truth's
    /// transition matrices at `t_s` ([`halo_physics::orbit::hill_stm_samples`]):
    /// CWH departs from a J2 coast by up to 8.9 % of the orbit's size in
    /// one orbit (a 1.4 km parking orbit verified 17 m clear on CWH passed
    /// 0.2 m from the chief, Monte Carlo episode 1162); these leave the
    /// two-body nonlinearity, 0.1 % there. The chief's orbit is the
    /// scenario's, propagated on board (it never thrusts). On the other
    /// truths the CWH table stays.
    fn truth_coast_table(&mut self, t_s: f64) {
        use halo_physics::orbit::{advance, circular_chief, hill_stm_samples};
        let m = &self.model;
        if m.truth != crate::state::Truth::TwoBodyJ2 || !t_s.is_finite() {
            return;
        }
        let (t0, c0) = match self.chief_eci {
            Some((t0, c)) if t0 <= t_s => (t0, c),
            _ => (0.0, circular_chief(m.n, m.chief_inclination_rad)),
        };
        let chief = advance(&c0, t_s - t0, CHIEF_STEP_S, true);
        self.chief_eci = Some((t_s, chief));
        let period = std::f64::consts::TAU / m.n;
        let phi = hill_stm_samples(&chief, true, period, self.drift.samples(), 4);
        self.drift = crate::backup::DriftTable::from_transitions(m.n, &phi);
    }

    /// Filter one command. With a thrust latency of L ticks
    /// (`Model::thrust_latency_ticks`) the command acts from L ticks on:
    /// it is filtered at the state predicted over the L commands already
    /// in flight (exact CWH transition, own commands known; neighbours
    /// coasting), which is where it will start to act.
    // Delay compensation by prediction (Smith 1957; for control barrier functions, Molnar, Kiss, Ames & Orosz, "Safety-critical control with input delay in dynamic environment", IEEE TCST 2023).
    pub fn filter(&mut self, s: &RtaState, u_des: &Vector3<f64>) -> &Decision {
        let latency = self.model.thrust_latency_ticks as usize;
        if latency == 0 {
            self.filter_at(s, u_des);
        } else {
            let mut p = std::mem::take(&mut self.delayed);
            p.clone_from(s);
            for u in self.in_flight.iter() {
                (p.r_hill_m, p.v_hill_mps) = self.cwh.step_rv(&p.r_hill_m, &p.v_hill_mps, u);
                for q in p.peers.iter_mut() {
                    (q.r_hill_m, q.v_hill_mps) =
                        self.cwh
                            .step_rv(&q.r_hill_m, &q.v_hill_mps, &Vector3::zeros());
                }
                p.sun_hill = self.sun_turn * p.sun_hill;
                p.t_s += self.model.dt_s;
            }
            self.filter_at(&p, u_des);
            self.delayed = p;
            self.in_flight.push_back(Vector3::from(self.decision.u_act));
            while self.in_flight.len() > latency {
                self.in_flight.pop_front();
            }
        }
        &self.decision
    }

    /// Latched past the handover, the barrier rows are built here rather
    /// than from `s` as it is: the rows about the cooperating neighbours
    /// (which now count this deputy as non-cooperative and take the whole
    /// condition, assuming it coasts) are built as they see them,
    /// non-cooperative, and keep only this deputy's thrust term:
    /// L_g h·u ≥ −α(h). The drift (and its model mismatch) is theirs.
    // Summed with the neighbour's ḣ_coast + L_g h·u_n ≥ −α(h), the pair keeps ḣ ≥ −2α(h): a class-K bound, so h ≥ 0 stays invariant (Ames et al., "Control barrier functions: theory and applications", ECC 2019, §II).
    fn hand_over_rows(&mut self, s: &RtaState) {
        let mut handed = std::mem::take(&mut self.handed);
        handed.clone_from(s);
        for p in handed.peers.iter_mut() {
            p.cooperative = false;
        }
        self.build_rows(&handed);
        channel::sanitize(&mut self.rows, &self.slots);
        for r in self.rows.iter_mut() {
            if r.peer
                .is_some_and(|id| s.peers.iter().any(|p| p.id == id && p.cooperative))
            {
                r.lf = 0.0;
            }
        }
        self.handed = handed;
    }

    fn filter_at(&mut self, s: &RtaState, u_des: &Vector3<f64>) -> &Decision {
        let t0 = Instant::now();
        let m = self.model;
        let u_des_ok = if u_des.iter().all(|x| x.is_finite()) {
            *u_des
        } else {
            Vector3::zeros()
        };
        // Thrust box (6 rows), then one row per barrier.
        self.half.clear();
        let (lo, hi) = m.thrust_bounds();
        box_rows(&lo, &hi, &mut self.half);
        // Switching fuel limit: latch while the rest of the budget still pays
        // for entering the parking orbit plus a reserve for corrections on it
        // (both widened by the estimate's uncertainty); once latched, the
        // parking backup is the command — still filtered below, so
        // collisions stay impossible.
        let mut latched_now = false;
        // Spent so far: the sensed Δv, or what this filter has commanded if
        // more (a command delayed on its way to the thrusters is not yet
        // in the sensed figure but will be spent).
        let spent = s.delta_v_used_mps.max(self.dv_commanded_mps);
        // 3σ per axis on a ‖·‖₁ over three axes.
        let v_noise = 9.0 * s.sigma_v_mps;
        let clearance = self.park_clearance_m + 3.0 * s.sigma_r_m;
        if self.fuel_enabled && !self.fuel_latched {
            // Whatever this step's filtered command is, it lies in the thrust box.
            let after = spent + 3.0 * m.u_max_n / m.mass_kg * m.dt_s;
            let reserve = self.fuel_reserve_mps + v_noise;
            if after + parking_cost(s, &m, clearance) + reserve > self.fuel_budget_mps {
                self.fuel_latched = true;
                latched_now = true;
            }
        }
        // Latched, the budget outranks the soft constraints: only the hard
        // rows (and the box) filter the parking backup.
        // Parking on what fuel is left, this deputy hands the shared
        // deputy–deputy condition over to its cooperating neighbours (they
        // count a latched deputy as non-cooperative and take the whole
        // condition, assuming it coasts) once they have had time to hear of
        // the latch: the rest of the budget keeps its parking orbit. Its own
        // thrust still must not close on them faster than their assumption
        // allows (`hand_over_rows`).
        if self.fuel_latched {
            self.latched_steps = self.latched_steps.saturating_add(1);
        }
        // The barrier rows, built once the latch and the handover are known
        // (nothing above reads them).
        let hand_over = self.latched_steps > self.latch_handover_steps;
        if hand_over && s.peers.iter().any(|p| p.cooperative) {
            self.hand_over_rows(s);
        } else {
            self.build_rows(s);
            channel::sanitize(&mut self.rows, &self.slots);
        }
        let target = if self.fuel_latched {
            // Clear of the neighbours' coasting motion too (they may be parked).
            let sigma_peer = s.peers.iter().map(|p| p.sigma_r_m).fold(0.0, f64::max);
            let peer_clear = m.limits.deputy_collision_m
                + super::PARK_MARGIN_M
                + 3.0 * s.sigma_r_m.hypot(sigma_peer);
            // Coasting on a verified parking orbit: re-verify it every
            // PARK_RECHECK_STEPS steps only (the hard rows still filter every
            // step in between).
            // A manoeuvre onto a chosen orbit is flown to its end (the
            // orbit carried along by the CWH transition), not re-planned
            // each tick: two near-equal orbits on either side would
            // otherwise be chased in turn at full thrust.
            // (For PARK_RECHECK_STEPS steps at most: a manoeuvre the hard
            // rows keep from its end is re-planned.)
            let committed = self
                .park_target
                .take()
                .filter(|(_, k)| *k < super::PARK_RECHECK_STEPS);
            let mut coasting = false;
            let v_t = if let Some((x_t, _)) = committed {
                Some(
                    self.cwh
                        .step(&x_t, &Vector3::zeros())
                        .fixed_rows::<3>(3)
                        .into_owned(),
                )
            } else if self.park_coast_steps > 0 {
                self.park_coast_steps -= 1;
                coasting = true;
                None
            } else {
                // No noise term in the deadband: the coast check itself
                // (the motion as it is, drift and all) keeps a parked
                // deputy from chasing noise.
                self.truth_coast_table(s.t_s);
                parking_target(
                    s,
                    &m,
                    clearance,
                    Some(ParkAmong {
                        table: &self.drift,
                        peer_clear_m: peer_clear,
                    }),
                    self.fuel_budget_mps - spent,
                )
            };
            let thrust = v_t
                .and_then(|v_t| correction(s, &m, &v_t, self.park_deadband_mps).map(|u| (v_t, u)));
            match thrust {
                Some((v_t, u)) => {
                    let k = committed.map_or(0, |(_, k)| k + 1);
                    self.park_target = Some((state6(&s.r_hill_m, &v_t), k));
                    u
                }
                None => {
                    // Checked (or arrived): coast until the next check.
                    if !coasting {
                        self.park_coast_steps = super::PARK_RECHECK_STEPS - 1;
                    }
                    Vector3::zeros()
                }
            }
        } else {
            u_des_ok
        };
        self.waived.clear();
        // The parking backup's motion (after this step's thrust) verified
        // to coast clear of the chief (CWH, from the estimate) by the
        // collision distance plus the margin over the next orbit, and
        // outside the crash radius over the next PARKED_KEEP_OUT_HORIZON_S:
        // the chief's collision row, whose braking margin a deputy latched
        // close in may already be inside, would only bend it off that orbit.
        // (Once the crash radius is nearer than that, the row acts again.)
        let parked_clear = self.fuel_latched && {
            let v_after = s.v_hill_mps + target * (m.dt_s / m.mass_kg);
            let (orbit, soon) = coast_clearance_m(
                &self.drift_fine,
                &s.r_hill_m,
                &v_after,
                super::PARKED_KEEP_OUT_HORIZON_S,
            );
            orbit >= m.limits.chief_collision_m + super::PARK_MARGIN_M
                && soon >= m.limits.keep_out_m
        };
        self.waived.extend(self.rows.iter().map(|r| {
            parked_clear
                && self.slots[r.constraint].barrier.spec().name
                    == crate::constraints::chief_collision::NAME
        }));
        channel::push_rows(
            &self.rows,
            &self.slots,
            &mut self.half,
            self.fuel_latched,
            &self.waived,
        );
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
        u = m.clamp_thrust(&u);
        let guard = if path == SolverPath::Backup || !self.guard_on {
            None
        } else {
            self.sampled_data_guard(s, &u, &slack)
        };
        if let Some((u_guarded, ..)) = guard {
            u = u_guarded;
        }
        // The budget is propellant: never command more Δv than is left
        // (Δv = ‖u‖₁/m·dt, reference §2). Out of fuel, the parking orbit
        // chosen at the latch is what keeps the deputy safe.
        let mut exhausted = false;
        if self.fuel_enabled {
            let left = (self.fuel_budget_mps - spent).max(0.0);
            let cost = u.abs().sum() / m.mass_kg * m.dt_s;
            if cost > left {
                u *= if cost > 0.0 { left / cost } else { 0.0 };
                exhausted = true;
            }
        }
        self.dv_commanded_mps = spent + u.abs().sum() / m.mass_kg * m.dt_s;
        if exhausted {
            let why = format!(
                "fuel_limit: {:.3} m/s of the {:.1} m/s budget left; thrust scaled to it",
                (self.fuel_budget_mps - spent).max(0.0),
                self.fuel_budget_mps
            );
            fallback = Some(match fallback {
                Some(f) => format!("{f}; {why}"),
                None => why,
            });
        } else if self.fuel_latched && fallback.is_none() {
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
        channel::begin(d, THRUST, &u_des_ok, &u, path, fallback, &slack);
        d.guard_blend = guard.map(|g| g.1);
        channel::record_rows(
            d,
            THRUST,
            &self.rows,
            &self.half,
            &slack,
            &u,
            &u_des_ok,
            &self.slots,
        );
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

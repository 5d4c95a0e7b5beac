//! The thrust channel's sampled-data guard: the barrier rows are
//! continuous-time conditions at the sample, but the thrust is held for the
//! whole step; a one-step prediction with the exact CWH transition catches
//! a row that would be crossed before the next sample.

use super::{row_name, Rta, GUARD_BISECTIONS};
use crate::backup::braking;
use crate::barrier::{Channel, Hardness, Row};
use crate::state::{Peer, RtaState};
use nalgebra::Vector3;

impl Rta {
    /// Fill `self.pred` with the model's state one step after `s` under
    /// the thrust `u` held for `dt`: own motion by the exact CWH transition,
    /// each sensed peer by free drift, the sun turned by −n·dt, the clock
    /// and the Δv spent advanced. Attitude and the thermal/power state are
    /// kept (no thrust-channel barrier reads them).
    pub(super) fn predict(&mut self, s: &RtaState, u: &Vector3<f64>) {
        let m = self.model;
        let zero = Vector3::zeros();
        let p = &mut self.pred;
        (p.r_hill_m, p.v_hill_mps) = self.cwh.step_rv(&s.r_hill_m, &s.v_hill_mps, u);
        p.peers.clear();
        p.peers.extend(s.peers.iter().map(|q| {
            let (r_hill_m, v_hill_mps) = self.cwh.step_rv(&q.r_hill_m, &q.v_hill_mps, &zero);
            Peer {
                r_hill_m,
                v_hill_mps,
                ..q.clone()
            }
        }));
        p.sun_hill = self.sun_turn * s.sun_hill;
        // Per-axis Δv bookkeeping Σ‖u‖₁·dt/m (reference §2).
        p.delta_v_used_mps = s.delta_v_used_mps + u.abs().sum() * m.dt_s / m.mass_kg;
        p.t_s = s.t_s + m.dt_s;
        (p.sigma_r_m, p.sigma_v_mps) = (s.sigma_r_m, s.sigma_v_mps);
        p.q_body_to_hill = s.q_body_to_hill;
        p.w_body_radps = s.w_body_radps;
        p.h_wheel_nms = s.h_wheel_nms;
        p.temperature_k = s.temperature_k;
        p.battery_j = s.battery_j;
        p.battery_capacity_j = s.battery_capacity_j;
    }

    /// The first guarded row whose barrier is negative one step after `s`
    /// under `u`, if any; with `only`, among that constraint's rows alone.
    pub(super) fn breach(
        &mut self,
        s: &RtaState,
        u: &Vector3<f64>,
        only: Option<usize>,
    ) -> Option<usize> {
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
    pub(super) fn sampled_data_guard(
        &mut self,
        s: &RtaState,
        u: &Vector3<f64>,
        slack: &[f64],
    ) -> Option<(Vector3<f64>, f64, usize, bool)> {
        self.guarded.clear();
        for (i, r) in self.rows.iter().enumerate() {
            let relaxed = slack.get(6 + i).is_some_and(|x| *x > 1e-9);
            // Latched, soft rows are not held (the budget outranks them).
            let waived = (self.fuel_latched
                && self.slots[r.constraint].barrier.spec().hardness == Hardness::Soft)
                || self.waived.get(i).copied().unwrap_or(false);
            if r.h >= 0.0 && !relaxed && !waived && r.lg != Vector3::zeros() {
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
}

//! One step of the torque channel: the switching attitude constraints
//! (temperature, battery) with their backups, the barrier rows, and the
//! torque box of wheels that may be saturated.

use super::channel::{self, ChannelSpec};
use super::{Decision, RowReport, Rta, SolverPath};
use crate::backup::{attitude_backup_torque, rate_damping};
use crate::barrier::Channel;
use crate::qp::{HalfSpace, Solved};
use crate::state::RtaState;
use nalgebra::Vector3;
use std::time::Instant;

impl Rta {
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
            if !slot.enabled || slot.barrier.spec().channel != Channel::Torque {
                self.switched[i] = false;
                continue;
            }
            let sw = slot.barrier.switch(s, &m, self.switched[i]);
            self.switched[i] = sw.is_some();
            if let (Some(b), None) = (sw, &fallback) {
                target = attitude_backup_torque(b, s, &m);
                fallback = Some(format!(
                    "{}: predicted violation; flying the {:?} backup",
                    slot.barrier.spec().name,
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
        channel::sanitize(&mut rows, &self.slots);
        // Torque rows are all soft, ranked like the thrust rows.
        channel::push_rows(&rows, &self.slots, &mut half, false, &[]);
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
        // 1 % of the torque limit counts as an intervention; 1e-6 of the
        // 1 mN·m scale as active.
        let spec = ChannelSpec {
            intervene_eps: 0.01 * m.torque_max_nm,
            active_tol: 1e-9,
        };
        let d = &mut self.torque_decision;
        channel::begin(d, spec, &tau_des_ok, &tau, path, fallback, &slack);
        channel::record_rows(
            d,
            spec,
            &rows,
            &half,
            &slack,
            &tau,
            &tau_des_ok,
            &self.slots,
        );
        for (i, sw) in self.switched.iter().enumerate() {
            if *sw {
                d.binding.push(RowReport {
                    name: self.slots[i].barrier.spec().name.to_string(),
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
}

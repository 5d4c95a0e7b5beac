//! What the thrusters and wheels do with a command: saturation, and the
//! scenario's thrust latency.

use super::{Actuation, World};
use halo_proto::DeputyId;
use nalgebra::Vector3;
use std::collections::BTreeMap;

impl World {
    /// Saturate a raw command: per-axis thrust clamp, torque the wheels can give.
    pub fn saturate(
        &self,
        id: DeputyId,
        thrust_hill_n: [f64; 3],
        torque_body_nm: [f64; 3],
    ) -> Actuation {
        let u_max = self.sc.deputy.thrust_max_n;
        let clamp = |v: f64, m: f64| if v.is_finite() { v.clamp(-m, m) } else { 0.0 };
        let thrust = Vector3::from_fn(|k, _| clamp(thrust_hill_n[k], u_max));
        let tau_raw = Vector3::from_fn(|k, _| clamp(torque_body_nm[k], f64::MAX));
        let torque = match self.deputies.get(&id) {
            Some(d) => d.wheels.achievable(&self.limits, &tau_raw),
            None => Vector3::zeros(),
        };
        Actuation {
            thrust_hill_n: thrust,
            torque_body_nm: torque,
        }
    }

    /// The thrust each deputy's thrusters produce this tick: the command of
    /// `deputy.thrust_latency_ticks` ticks ago (zero until the first one
    /// arrives); torque acts at once.
    pub(super) fn delay_thrust(
        &mut self,
        act: &BTreeMap<DeputyId, Actuation>,
    ) -> BTreeMap<DeputyId, Actuation> {
        let latency = self.sc.deputy.thrust_latency_ticks as usize;
        let mut out = act.clone();
        if latency == 0 {
            return out;
        }
        for d in self.deputies.values_mut() {
            let now = act.get(&d.id).copied().unwrap_or_default();
            d.thrust_in_flight.push_back(now.thrust_hill_n);
            let applied = if d.thrust_in_flight.len() > latency {
                d.thrust_in_flight.pop_front().unwrap_or_default()
            } else {
                Vector3::zeros()
            };
            out.insert(
                d.id,
                Actuation {
                    thrust_hill_n: applied,
                    ..now
                },
            );
        }
        out
    }
}

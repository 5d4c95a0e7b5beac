//! What each deputy's own sensors measure, with their noise.

use super::World;
use halo_physics::attitude::q_to_wire;
use halo_physics::cwh::State6;
use halo_physics::random::gauss3;
use halo_proto::sensors::{NeighborState, Sensors};
use halo_proto::DeputyId;
use nalgebra::UnitQuaternion;

impl World {
    /// The plant-bus sensor message for deputy `id` at the current tick.
    pub fn sensors(&mut self, id: DeputyId) -> Option<Sensors> {
        let sun = self.sun_hill();
        let q_chief_to_hill = self.q_chief_to_hill();
        let q_inertial_to_hill = self.q_hill_to_inertial.inverse();
        let se = self.sc.sensors.clone();
        let range = se.neighbor_range_m;
        let others: Vec<(DeputyId, State6)> = self
            .deputies
            .values()
            .filter(|o| o.id != id)
            .map(|o| (o.id, o.x_hill))
            .collect();
        let chief_w = self.chief.w_body_radps;
        let d = self.deputies.get_mut(&id)?;
        let rng = &mut d.noise;
        let r = d.x_hill.fixed_rows::<3>(0) + gauss3(rng, se.position_sigma_m);
        let v = d.x_hill.fixed_rows::<3>(3) + gauss3(rng, se.velocity_sigma_mps);
        let q_body_to_hill = q_inertial_to_hill * d.body.q_body_to_inertial;
        let q_meas =
            UnitQuaternion::from_scaled_axis(gauss3(rng, se.attitude_sigma_rad)) * q_body_to_hill;
        let w = d.body.w_body_radps + gauss3(rng, se.rate_sigma_radps);
        let sun_meas =
            (UnitQuaternion::from_scaled_axis(gauss3(rng, se.sun_sigma_rad)) * sun).normalize();
        let own = d.x_hill.fixed_rows::<3>(0).into_owned();
        let mut neighbors = Vec::new();
        for (oid, ox) in others {
            let orr = ox.fixed_rows::<3>(0).into_owned();
            if (orr - own).norm() <= range {
                let nr = orr + gauss3(rng, se.neighbor_position_sigma_m);
                let nv = ox.fixed_rows::<3>(3) + gauss3(rng, se.neighbor_velocity_sigma_mps);
                neighbors.push(NeighborState {
                    id: oid,
                    r_hill_m: [nr[0], nr[1], nr[2]],
                    v_hill_mps: [nv[0], nv[1], nv[2]],
                });
            }
        }
        let wheel = d.wheels.speed_radps(&self.limits);
        Some(Sensors {
            deputy: id,
            tick: self.tick,
            t_s: self.t_s,
            dt_s: self.dt,
            r_hill_m: [r[0], r[1], r[2]],
            v_hill_mps: [v[0], v[1], v[2]],
            q_body_to_hill: q_to_wire(&q_meas),
            w_body_radps: [w[0], w[1], w[2]],
            wheel_speed_radps: [wheel[0], wheel[1], wheel[2]],
            q_chief_to_hill: q_to_wire(&q_chief_to_hill),
            w_chief_body_radps: [chief_w[0], chief_w[1], chief_w[2]],
            sun_hill: [sun_meas[0], sun_meas[1], sun_meas[2]],
            new_points: d.new_points.clone(),
            neighbors,
            delta_v_used_mps: d.delta_v_mps,
            temperature_k: d.temperature_k,
            battery_j: d.battery_j,
            battery_capacity_j: self.sc.thermal_power.battery_capacity_j,
        })
    }
}

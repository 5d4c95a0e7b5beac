//! A sensor message checked and converted into typed vectors. Network data
//! is untrusted: non-finite numbers and impossible quaternions are errors.

use halo_physics::attitude::q_from_wire;
use halo_proto::sensors::Sensors;
use halo_proto::DeputyId;
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObservationError {
    #[error("sensor field `{0}` is not finite")]
    NonFinite(&'static str),
    #[error("sensor field `{0}` is not a unit quaternion")]
    BadQuaternion(&'static str),
    #[error("sensor field `sun_hill` is not a unit vector")]
    BadSun,
    #[error("sensor field `dt_s` = {0} is not a positive step")]
    BadStep(f64),
}

#[derive(Debug, Clone)]
pub struct Neighbor {
    pub id: DeputyId,
    pub r_hill_m: Vector3<f64>,
    pub v_hill_mps: Vector3<f64>,
}

#[derive(Debug, Clone)]
pub struct Observation {
    pub tick: u64,
    pub t_s: f64,
    pub dt_s: f64,
    pub r_hill_m: Vector3<f64>,
    pub v_hill_mps: Vector3<f64>,
    pub q_body_to_hill: UnitQuaternion<f64>,
    pub w_body_radps: Vector3<f64>,
    pub wheel_speed_radps: Vector3<f64>,
    pub q_chief_to_hill: UnitQuaternion<f64>,
    pub w_chief_body_radps: Vector3<f64>,
    pub sun_hill: Vector3<f64>,
    pub neighbors: Vec<Neighbor>,
    pub delta_v_used_mps: f64,
    pub temperature_k: f64,
    pub battery_j: f64,
    pub battery_capacity_j: f64,
    /// 1σ per axis of the own position and velocity (m, m/s): 0 for a raw
    /// measurement, the navigation filter's once it has estimated them.
    pub sigma_r_m: f64,
    pub sigma_v_mps: f64,
}

impl Observation {
    /// A velocity deadband widened by the estimate's uncertainty: a
    /// correction smaller than 3σ of the estimate's speed error (√3 σ per
    /// axis) is noise, not a command.
    pub fn deadband_mps(&self, base_mps: f64) -> f64 {
        base_mps + 3.0 * 3f64.sqrt() * self.sigma_v_mps
    }

    /// The observation carried one tick ahead per thrust command still in
    /// flight (`in_flight`, Hill axes, N, oldest first): the own state by
    /// the exact CWH transition with that thrust, the neighbours coasting,
    /// the sun turned at −n about ẑ, the clock advanced. With a thrust
    /// latency of L ticks that is where a thrust command sent now starts to
    /// act. The attitude is left as it is (torque has no latency).
    // Delay compensation by prediction (Smith 1957); the RTA filter predicts the same way.
    pub fn ahead<'a>(
        &self,
        cwh: &halo_physics::cwh::CwhStep,
        n: f64,
        in_flight: impl IntoIterator<Item = &'a Vector3<f64>>,
    ) -> Self {
        let mut o = self.clone();
        let sun_turn = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -n * self.dt_s);
        for u in in_flight {
            (o.r_hill_m, o.v_hill_mps) = cwh.step_rv(&o.r_hill_m, &o.v_hill_mps, u);
            for q in o.neighbors.iter_mut() {
                (q.r_hill_m, q.v_hill_mps) =
                    cwh.step_rv(&q.r_hill_m, &q.v_hill_mps, &Vector3::zeros());
            }
            o.sun_hill = sun_turn * o.sun_hill;
            o.tick += 1;
            o.t_s += self.dt_s;
        }
        o
    }
}

fn v3(name: &'static str, a: &[f64; 3]) -> Result<Vector3<f64>, ObservationError> {
    if a.iter().all(|x| x.is_finite()) {
        Ok(Vector3::new(a[0], a[1], a[2]))
    } else {
        Err(ObservationError::NonFinite(name))
    }
}

fn finite(name: &'static str, x: f64) -> Result<f64, ObservationError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ObservationError::NonFinite(name))
    }
}

impl TryFrom<&Sensors> for Observation {
    type Error = ObservationError;

    fn try_from(s: &Sensors) -> Result<Self, Self::Error> {
        let dt_s = finite("dt_s", s.dt_s)?;
        if dt_s <= 0.0 {
            return Err(ObservationError::BadStep(dt_s));
        }
        let sun = v3("sun_hill", &s.sun_hill)?;
        if (sun.norm() - 1.0).abs() > 1e-3 {
            return Err(ObservationError::BadSun);
        }
        let neighbors = s
            .neighbors
            .iter()
            .map(|n| {
                Ok(Neighbor {
                    id: n.id,
                    r_hill_m: v3("neighbors.r_hill_m", &n.r_hill_m)?,
                    v_hill_mps: v3("neighbors.v_hill_mps", &n.v_hill_mps)?,
                })
            })
            .collect::<Result<Vec<_>, ObservationError>>()?;
        Ok(Self {
            tick: s.tick,
            t_s: finite("t_s", s.t_s)?,
            dt_s,
            r_hill_m: v3("r_hill_m", &s.r_hill_m)?,
            v_hill_mps: v3("v_hill_mps", &s.v_hill_mps)?,
            q_body_to_hill: q_from_wire(&s.q_body_to_hill)
                .ok_or(ObservationError::BadQuaternion("q_body_to_hill"))?,
            w_body_radps: v3("w_body_radps", &s.w_body_radps)?,
            wheel_speed_radps: v3("wheel_speed_radps", &s.wheel_speed_radps)?,
            q_chief_to_hill: q_from_wire(&s.q_chief_to_hill)
                .ok_or(ObservationError::BadQuaternion("q_chief_to_hill"))?,
            w_chief_body_radps: v3("w_chief_body_radps", &s.w_chief_body_radps)?,
            sun_hill: sun.normalize(),
            neighbors,
            delta_v_used_mps: finite("delta_v_used_mps", s.delta_v_used_mps)?,
            temperature_k: finite("temperature_k", s.temperature_k)?,
            battery_j: finite("battery_j", s.battery_j)?,
            battery_capacity_j: finite("battery_capacity_j", s.battery_capacity_j)?.max(1.0),
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        })
    }
}

/// An observation at `tick` (1 s steps) at rest in attitude, sun along x̂,
/// no neighbours, exact (tests).
#[cfg(test)]
pub(crate) fn test_observation(tick: u64, r: Vector3<f64>, v: Vector3<f64>) -> Observation {
    Observation {
        tick,
        t_s: tick as f64,
        dt_s: 1.0,
        r_hill_m: r,
        v_hill_mps: v,
        q_body_to_hill: Default::default(),
        w_body_radps: Vector3::zeros(),
        wheel_speed_radps: Vector3::zeros(),
        q_chief_to_hill: Default::default(),
        w_chief_body_radps: Vector3::zeros(),
        sun_hill: Vector3::x(),
        neighbors: Vec::new(),
        delta_v_used_mps: 0.0,
        temperature_k: 290.0,
        battery_j: 1.0,
        battery_capacity_j: 1.0,
        sigma_r_m: 0.0,
        sigma_v_mps: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_physics::constants::MEAN_MOTION_RADPS;
    use halo_physics::cwh::CwhStep;

    #[test]
    fn ahead_is_the_cwh_flight_over_the_commands_in_flight() {
        let n = MEAN_MOTION_RADPS;
        let cwh = CwhStep::new(n, 1.0, 12.0);
        let mut o = test_observation(
            7,
            Vector3::new(30.0, -40.0, 5.0),
            Vector3::new(0.01, 0.0, -0.02),
        );
        o.neighbors.push(Neighbor {
            id: DeputyId(2),
            r_hill_m: Vector3::new(-50.0, 0.0, 0.0),
            v_hill_mps: Vector3::new(0.0, 0.1, 0.0),
        });
        let u = [Vector3::new(0.5, 0.0, 0.0), Vector3::new(0.0, -1.0, 0.2)];
        let a = o.ahead(&cwh, n, &u);
        // Step by step with the same transition.
        let (r1, v1) = cwh.step_rv(&o.r_hill_m, &o.v_hill_mps, &u[0]);
        let (r2, v2) = cwh.step_rv(&r1, &v1, &u[1]);
        assert_eq!((a.r_hill_m, a.v_hill_mps), (r2, v2));
        // A second of 0.5 N on 12 kg: ≈ 0.0417 m/s more along x̂ (CWH adds µm/s).
        assert!(((v1 - o.v_hill_mps).x - 0.5 / 12.0).abs() < 1e-4);
        let q = &o.neighbors[0];
        let (qr, qv) = cwh.step_rv(&q.r_hill_m, &q.v_hill_mps, &Vector3::zeros());
        let (qr, _) = cwh.step_rv(&qr, &qv, &Vector3::zeros());
        assert!((a.neighbors[0].r_hill_m - qr).norm() < 1e-12);
        assert_eq!((a.tick, a.t_s), (9, 9.0));
        // The sun turns at −n: after 2 s it is 2n rad clockwise about ẑ.
        assert!((a.sun_hill.y + (2.0 * n).sin()).abs() < 1e-12);
        assert_eq!(a.q_body_to_hill, o.q_body_to_hill);
        // Nothing in flight: the observation itself.
        let same = o.ahead(&cwh, n, &[]);
        assert_eq!((same.r_hill_m, same.tick), (o.r_hill_m, o.tick));
    }
}

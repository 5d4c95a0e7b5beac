//! Camera pointing: keep the boresight (body +x) on the chief, within the
//! body-rate and torque limits, with the attitude pointing law the RTA's
//! backups fly too ([`halo_rta::attitude::PointingLaw`]).

use crate::observation::Observation;
pub use halo_rta::attitude::PointingLaw as Pointing;
use nalgebra::Vector3;

/// The pointing law applied to a deputy's own observation.
pub trait PointFromObservation {
    /// Body torque that points body +x (the camera) at the chief.
    fn torque(&self, obs: &Observation) -> Vector3<f64>;
    /// Body torque that turns body axis `axis_body` onto the unit Hill
    /// direction `target_hill`, which itself turns at `target_rate_hill`.
    fn point_axis(
        &self,
        obs: &Observation,
        axis_body: &Vector3<f64>,
        target_hill: &Vector3<f64>,
        target_rate_hill: &Vector3<f64>,
    ) -> Vector3<f64>;
}

impl PointFromObservation for Pointing {
    fn torque(&self, obs: &Observation) -> Vector3<f64> {
        let r = obs.r_hill_m;
        let rn = r.norm();
        if rn < 1e-6 {
            return Vector3::zeros();
        }
        // Line-of-sight rate of r̂ in Hill's frame: (r × v)/‖r‖².
        let w_los = r.cross(&obs.v_hill_mps) / (rn * rn);
        self.point_axis(obs, &Vector3::x(), &(-r / rn), &w_los)
    }

    fn point_axis(
        &self,
        obs: &Observation,
        axis_body: &Vector3<f64>,
        target_hill: &Vector3<f64>,
        target_rate_hill: &Vector3<f64>,
    ) -> Vector3<f64> {
        let h_w = obs.wheel_speed_radps * self.wheel_inertia_kgm2;
        self.point(
            &obs.q_body_to_hill,
            &obs.w_body_radps,
            &h_w,
            axis_body,
            target_hill,
            target_rate_hill,
        )
    }
}

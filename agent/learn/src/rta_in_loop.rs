//! The RTA inside a training environment's step: the same filter the
//! flight software flies, on the environment's own state.

use halo_physics::constants::THRUST_MAX_N;
use halo_physics::cwh::State6;
use halo_rta::Rta;
use halo_rta::RtaState;
use nalgebra::Vector3;

/// The RTA in a training loop: filter `u_des` for the deputy at `x_hill`
/// (no thermal or power limits in play). Returns the thrust flown and,
/// when the filter intervened, ‖u_act − u_des‖/u_max (for the penalty).
pub fn filter_in_loop(
    rta: Option<&mut Rta>,
    x_hill: &State6,
    sun_hill: Vector3<f64>,
    delta_v_used_mps: f64,
    t_s: f64,
    u_des: Vector3<f64>,
) -> (Vector3<f64>, Option<f64>) {
    let Some(rta) = rta else {
        return (u_des, None);
    };
    let s = RtaState::of_state6(x_hill, sun_hill)
        .with_delta_v_used(delta_v_used_mps)
        .at_time(t_s)
        .with_thermal_power(290.0, 1.0, 1.0);
    let d = rta.filter(&s, &u_des);
    let deviation = d.intervened.then(|| d.deviation_n / THRUST_MAX_N);
    (Vector3::from(d.u_act), deviation)
}

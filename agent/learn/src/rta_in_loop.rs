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
    let s = RtaState {
        r_hill_m: x_hill.fixed_rows::<3>(0).into_owned(),
        v_hill_mps: x_hill.fixed_rows::<3>(3).into_owned(),
        sun_hill,
        delta_v_used_mps,
        t_s,
        temperature_k: 290.0,
        battery_j: 1.0,
        battery_capacity_j: 1.0,
        ..Default::default()
    };
    let d = rta.filter(&s, &u_des);
    let deviation = d.intervened.then(|| d.deviation_n / THRUST_MAX_N);
    (Vector3::from(d.u_act), deviation)
}

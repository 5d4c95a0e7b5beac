//! The chief's attitude modes (after Aurand, Lei, Phillips et al.,
//! hierarchical inspection of tumbling targets). Every mode is torque-free
//! rigid-body motion; they differ in initial conditions.

use crate::attitude::RigidBody;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TumbleMode {
    /// Fixed in Hill's frame: spins at n about the orbit normal.
    StaticHill,
    /// Fixed inertially: appears to rotate at −n about ẑ in Hill's frame.
    StaticInertial,
    /// Pure spin about the body z (major) axis, aligned with the orbit normal.
    Spin,
    /// Stable tumble: spin near the major axis, slightly off-axis (nutation).
    Stable,
    /// Chaotic tumble: spin near the intermediate axis (Dzhanibekov flips).
    Chaotic,
}

impl TumbleMode {
    /// Every mode, in declaration order.
    pub const ALL: [TumbleMode; 5] = [
        TumbleMode::StaticHill,
        TumbleMode::StaticInertial,
        TumbleMode::Spin,
        TumbleMode::Stable,
        TumbleMode::Chaotic,
    ];

    /// One line on the mode (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            TumbleMode::StaticHill => "Fixed in Hill's frame: spins at n about the orbit normal",
            TumbleMode::StaticInertial => {
                "Fixed inertially: appears to rotate at −n about ẑ in Hill's frame"
            }
            TumbleMode::Spin => {
                "Pure spin about the body z (major) axis, aligned with the orbit normal"
            }
            TumbleMode::Stable => {
                "Stable tumble: spin near the major axis, slightly off-axis (nutation)"
            }
            TumbleMode::Chaotic => {
                "Chaotic tumble: spin near the intermediate axis (Dzhanibekov flips)"
            }
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            TumbleMode::StaticHill => "static-hill",
            TumbleMode::StaticInertial => "static-inertial",
            TumbleMode::Spin => "spin",
            TumbleMode::Stable => "stable",
            TumbleMode::Chaotic => "chaotic",
        }
    }
}

/// Initial chief body for `mode`, with body axes aligned to Hill's frame at
/// t = 0. `q_hill_to_inertial` is the Hill frame's orientation at t = 0,
/// `w_hill_inertial` its inertial angular velocity (Hill axes), `rate` the
/// tumble rate for the spinning modes.
pub fn initial_body(
    mode: TumbleMode,
    inertia_kgm2: Vector3<f64>,
    q_hill_to_inertial: UnitQuaternion<f64>,
    w_hill_inertial: Vector3<f64>,
    rate_radps: f64,
) -> RigidBody {
    let w_body = match mode {
        // Body = Hill at t0, so the body rate equals the frame rate. The orbit
        // normal is the major axis, so this spin is an exact torque-free motion.
        TumbleMode::StaticHill => w_hill_inertial,
        TumbleMode::StaticInertial => Vector3::zeros(),
        TumbleMode::Spin => Vector3::new(0.0, 0.0, rate_radps),
        TumbleMode::Stable => Vector3::new(0.05, 0.05, 1.0).normalize() * rate_radps,
        TumbleMode::Chaotic => Vector3::new(0.02, 1.0, 0.02).normalize() * rate_radps,
    };
    RigidBody::new(q_hill_to_inertial, w_body, inertia_kgm2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::Wheels;
    use crate::constants::{CHIEF_INERTIA_KGM2, MEAN_MOTION_RADPS};

    #[test]
    fn static_hill_stays_fixed_in_the_rotating_frame() {
        let n = MEAN_MOTION_RADPS;
        let mut b = initial_body(
            TumbleMode::StaticHill,
            Vector3::from(CHIEF_INERTIA_KGM2),
            UnitQuaternion::identity(),
            Vector3::new(0.0, 0.0, n),
            0.0,
        );
        let mut w = Wheels::default();
        for _ in 0..6000 {
            b.step(&mut w, &Vector3::zeros(), 1.0);
        }
        // Hill frame after 6000 s is Rz(n t) from inertial.
        let q_hill_to_inertial = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), n * 6000.0);
        let q_body_to_hill = q_hill_to_inertial.inverse() * b.q_body_to_inertial;
        assert!(q_body_to_hill.angle() < 1e-9, "{}", q_body_to_hill.angle());
    }

    #[test]
    fn static_inertial_appears_to_rotate_at_minus_n() {
        let n = MEAN_MOTION_RADPS;
        let b = initial_body(
            TumbleMode::StaticInertial,
            Vector3::from(CHIEF_INERTIA_KGM2),
            UnitQuaternion::identity(),
            Vector3::new(0.0, 0.0, n),
            0.0,
        );
        let t = 1000.0;
        let q_hill_to_inertial = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), n * t);
        let q_body_to_hill = q_hill_to_inertial.inverse() * b.q_body_to_inertial;
        let expected = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -n * t);
        assert!(q_body_to_hill.angle_to(&expected) < 1e-12);
    }
}

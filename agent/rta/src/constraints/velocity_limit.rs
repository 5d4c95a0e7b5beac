//! Constraints 6–8, per-axis velocity limits: |v_k| ≤ v_lim for k = x, y, z.
//!
//! h = v_lim² − v_k², ∇ᵥh = −2v_k·ê_k.

use crate::barrier::{row, Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

const HELP: &str =
    "Keeps the velocity component along this Hill axis within ±v_lim_mps, against aggressive manoeuvring. Soft.";

static SPECS: [Spec; 3] = [
    Spec {
        name: "velocity_x",
        hardness: Hardness::Soft,
        channel: Channel::Thrust,
        help: HELP,
    },
    Spec {
        name: "velocity_y",
        hardness: Hardness::Soft,
        channel: Channel::Thrust,
        help: HELP,
    },
    Spec {
        name: "velocity_z",
        hardness: Hardness::Soft,
        channel: Channel::Thrust,
        help: HELP,
    },
];

param_set! {
    /// Parameters of [`VelocityLimit`].
    pub struct VelocityLimitParams { @gains
        v_lim_mps: "m/s" in [0.01, 100.0] => "largest speed along this Hill axis",
    }
}

/// The limit on one Hill axis (0 = x, 1 = y, 2 = z).
#[derive(Debug, Clone, Copy)]
pub struct VelocityLimit {
    axis: usize,
}

impl VelocityLimit {
    pub fn new(axis: usize) -> Constraint<Self> {
        Constraint::new(
            Self { axis: axis.min(2) },
            VelocityLimitParams {
                c1: 0.1,
                c3: 0.01,
                bias: -1e-3,
                v_lim_mps: 1.0,
            },
        )
    }
}

impl Kernel for VelocityLimit {
    type Params = VelocityLimitParams;
    fn spec(&self) -> &'static Spec {
        &SPECS[self.axis]
    }
    fn rows(
        &self,
        p: &VelocityLimitParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let lim = p.v_lim_mps;
        let vk = s.v_hill_mps[self.axis];
        let mut dv = Vector3::zeros();
        dv[self.axis] = -2.0 * vk;
        let h = lim * lim - vk * vk;
        out.push(row(
            index,
            (h, h),
            (&Vector3::zeros(), &dv),
            s,
            m,
            p.gains(),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::*;

    #[test]
    fn h_at_known_states_and_gradient() {
        let m = model();
        for axis in 0..3 {
            let c = VelocityLimit::new(axis);
            let mut v = [0.0; 3];
            v[axis] = 0.5;
            let h = h_at(&c, &state([50.0, 20.0, 10.0], v), &m).unwrap();
            assert!((h - (1.0 - 0.25 - 1e-3)).abs() < 1e-12);
            check_gradient(&c, &state([50.0, 20.0, 10.0], [0.3, -0.7, 0.2]), &m, 1e-5);
        }
    }
}

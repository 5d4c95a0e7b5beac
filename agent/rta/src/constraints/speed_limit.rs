//! Constraint 3, dynamic speed limit: slow down near the chief.
//!
//! h = v0 + v1·‖p‖_δ − ‖v‖_δ with ‖x‖_δ = √(Σx² + 1e-5) (smooth at 0).
//! ∇ₚh = v1·p/‖p‖_δ, ∇ᵥh = −v/‖v‖_δ.

use crate::barrier::{row, Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};

const SMOOTH: f64 = 1e-5;

static SPEC: Spec = Spec {
    name: "speed_limit",
    hardness: Hardness::Soft,
    channel: Channel::Thrust,
    help: "Limits the deputy's speed to v0_mps + v1_per_s × distance from the chief, so it slows down as it gets close and a \
         fault near the chief is slow. Soft.",
};

param_set! {
    /// Parameters of [`SpeedLimit`].
    pub struct SpeedLimitParams { @gains
        v0_mps: "m/s" in [0.0, 10.0] => "speed allowed at the chief",
        v1_per_s: "1/s" in [0.0, 1.0] => "extra speed allowed per metre of distance (reference: 2n)",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct SpeedLimit;

impl SpeedLimit {
    pub fn new(n: f64) -> Constraint<Self> {
        Constraint::new(
            Self,
            SpeedLimitParams {
                c1: 0.05,
                c3: 0.005,
                bias: -1e-3,
                v0_mps: halo_physics::constants::SPEED_LIMIT_V0_MPS,
                v1_per_s: halo_physics::constants::SPEED_LIMIT_V1_PER_N * n,
            },
        )
    }
}

impl Kernel for SpeedLimit {
    type Params = SpeedLimitParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        p: &SpeedLimitParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let (v0, v1) = (p.v0_mps, p.v1_per_s);
        let (r, v) = (&s.r_hill_m, &s.v_hill_mps);
        let pn = (r.norm_squared() + SMOOTH).sqrt();
        let vn = (v.norm_squared() + SMOOTH).sqrt();
        let h = v0 + v1 * pn - vn;
        out.push(row(
            index,
            (h, h),
            (&(r * (v1 / pn)), &(-v / vn)),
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
        let c = SpeedLimit::new(m.n);
        let h = h_at(&c, &state([100.0, 0.0, 0.0], [0.0; 3]), &m).unwrap();
        let expected = 0.2 + 2.0 * m.n * (1e4f64 + 1e-5).sqrt() - (1e-5f64).sqrt() - 1e-3;
        assert!((h - expected).abs() < 1e-12);
        check_gradient(&c, &state([100.0, -40.0, 10.0], [0.3, -0.2, 0.1]), &m, 1e-5);
    }
}

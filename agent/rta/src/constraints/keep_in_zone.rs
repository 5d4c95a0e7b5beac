//! Constraint 4, keep-in zone: stay within r_max of the chief with braking distance.
//!
//! h = √(2·a_max·(r_max − ‖p‖)) − p̂·v
//! ∇ₚh = −a_max/√(2a_max|r_max−‖p‖|)·p̂ − (v − (p̂·v)p̂)/‖p‖,  ∇ᵥh = −p̂.

use super::{signed_sqrt, unit};
use crate::barrier::{row, Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};

static SPEC: Spec = Spec {
    name: "keep_in_zone",
    hardness: Hardness::Soft,
    channel: Channel::Thrust,
    help: "Keeps the deputy within r_max_m of the chief: the outward speed must stay below what braking at a_max_mps2 can \
         cancel before the boundary. Soft: relaxed (with slack) only if a higher-priority constraint requires it.",
};

param_set! {
    /// Parameters of [`KeepInZone`].
    pub struct KeepInParams { @gains
        r_max_m: "m" in [20.0, 1e5] => "maximum distance from the chief",
        a_max_mps2: "m/s²" in [1e-4, 1.0] => "braking acceleration assumed available",
        smoothing_s: "s" in [0.0, 10.0] => "sample time the braking root is smoothed for at the boundary, so that a deputy held there does not chatter (0: the raw root, as the reference filter)",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct KeepInZone;

impl KeepInZone {
    /// The reference constraint (the raw braking root).
    pub fn new(a_max: f64) -> Constraint<Self> {
        Self::smoothed(a_max, 0.0)
    }

    /// The braking root smoothed for the sample time `dt_s` (`signed_sqrt`).
    pub fn smoothed(a_max: f64, dt_s: f64) -> Constraint<Self> {
        Constraint::new(
            Self,
            KeepInParams {
                c1: 0.01,
                c3: 0.001,
                bias: -1e-3,
                r_max_m: 1000.0,
                a_max_mps2: a_max,
                smoothing_s: dt_s.clamp(0.0, 10.0),
            },
        )
    }
}

impl Kernel for KeepInZone {
    type Params = KeepInParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(&self, prm: &KeepInParams, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let r_max = prm.r_max_m;
        let (p, v) = (&s.r_hill_m, &s.v_hill_mps);
        let (ph, r) = unit(p);
        // Braking an outward speed accelerates along −p̂: what is left there.
        let a = m.braking_accel(prm.a_max_mps2, &(-ph));
        let (root, droot) = signed_sqrt(2.0 * a, r_max - r, prm.smoothing_s);
        let pv = ph.dot(v);
        let h = root - pv;
        let dh_dp = -ph * droot - (v - ph * pv) / r;
        out.push(row(
            index,
            (h, r_max - r),
            (&dh_dp, &(-ph)),
            s,
            m,
            prm.gains(),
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
        let c = KeepInZone::new(0.07812);
        let h = h_at(&c, &state([0.0, 900.0, 0.0], [0.0; 3]), &m).unwrap();
        assert!((h - ((2.0f64 * 0.07812 * 100.0).sqrt() - 1e-3)).abs() < 1e-12);
        assert!(h_at(&c, &state([0.0, 1100.0, 0.0], [0.0; 3]), &m).unwrap() < 0.0);
        check_gradient(
            &c,
            &state([300.0, -500.0, 100.0], [0.3, 0.2, -0.1]),
            &m,
            1e-5,
        );
        check_gradient(&c, &state([990.0, 10.0, 0.0], [0.1, 0.0, 0.0]), &m, 1e-5);
    }
}

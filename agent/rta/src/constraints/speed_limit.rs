//! Constraint 3, dynamic speed limit: slow down near the chief.
//!
//! h = v0 + v1·‖p‖_δ − ‖v‖_δ with ‖x‖_δ = √(Σx² + 1e-5) (smooth at 0).
//! ∇ₚh = v1·p/‖p‖_δ, ∇ᵥh = −v/‖v‖_δ.

use crate::constraint::{gains, row, Barrier, Hardness, Model, Param, Row, RtaState};

const SMOOTH: f64 = 1e-5;

#[derive(Debug, Clone)]
pub struct SpeedLimit {
    params: [Param; 5],
}

impl SpeedLimit {
    pub fn new(n: f64) -> Self {
        let [c1, c3, bias] = gains(0.05, 0.005, -1e-3);
        Self {
            params: [
                c1,
                c3,
                bias,
                Param::new(
                    "v0_mps",
                    "m/s",
                    0.2,
                    0.0,
                    10.0,
                    "speed allowed at the chief",
                ),
                Param::new(
                    "v1_per_s",
                    "1/s",
                    2.0 * n,
                    0.0,
                    1.0,
                    "extra speed allowed per metre of distance (reference: 2n)",
                ),
            ],
        }
    }
}

impl Barrier for SpeedLimit {
    fn name(&self) -> &'static str {
        "speed_limit"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn help(&self) -> &'static str {
        "Limits the deputy's speed to v0_mps + v1_per_s × distance from the chief, so it slows down as it gets close and a \
         fault near the chief is slow. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (v0, v1) = (self.params[3].value, self.params[4].value);
        let (p, v) = (&s.r_hill_m, &s.v_hill_mps);
        let pn = (p.norm_squared() + SMOOTH).sqrt();
        let vn = (v.norm_squared() + SMOOTH).sqrt();
        let h = v0 + v1 * pn - vn;
        out.push(row(
            index,
            (h, h),
            (&(p * (v1 / pn)), &(-v / vn)),
            s,
            m,
            &self.params,
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::*;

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

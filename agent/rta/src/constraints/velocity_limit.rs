//! Constraints 6–8, per-axis velocity limits: |v_k| ≤ v_lim for k = x, y, z.
//!
//! h = v_lim² − v_k², ∇ᵥh = −2v_k·ê_k.

use crate::constraint::{gains, row, Barrier, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct VelocityLimit {
    axis: usize,
    params: [Param; 4],
}

impl VelocityLimit {
    pub fn new(axis: usize) -> Self {
        let [c1, c3, bias] = gains(0.1, 0.01, -1e-3);
        Self {
            axis: axis.min(2),
            params: [
                c1,
                c3,
                bias,
                Param::new(
                    "v_lim_mps",
                    "m/s",
                    1.0,
                    0.01,
                    100.0,
                    "largest speed along this Hill axis",
                ),
            ],
        }
    }
}

impl Barrier for VelocityLimit {
    fn name(&self) -> &'static str {
        ["velocity_x", "velocity_y", "velocity_z"][self.axis]
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn help(&self) -> &'static str {
        "Keeps the velocity component along this Hill axis within ±v_lim_mps, against aggressive manoeuvring. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let lim = self.params[3].value;
        let vk = s.v_hill_mps[self.axis];
        let mut dv = Vector3::zeros();
        dv[self.axis] = -2.0 * vk;
        out.push(row(
            index,
            (lim * lim - vk * vk, lim * lim - vk * vk),
            (&Vector3::zeros(), &dv),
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

//! Constraint 1, chief collision (safe separation): keep ‖p‖ ≥ r with
//! enough braking distance. Hard: never relaxed.
//!
//! h = √(2·a_max·(‖p‖ − r)) + p̂·v   (inside r: −√(2·a_max·(r − ‖p‖)) + p̂·v)
//! ∇ₚh = a_max/√(2a_max|‖p‖−r|)·p̂ + (v − (p̂·v)p̂)/‖p‖,  ∇ᵥh = p̂.

use super::{collision_params, signed_sqrt, unit};
use crate::constraint::{row, Barrier, Hardness, Model, Param, Row, RtaState};

#[derive(Debug, Clone)]
pub struct ChiefCollision {
    params: [Param; 6],
}

impl ChiefCollision {
    /// With a safety margin added to the radius the barrier keeps.
    pub fn with_margin(a_max: f64, margin_m: f64) -> Self {
        Self {
            params: collision_params(
                a_max,
                margin_m,
                "centre-to-centre collision distance (chief radius + deputy radius)",
                "braking acceleration assumed available",
            ),
        }
    }

    pub fn new(a_max: f64) -> Self {
        Self::with_margin(a_max, 0.0)
    }
}

impl Barrier for ChiefCollision {
    fn name(&self) -> &'static str {
        "chief_collision"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Hard
    }
    fn help(&self) -> &'static str {
        "Keeps the deputy outside radius_m of the chief's centre. The barrier is the speed toward the chief the deputy \
         could still cancel by braking at a_max_mps2 before reaching radius_m; the filter removes just enough of the \
         commanded thrust to keep it non-negative. Hard: never relaxed, cannot be disabled."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (radius, a, margin) = (
            self.params[3].value,
            self.params[4].value,
            self.params[5].value,
        );
        let (p, v) = (&s.r_hill_m, &s.v_hill_mps);
        let (ph, r) = unit(p);
        let (root, droot) = signed_sqrt(2.0 * a, r - radius - margin);
        let pv = ph.dot(v);
        let h = root + pv;
        let dh_dp = ph * droot + (v - ph * pv) / r;
        out.push(row(
            index,
            (h, r - radius),
            (&dh_dp, &ph),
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
    fn h_at_known_states() {
        let m = model();
        let c = ChiefCollision::new(0.07812);
        // At rest 60 m out: √(2·0.07812·50).
        let h = h_at(&c, &state([60.0, 0.0, 0.0], [0.0; 3]), &m).unwrap();
        assert!((h - (2.0f64 * 0.07812 * 50.0).sqrt()).abs() < 1e-12);
        // Closing at exactly the braking speed: h = 0.
        let vb = (2.0f64 * 0.07812 * 50.0).sqrt();
        assert!(
            h_at(&c, &state([0.0, 60.0, 0.0], [0.0, -vb, 0.0]), &m)
                .unwrap()
                .abs()
                < 1e-12
        );
        // Inside the sphere: negative.
        assert!(h_at(&c, &state([5.0, 0.0, 0.0], [0.0; 3]), &m).unwrap() < 0.0);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = model();
        let c = ChiefCollision::new(0.07812);
        for (p, v) in [
            ([60.0, 10.0, -5.0], [0.1, -0.3, 0.05]),
            ([12.0, -3.0, 4.0], [-0.2, 0.1, 0.0]),
            ([6.0, 1.0, 0.0], [0.0, 0.2, 0.0]),
        ] {
            check_gradient(&c, &state(p, v), &m, 1e-5);
        }
    }
}

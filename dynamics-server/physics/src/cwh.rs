//! Clohessy–Wiltshire–Hill relative translational dynamics in Hill's frame
//! (x radial, y along-track, z orbit normal), state `[x, y, z, ẋ, ẏ, ż]`.

use nalgebra::{Matrix6, SMatrix, Vector3, Vector6};

pub type State6 = Vector6<f64>;
pub type Gamma = SMatrix<f64, 6, 3>;

/// Continuous-time derivative with thrust `u_hill_n` on mass `mass_kg`.
// CWH equations, Clohessy & Wiltshire 1960: ẍ = 3n²x + 2nẏ + uₓ/m, ÿ = −2nẋ + u_y/m, z̈ = −n²z + u_z/m.
pub fn derivative(n: f64, mass_kg: f64, x: &State6, u_hill_n: &Vector3<f64>) -> State6 {
    Vector6::new(
        x[3],
        x[4],
        x[5],
        3.0 * n * n * x[0] + 2.0 * n * x[4] + u_hill_n[0] / mass_kg,
        -2.0 * n * x[3] + u_hill_n[1] / mass_kg,
        -n * n * x[2] + u_hill_n[2] / mass_kg,
    )
}

/// State-transition matrix Φ(t) of the free CWH system.
// CWH closed-form solution, Clohessy & Wiltshire 1960 (Vallado 4th ed. eq. 6-66).
pub fn phi(n: f64, t: f64) -> Matrix6<f64> {
    let (s, c) = (n * t).sin_cos();
    let nt = n * t;
    #[rustfmt::skip]
    let m = Matrix6::new(
        4.0 - 3.0 * c,         0.0, 0.0, s / n,               2.0 * (1.0 - c) / n,       0.0,
        6.0 * (s - nt),        1.0, 0.0, -2.0 * (1.0 - c) / n, (4.0 * s - 3.0 * nt) / n, 0.0,
        0.0,                   0.0, c,   0.0,                 0.0,                       s / n,
        3.0 * n * s,           0.0, 0.0, c,                   2.0 * s,                   0.0,
        -6.0 * n * (1.0 - c),  0.0, 0.0, -2.0 * s,            4.0 * c - 3.0,             0.0,
        0.0,                   0.0, -n * s, 0.0,              0.0,                       c,
    );
    m
}

/// Zero-order-hold input matrix Γ(t) = ∫₀ᵗ Φ(σ) B dσ for B = [0; I/m]:
/// x(t) = Φ(t)x₀ + Γ(t)u with u in N held constant.
// Closed-form integral of the velocity columns of the CWH STM (derived here; checked against RK4 in tests).
pub fn gamma(n: f64, t: f64, mass_kg: f64) -> Gamma {
    let (s, c) = (n * t).sin_cos();
    let nt = n * t;
    let n2 = n * n;
    #[rustfmt::skip]
    let g = Gamma::from_row_slice(&[
        (1.0 - c) / n2,          2.0 * (nt - s) / n2,                          0.0,
        -2.0 * (nt - s) / n2,    4.0 * (1.0 - c) / n2 - 1.5 * t * t,           0.0,
        0.0,                     0.0,                                          (1.0 - c) / n2,
        s / n,                   2.0 * (1.0 - c) / n,                          0.0,
        -2.0 * (1.0 - c) / n,    4.0 * s / n - 3.0 * t,                        0.0,
        0.0,                     0.0,                                          s / n,
    ]);
    g / mass_kg
}

/// Free drift from `x0` after `t` seconds, written out term by term.
// CWH free-drift solution, Clohessy & Wiltshire 1960 (reference §2).
pub fn free_drift(n: f64, x0: &State6, t: f64) -> State6 {
    let (s, c) = (n * t).sin_cos();
    let nt = n * t;
    let (x, y, z, vx, vy, vz) = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]);
    Vector6::new(
        (4.0 - 3.0 * c) * x + (s / n) * vx + (2.0 / n) * (1.0 - c) * vy,
        6.0 * (s - nt) * x + y - (2.0 / n) * (1.0 - c) * vx + ((4.0 * s - 3.0 * nt) / n) * vy,
        c * z + (s / n) * vz,
        3.0 * n * s * x + c * vx + 2.0 * s * vy,
        -6.0 * n * (1.0 - c) * x - 2.0 * s * vx + (4.0 * c - 3.0) * vy,
        -n * s * z + c * vz,
    )
}

/// The 6-state [r; v] from position and velocity (Hill's frame).
#[inline]
pub fn state6(r_hill_m: &Vector3<f64>, v_hill_mps: &Vector3<f64>) -> State6 {
    State6::new(
        r_hill_m[0],
        r_hill_m[1],
        r_hill_m[2],
        v_hill_mps[0],
        v_hill_mps[1],
        v_hill_mps[2],
    )
}

/// Exact discrete CWH step for a fixed `dt`: Φ and Γ precomputed once.
#[derive(Debug, Clone)]
pub struct CwhStep {
    pub phi: Matrix6<f64>,
    pub gamma: Gamma,
}

impl CwhStep {
    pub fn new(n: f64, dt_s: f64, mass_kg: f64) -> Self {
        Self {
            phi: phi(n, dt_s),
            gamma: gamma(n, dt_s, mass_kg),
        }
    }

    #[inline]
    pub fn step(&self, x: &State6, u_hill_n: &Vector3<f64>) -> State6 {
        self.phi * x + self.gamma * u_hill_n
    }

    /// The same step on position and velocity held apart: (r₁, v₁).
    #[inline]
    pub fn step_rv(
        &self,
        r_hill_m: &Vector3<f64>,
        v_hill_mps: &Vector3<f64>,
        u_hill_n: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let x1 = self.step(&state6(r_hill_m, v_hill_mps), u_hill_n);
        (
            x1.fixed_rows::<3>(0).into_owned(),
            x1.fixed_rows::<3>(3).into_owned(),
        )
    }
}

/// Velocity needed now at `r0` to arrive at `r1` after `t` s of free drift
/// (the first burn of a CW two-impulse transfer). `None` where Φ_rv(t) is
/// singular (t near kπ/n for the cross-track part, or nt near 2πk).
// CW targeting: r(t) = Φ_rr r0 + Φ_rv v0 ⇒ v0 = Φ_rv⁻¹ (r1 − Φ_rr r0) (Vallado §6.8).
pub fn transfer_velocity(
    n: f64,
    r0: &Vector3<f64>,
    r1: &Vector3<f64>,
    t: f64,
) -> Option<Vector3<f64>> {
    let p = phi(n, t);
    let phi_rr = p.fixed_view::<3, 3>(0, 0).into_owned();
    let phi_rv = p.fixed_view::<3, 3>(0, 3).into_owned();
    let det = phi_rv.determinant();
    // Scale-free test: det has units s³; compare against t³.
    if det.abs() < 1e-6 * t.powi(3) {
        return None;
    }
    phi_rv.try_inverse().map(|inv| inv * (r1 - phi_rr * r0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::{DEPUTY_MASS_KG, MEAN_MOTION_RADPS, ORBIT_PERIOD_S};

    #[test]
    fn step_on_position_and_velocity_is_the_state_step() {
        let c = CwhStep::new(MEAN_MOTION_RADPS, 1.0, DEPUTY_MASS_KG);
        let (r, v, u) = (
            Vector3::new(120.0, -40.0, 7.0),
            Vector3::new(0.1, -0.2, 0.05),
            Vector3::new(0.3, -1.0, 0.5),
        );
        let x1 = c.step(&State6::new(r.x, r.y, r.z, v.x, v.y, v.z), &u);
        let (r1, v1) = c.step_rv(&r, &v, &u);
        assert_eq!(r1.as_slice(), &x1.as_slice()[..3]);
        assert_eq!(v1.as_slice(), &x1.as_slice()[3..]);
    }

    fn rk4(n: f64, x: &State6, u: &Vector3<f64>, dt: f64, steps: usize) -> State6 {
        let m = DEPUTY_MASS_KG;
        let mut x = *x;
        let h = dt / steps as f64;
        for _ in 0..steps {
            let k1 = derivative(n, m, &x, u);
            let k2 = derivative(n, m, &(x + k1 * (h / 2.0)), u);
            let k3 = derivative(n, m, &(x + k2 * (h / 2.0)), u);
            let k4 = derivative(n, m, &(x + k3 * h), u);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    fn sample() -> State6 {
        Vector6::new(60.0, -30.0, 20.0, 0.05, -0.12, 0.03)
    }

    #[test]
    fn stm_matches_free_drift_formula_over_one_orbit() {
        let n = MEAN_MOTION_RADPS;
        let x0 = sample();
        let mut x = x0;
        let step = CwhStep::new(n, 1.0, DEPUTY_MASS_KG);
        let steps = ORBIT_PERIOD_S.round() as usize;
        for _ in 0..steps {
            x = step.step(&x, &Vector3::zeros());
        }
        let closed = free_drift(n, &x0, steps as f64);
        assert!(
            (x - closed).fixed_rows::<3>(0).norm() < 1e-6,
            "{}",
            (x - closed).norm()
        );
        assert!((x - closed).fixed_rows::<3>(3).norm() < 1e-9);
        // One STM over the whole span equals the formula too.
        assert!((phi(n, 5000.0) * x0 - free_drift(n, &x0, 5000.0)).norm() < 1e-9);
    }

    #[test]
    fn velocities_are_time_derivatives_of_positions() {
        let n = MEAN_MOTION_RADPS;
        let x0 = sample();
        for &t in &[1.0, 400.0, 3000.0] {
            let h = 1e-3;
            let fd = (free_drift(n, &x0, t + h) - free_drift(n, &x0, t - h)) / (2.0 * h);
            let x = free_drift(n, &x0, t);
            for k in 0..3 {
                assert!((fd[k] - x[k + 3]).abs() < 1e-7, "t={t} axis {k}");
            }
        }
    }

    #[test]
    fn zoh_gamma_matches_rk4_with_constant_thrust() {
        let n = MEAN_MOTION_RADPS;
        let x0 = sample();
        let u = Vector3::new(0.7, -1.0, 0.4);
        for &dt in &[1.0, 10.0, 600.0] {
            let exact = phi(n, dt) * x0 + gamma(n, dt, DEPUTY_MASS_KG) * u;
            let num = rk4(n, &x0, &u, dt, 2000);
            assert!(
                (exact - num).norm() < 1e-6 * (1.0 + dt),
                "dt={dt}: {}",
                (exact - num).norm()
            );
        }
    }

    #[test]
    fn two_impulse_transfer_arrives() {
        let n = MEAN_MOTION_RADPS;
        let r0 = Vector3::new(50.0, 0.0, 0.0);
        let r1 = Vector3::new(0.0, 40.0, 30.0);
        let v0 = transfer_velocity(n, &r0, &r1, 612.0).unwrap();
        let x0 = Vector6::new(r0[0], r0[1], r0[2], v0[0], v0[1], v0[2]);
        let x1 = free_drift(n, &x0, 612.0);
        assert!((x1.fixed_rows::<3>(0) - r1).norm() < 1e-6);
        // Cross-track part is singular at t = π/n.
        assert!(transfer_velocity(n, &r0, &r1, std::f64::consts::PI / n).is_none());
    }
}

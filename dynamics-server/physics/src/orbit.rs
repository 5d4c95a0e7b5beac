//! High-fidelity translation: two-body gravity with J2, integrated in an
//! Earth-centred inertial (ECI) frame and resolved into the chief's Hill
//! frame — what the STARS LINCS lab does.

use crate::constants::{J2_EARTH, MU_EARTH_M3PS2, R_EARTH_M};
use crate::cwh::State6;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Position and velocity in ECI, m and m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EciState {
    pub r_eci_m: Vector3<f64>,
    pub v_eci_mps: Vector3<f64>,
}

/// Gravitational acceleration, point mass plus J2.
// J2 acceleration: Curtis, Orbital Mechanics for Engineering Students, eq. 12.30 (Vallado eq. 8-28).
pub fn gravity(r: &Vector3<f64>, j2: bool) -> Vector3<f64> {
    let r2 = r.norm_squared();
    let rn = r2.sqrt();
    let a = -MU_EARTH_M3PS2 / (r2 * rn) * r;
    if !j2 {
        return a;
    }
    let z2_r2 = r[2] * r[2] / r2;
    let k = -1.5 * J2_EARTH * MU_EARTH_M3PS2 * R_EARTH_M * R_EARTH_M / (r2 * r2 * rn);
    a + k * Vector3::new(
        r[0] * (1.0 - 5.0 * z2_r2),
        r[1] * (1.0 - 5.0 * z2_r2),
        r[2] * (3.0 - 5.0 * z2_r2),
    )
}

/// One classical RK4 step under gravity plus a constant extra acceleration.
// Runge–Kutta 4th order (Butcher 2008).
pub fn rk4_step(s: &EciState, a_extra_eci: &Vector3<f64>, dt: f64, j2: bool) -> EciState {
    let f = |r: &Vector3<f64>, v: &Vector3<f64>| (*v, gravity(r, j2) + a_extra_eci);
    let (k1r, k1v) = f(&s.r_eci_m, &s.v_eci_mps);
    let (k2r, k2v) = f(
        &(s.r_eci_m + k1r * (dt / 2.0)),
        &(s.v_eci_mps + k1v * (dt / 2.0)),
    );
    let (k3r, k3v) = f(
        &(s.r_eci_m + k2r * (dt / 2.0)),
        &(s.v_eci_mps + k2v * (dt / 2.0)),
    );
    let (k4r, k4v) = f(&(s.r_eci_m + k3r * dt), &(s.v_eci_mps + k3v * dt));
    EciState {
        r_eci_m: s.r_eci_m + (k1r + 2.0 * k2r + 2.0 * k3r + k4r) * (dt / 6.0),
        v_eci_mps: s.v_eci_mps + (k1v + 2.0 * k2v + 2.0 * k3v + k4v) * (dt / 6.0),
    }
}

/// Semi-major axis of the circular orbit with mean motion `n`.
// Kepler's third law: n² a³ = μ.
pub fn circular_radius(n: f64) -> f64 {
    (MU_EARTH_M3PS2 / (n * n)).cbrt()
}

/// Chief on a circular orbit of mean motion `n` and inclination `incl_rad`,
/// starting on the x axis (ascending node).
pub fn circular_chief(n: f64, incl_rad: f64) -> EciState {
    let a = circular_radius(n);
    let v = (MU_EARTH_M3PS2 / a).sqrt();
    EciState {
        r_eci_m: Vector3::new(a, 0.0, 0.0),
        v_eci_mps: Vector3::new(0.0, v * incl_rad.cos(), v * incl_rad.sin()),
    }
}

/// The chief's Hill frame at one instant.
#[derive(Debug, Clone, Copy)]
pub struct HillFrame {
    /// Rows are x̂ (radial), ŷ (along-track), ẑ (orbit normal) in ECI.
    pub r_eci_to_hill: Matrix3<f64>,
    /// Angular velocity of the Hill frame w.r.t. ECI, in Hill axes.
    pub w_hill_radps: Vector3<f64>,
}

impl HillFrame {
    /// Frame of `chief` with perturbing (non-Keplerian) acceleration `a_pert_eci`.
    // LVLH angular velocity ω = (r a_h / h) x̂ + (h / r²) ẑ, a_h the orbit-normal perturbing
    // acceleration (Schaub & Junkins, Analytical Mechanics of Space Systems, §14.2).
    pub fn of(chief: &EciState, a_pert_eci: &Vector3<f64>) -> Self {
        let r = chief.r_eci_m;
        let h_vec = r.cross(&chief.v_eci_mps);
        let h = h_vec.norm();
        let x = r.normalize();
        let z = h_vec / h;
        let y = z.cross(&x);
        let r_eci_to_hill = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let a_h = a_pert_eci.dot(&z);
        let w = Vector3::new(r.norm() * a_h / h, 0.0, h / r.norm_squared());
        Self {
            r_eci_to_hill,
            w_hill_radps: w,
        }
    }

    /// Relative state of `deputy` in this frame (transport theorem).
    pub fn to_hill(&self, chief: &EciState, deputy: &EciState) -> State6 {
        let rho = self.r_eci_to_hill * (deputy.r_eci_m - chief.r_eci_m);
        let rho_dot = self.r_eci_to_hill * (deputy.v_eci_mps - chief.v_eci_mps)
            - self.w_hill_radps.cross(&rho);
        Vector6::new(rho[0], rho[1], rho[2], rho_dot[0], rho_dot[1], rho_dot[2])
    }

    /// ECI state of a deputy at relative state `x_hill`.
    pub fn from_hill(&self, chief: &EciState, x_hill: &State6) -> EciState {
        let rho = x_hill.fixed_rows::<3>(0).into_owned();
        let rho_dot = x_hill.fixed_rows::<3>(3).into_owned();
        let r_hill_to_eci = self.r_eci_to_hill.transpose();
        EciState {
            r_eci_m: chief.r_eci_m + r_hill_to_eci * rho,
            v_eci_mps: chief.v_eci_mps + r_hill_to_eci * (rho_dot + self.w_hill_radps.cross(&rho)),
        }
    }
}

/// Perturbing acceleration on `s`: everything but the point-mass term.
pub fn perturbation(s: &EciState, j2: bool) -> Vector3<f64> {
    gravity(&s.r_eci_m, j2) - gravity(&s.r_eci_m, false)
}

/// Bound on |a_truth − a_CWH|, m/s², for a deputy at distance `rho_m` from
/// the chief moving at `v_mps` relative to it, when the truth is two-body
/// gravity (+ J2 when `j2`) and the model is CWH at mean motion `n` (the
/// chief on the circular orbit of radius r = (μ/n²)^⅓ at the start).
///
/// Three terms, each a first-order Taylor bound:
/// * two-body nonlinearity: the second-order term of μ(r+ρ)/|r+ρ|³ is at
///   most 3μρ²/r⁴ = 3n²ρ²/r;
/// * the J2 gravity gradient: |∂a_J2/∂r| ≤ 4·(3/2)·J2·μR²/r⁵·3 = 18·J2·n²(R/r)²
///   (the factor 4 from r⁻⁴, 3 bounding the latitude terms), times ρ;
/// * the Hill frame of the J2 chief turning at ω ≠ n: |ω − n| ≤ εn and
///   |ω̇| ≤ 2εn² with ε = 3·J2·(R/r)², which leaves Coriolis 2εn·v and
///   centrifugal, tidal and Euler terms ≤ (6 + 1 + 2)·εn²·ρ.
// Two-body and J2 accelerations: Vallado, Fundamentals of Astrodynamics, eqs. 8-28 (J2) and 6-? (relative motion);
// the LVLH rate and its J2 variation: Schaub & Junkins, Analytical Mechanics of Space Systems, §14.2, §14.8.
pub fn cwh_mismatch_mps2(n: f64, rho_m: f64, v_mps: f64, j2: bool) -> f64 {
    let r = circular_radius(n);
    // (with the third-order term, ≤ 5n²ρ³/r², for a bound rather than an estimate)
    let nonlinear = 3.0 * n * n * rho_m * rho_m / r * (1.0 + 5.0 * rho_m / (3.0 * r));
    if !j2 {
        return nonlinear;
    }
    let k = J2_EARTH * (R_EARTH_M / r).powi(2);
    let gradient = 18.0 * k * n * n * rho_m;
    let eps = 3.0 * k;
    let frame = eps * n * (2.0 * v_mps + 9.0 * n * rho_m);
    nonlinear + gradient + frame
}

/// How far a coast on the truth departs from the CWH prediction over one
/// orbit, per metre of the body's largest distance from the chief: two-body
/// gravity (+ J2 when `j2`) against CWH at the chief's mean motion. The J2
/// figure is dominated by the chief's Hill frame turning at ω ≠ n (ε ≈
/// 3·J2·(R/r)² ≈ 2.5·10⁻³, see [`cwh_mismatch_mps2`]) and the J2 gradient,
/// both linear in the distance, so the departure scales with it; the
/// two-body one grows as ρ²/r and is bounded here for ρ_max ≤ 4 km.
/// Measured (test `a_cwh_coast_departs_from_the_truth_by_at_most_kappa_of_its_size`:
/// worst 0.0887 with J2, 0.0081 without, orbits of 20–1000 m radial amplitude,
/// inclinations 0–140°) and rounded up: an empirical bound, not a derived one.
/// (Why the RTA's parking check on the J2 truth predicts with the truth's
/// own transition matrices, [`hill_stm_samples`], instead of CWH.)
pub fn orbit_departure_per_m(j2: bool) -> f64 {
    if j2 {
        0.1
    } else {
        0.01
    }
}

/// The chief `dt_s` later, by RK4 steps of at most `step_s` (coasting: the
/// chief never thrusts).
pub fn advance(chief: &EciState, dt_s: f64, step_s: f64, j2: bool) -> EciState {
    let steps = (dt_s / step_s).ceil().max(0.0) as usize;
    let h = if steps > 0 { dt_s / steps as f64 } else { 0.0 };
    (0..steps).fold(*chief, |c, _| rk4_step(&c, &Vector3::zeros(), h, j2))
}

/// State transition matrices of coasting relative motion on the truth, in
/// the chief's Hill frame: Φ_k maps a body's Hill state now (the chief at
/// `chief`) to its Hill state t_k = k·horizon_s/samples later, for
/// k = 1..=samples. Linearised about the chief, so what is left of the
/// truth is the two-body nonlinearity (≤ 3n²ρ²/r, [`cwh_mismatch_mps2`]);
/// the J2 gradient and the chief's frame turning at ω ≠ n are in Φ. By
/// forward differences (1 m, 1 mm/s) of `substeps` RK4 steps per sample.
// Relative motion as the difference of two truth trajectories, linearised (Schaub & Junkins, §14.8).
pub fn hill_stm_samples(
    chief: &EciState,
    j2: bool,
    horizon_s: f64,
    samples: usize,
    substeps: usize,
) -> Vec<Matrix6<f64>> {
    const DELTA: [f64; 6] = [1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3];
    let f0 = HillFrame::of(chief, &perturbation(chief, j2));
    let mut c = *chief;
    let mut deps: [EciState; 6] = std::array::from_fn(|i| {
        let mut x = Vector6::zeros();
        x[i] = DELTA[i];
        f0.from_hill(chief, &x)
    });
    let h = horizon_s / (samples * substeps.max(1)) as f64;
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        for _ in 0..substeps.max(1) {
            for d in deps.iter_mut() {
                *d = rk4_step(d, &Vector3::zeros(), h, j2);
            }
            c = rk4_step(&c, &Vector3::zeros(), h, j2);
        }
        let f = HillFrame::of(&c, &perturbation(&c, j2));
        let cols: [State6; 6] = std::array::from_fn(|i| f.to_hill(&c, &deps[i]) / DELTA[i]);
        out.push(Matrix6::from_columns(&cols));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::{MEAN_MOTION_RADPS, ORBIT_PERIOD_S};
    use crate::cwh::free_drift;

    /// Propagate chief and one deputy (starting at `x0` in Hill) for `t` s.
    fn propagate(x0: &State6, t: f64, j2: bool, incl: f64) -> State6 {
        let n = MEAN_MOTION_RADPS;
        let mut chief = circular_chief(n, incl);
        let f0 = HillFrame::of(&chief, &perturbation(&chief, j2));
        let mut dep = f0.from_hill(&chief, x0);
        let steps = t.round() as usize;
        for _ in 0..steps {
            chief = rk4_step(&chief, &Vector3::zeros(), 1.0, j2);
            dep = rk4_step(&dep, &Vector3::zeros(), 1.0, j2);
        }
        HillFrame::of(&chief, &perturbation(&chief, j2)).to_hill(&chief, &dep)
    }

    #[test]
    fn hill_round_trip_is_exact() {
        let chief = circular_chief(MEAN_MOTION_RADPS, 0.7);
        let f = HillFrame::of(&chief, &perturbation(&chief, true));
        let x = Vector6::new(80.0, -20.0, 10.0, 0.1, 0.02, -0.05);
        let back = f.to_hill(&chief, &f.from_hill(&chief, &x));
        assert!((back - x).norm() < 1e-9);
        // Frame is orthonormal.
        assert!(
            (f.r_eci_to_hill * f.r_eci_to_hill.transpose() - Matrix3::identity()).norm() < 1e-12
        );
    }

    #[test]
    fn two_body_circular_orbit_closes_and_matches_cwh_at_100m() {
        // Natural-motion ellipse of size 100 m: CWH is exact to first order in ρ/a,
        // so two-body truth must agree to well under a metre after one orbit.
        let n = MEAN_MOTION_RADPS;
        let rho = 100.0;
        let x0 = Vector6::new(0.0, rho, 0.0, rho * n / 2.0, 0.0, 0.0);
        let truth = propagate(&x0, ORBIT_PERIOD_S, false, 0.0);
        let lin = free_drift(n, &x0, ORBIT_PERIOD_S.round());
        let err = (truth - lin).fixed_rows::<3>(0).norm();
        assert!(err < 0.1, "two-body vs CWH after one orbit: {err} m");
    }

    #[test]
    fn j2_vs_cwh_divergence_over_one_orbit_at_100m_is_bounded() {
        // Documented bound (README, "Models"): at 100 m separation on an
        // inclined (51.6°) orbit, J2 truth departs from CWH by less than 2 m
        // of position after one orbit (measured 0.40 m), and by more than the
        // two-body nonlinearity (measured 0.016 m).
        let n = MEAN_MOTION_RADPS;
        let x0 = Vector6::new(0.0, 100.0, 0.0, 100.0 * n / 2.0, 0.0, 0.0);
        let incl = 51.6f64.to_radians();
        let j2 = propagate(&x0, ORBIT_PERIOD_S, true, incl);
        let two_body = propagate(&x0, ORBIT_PERIOD_S, false, incl);
        let lin = free_drift(n, &x0, ORBIT_PERIOD_S.round());
        let e_j2 = (j2 - lin).fixed_rows::<3>(0).norm();
        let e_2b = (two_body - lin).fixed_rows::<3>(0).norm();
        eprintln!("J2 divergence {e_j2} m, two-body {e_2b} m");
        assert!(e_j2 < 2.0, "J2 vs CWH after one orbit: {e_j2} m");
        assert!(
            e_j2 > e_2b,
            "J2 should perturb more than two-body nonlinearity"
        );
    }

    #[test]
    fn the_cwh_mismatch_bound_covers_the_truth_models_acceleration() {
        // Relative acceleration of the truth in the chief's Hill frame,
        // ρ̈ = R·(g(r_d) − g(r_c)) − 2ω×ρ̇ − ω̇×ρ − ω×(ω×ρ) (transport theorem;
        // ω̇ by a central difference of the frame rate, h = 1 s), against
        // CWH's at the same state; sampled over two orbits of an inclined J2
        // chief (its frame rate and radius wander with J2) and over deputies
        // 5–1000 m away at up to 1 m/s.
        use rand::{Rng, SeedableRng};
        let n = MEAN_MOTION_RADPS;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for j2 in [false, true] {
            let mut chief = circular_chief(n, 51.6f64.to_radians());
            let mut worst: f64 = 0.0;
            for _ in 0..40 {
                for _ in 0..300 {
                    chief = rk4_step(&chief, &Vector3::zeros(), 1.0, j2);
                }
                for _ in 0..25 {
                    let rho = rng.random_range(5.0..1000.0);
                    let v = rng.random_range(0.0..1.0);
                    let dir = |rng: &mut rand_chacha::ChaCha8Rng| {
                        crate::random::unit_by_rejection(|| rng.random_range(-1.0..1.0), 0.1)
                    };
                    let (p, w) = (dir(&mut rng) * rho, dir(&mut rng) * v);
                    let x0 = Vector6::new(p[0], p[1], p[2], w[0], w[1], w[2]);
                    let f0 = HillFrame::of(&chief, &perturbation(&chief, j2));
                    let dep = f0.from_hill(&chief, &x0);
                    let w_at = |dt: f64| {
                        let c = rk4_step(&chief, &Vector3::zeros(), dt, j2);
                        HillFrame::of(&c, &perturbation(&c, j2)).w_hill_radps
                    };
                    let om = f0.w_hill_radps;
                    let om_dot = (w_at(1.0) - w_at(-1.0)) / 2.0;
                    let da = f0.r_eci_to_hill
                        * (gravity(&dep.r_eci_m, j2) - gravity(&chief.r_eci_m, j2));
                    let a_true =
                        da - 2.0 * om.cross(&w) - om_dot.cross(&p) - om.cross(&om.cross(&p));
                    let a_cwh = Vector3::new(
                        3.0 * n * n * p[0] + 2.0 * n * w[1],
                        -2.0 * n * w[0],
                        -n * n * p[2],
                    );
                    let err = (a_true - a_cwh).norm();
                    let bound = cwh_mismatch_mps2(n, rho, v, j2);
                    assert!(
                        err <= bound,
                        "j2 {j2}: |Δa| {err:e} > bound {bound:e} at ρ {rho}, v {v}"
                    );
                    worst = worst.max(err / bound);
                }
            }
            // Not vacuous: the bound is within two orders of the worst case.
            assert!(
                worst > 0.01,
                "j2 {j2}: the bound is {:.0}× the worst case",
                1.0 / worst
            );
            eprintln!("j2 {j2}: worst |Δa| / bound = {worst:.3}");
        }
    }

    #[test]
    fn a_cwh_coast_departs_from_the_truth_by_at_most_kappa_of_its_size() {
        // Closed CWH orbits (radial amplitude 20–1000 m, centre offsets −2a…a,
        // with and without cross-track motion, six phases) coasted one orbit
        // on two-body (+ J2) truth from chiefs at four inclinations and
        // three points of their orbit; the largest distance from the CWH
        // prediction (sampled every 20 s) against κ·ρ_max, ρ_max the orbit's
        // largest distance from the chief.
        let n = MEAN_MOTION_RADPS;
        for j2 in [false, true] {
            let kappa = orbit_departure_per_m(j2);
            let mut worst: f64 = 0.0;
            for incl in [0.0f64, 51.6, 97.0, 140.0] {
                for chief_phase in [0usize, 1500, 3000] {
                    let mut chief0 = circular_chief(n, incl.to_radians());
                    for _ in 0..chief_phase {
                        chief0 = rk4_step(&chief0, &Vector3::zeros(), 1.0, j2);
                    }
                    for a in [20.0, 100.0, 1000.0] {
                        for th in [0.0f64, 1.0, 2.0, 3.0, 4.0, 5.0] {
                            for (sc, zc) in [(0.0, 0.0), (1.0, 1.0), (-2.0, 0.0), (0.0, 1.0)] {
                                // x = a·sin θ, y = y_c + 2a·cos θ, z = z_a·cos θ (CWH bounded solution).
                                let x0 = Vector6::new(
                                    a * th.sin(),
                                    sc * a + 2.0 * a * th.cos(),
                                    zc * a * th.cos(),
                                    n * a * th.cos(),
                                    -2.0 * n * a * th.sin(),
                                    -zc * n * a * th.sin(),
                                );
                                let mut chief = chief0;
                                let f0 = HillFrame::of(&chief, &perturbation(&chief, j2));
                                let mut dep = f0.from_hill(&chief, &x0);
                                let (mut dev, mut rho_max): (f64, f64) = (0.0, 0.0);
                                for k in 1..=ORBIT_PERIOD_S.round() as usize {
                                    chief = rk4_step(&chief, &Vector3::zeros(), 1.0, j2);
                                    dep = rk4_step(&dep, &Vector3::zeros(), 1.0, j2);
                                    if k % 20 == 0 {
                                        let f = HillFrame::of(&chief, &perturbation(&chief, j2));
                                        let x = f.to_hill(&chief, &dep);
                                        let c = free_drift(n, &x0, k as f64);
                                        dev = dev.max((x - c).fixed_rows::<3>(0).norm());
                                        rho_max = rho_max.max(c.fixed_rows::<3>(0).norm());
                                    }
                                }
                                assert!(
                                    dev <= kappa * rho_max,
                                    "j2 {j2} i {incl} a {a} θ {th}: {dev} m > κ·ρ_max {}",
                                    kappa * rho_max
                                );
                                worst = worst.max(dev / rho_max);
                            }
                        }
                    }
                }
            }
            // Not vacuous: κ is within 25 % of the worst case seen.
            assert!(worst > 0.75 * kappa, "j2 {j2}: worst {worst} vs κ {kappa}");
            eprintln!("j2 {j2}: worst departure / ρ_max = {worst:.4} (κ {kappa})");
        }
    }

    #[test]
    fn energy_is_conserved_without_j2() {
        let mut s = circular_chief(MEAN_MOTION_RADPS, 0.3);
        let e = |s: &EciState| 0.5 * s.v_eci_mps.norm_squared() - MU_EARTH_M3PS2 / s.r_eci_m.norm();
        let e0 = e(&s);
        for _ in 0..6118 {
            s = rk4_step(&s, &Vector3::zeros(), 1.0, false);
        }
        assert!(((e(&s) - e0) / e0).abs() < 1e-10);
    }

    #[test]
    fn the_truth_s_transition_matrices_predict_a_coast_to_its_nonlinearity() {
        // A 1 km closed CWH orbit (with cross-track motion) from an
        // equatorial J2 chief, where CWH departs most (≈ 8.9 % of the
        // orbit's size in one orbit): Φ of the truth predicts the truth's
        // coast to well within the two-body figure (≤ 1 %), CWH 20× worse.
        let n = MEAN_MOTION_RADPS;
        let mut chief = circular_chief(n, 0.0);
        chief = advance(&chief, 777.0, 1.0, true);
        let (a, th) = (1000.0, 1.0f64);
        let x0 = Vector6::new(
            a * th.sin(),
            2.0 * a * th.cos(),
            a * th.cos(),
            n * a * th.cos(),
            -2.0 * n * a * th.sin(),
            -n * a * th.sin(),
        );
        let samples = 128;
        let phi = hill_stm_samples(&chief, true, ORBIT_PERIOD_S, samples, 4);
        assert_eq!(phi.len(), samples);
        let f0 = HillFrame::of(&chief, &perturbation(&chief, true));
        let mut dep = f0.from_hill(&chief, &x0);
        let mut c = chief;
        let h = ORBIT_PERIOD_S / (samples * 48) as f64;
        let (mut dev_phi, mut dev_cwh, mut rho_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for (k, p) in phi.iter().enumerate() {
            for _ in 0..48 {
                dep = rk4_step(&dep, &Vector3::zeros(), h, true);
                c = rk4_step(&c, &Vector3::zeros(), h, true);
            }
            let truth = HillFrame::of(&c, &perturbation(&c, true)).to_hill(&c, &dep);
            let t = (k + 1) as f64 * ORBIT_PERIOD_S / samples as f64;
            dev_phi = dev_phi.max((truth - p * x0).fixed_rows::<3>(0).norm());
            dev_cwh = dev_cwh.max((truth - free_drift(n, &x0, t)).fixed_rows::<3>(0).norm());
            rho_max = rho_max.max(truth.fixed_rows::<3>(0).norm());
        }
        eprintln!(
            "departure over one orbit: Φ {dev_phi:.2} m, CWH {dev_cwh:.2} m, ρ_max {rho_max:.0} m"
        );
        assert!(dev_phi < 0.01 * rho_max, "{dev_phi}");
        assert!(dev_cwh > 20.0 * dev_phi, "{dev_cwh}");
        // Without J2 the chief is circular and Φ is CWH's to its nonlinearity.
        let phi0 = hill_stm_samples(&circular_chief(n, 0.0), false, ORBIT_PERIOD_S, 8, 16);
        for (k, p) in phi0.iter().enumerate() {
            let t = (k + 1) as f64 * ORBIT_PERIOD_S / 8.0;
            let cwh = crate::cwh::phi(n, t);
            let rel = (p - cwh).abs().max() / cwh.abs().max();
            assert!(rel < 1e-5, "{rel}");
        }
    }
}

//! On-board navigation: Kalman filters that turn noisy relative-navigation
//! measurements into estimates with a covariance. Guidance, the NNCS and
//! the RTA act on the estimate, not on the raw measurement, and the RTA
//! widens its hard barriers by the estimate's σ.
//!
//! * Own state: a linear Kalman filter on the exact discrete CWH model
//!   (x⁺ = Φx + Γu, the thrust this deputy commanded as input), measuring
//!   position and velocity. Process noise is a white acceleration of
//!   `OWN_ACCEL_SIGMA_MPS2` covering what CWH leaves out (J2, the
//!   nonlinearity of the relative motion, thrust execution).
//! * Each sensed neighbour: the same filter without a known input, with a
//!   process noise of `PEER_ACCEL_SIGMA_MPS2` for the neighbour's own
//!   thrust. A neighbour not sensed for `PEER_TIMEOUT_TICKS` is forgotten.
//!
//! With noise-free sensors (every σ zero, the default) the filter is
//! exactly the identity: the estimate is the measurement, σ = 0, and
//! results are bit-for-bit those of a deputy without a filter.

use crate::observation::Observation;
use halo_physics::cwh::{state6, CwhStep, State6};
use halo_proto::DeputyId;
use halo_world::scenario::Sensors;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use std::collections::BTreeMap;
use std::ops::AddAssign;

/// Own-state process noise: white acceleration, 1σ per axis, m/s² (halo
/// design: about 20× the differential J2 acceleration at 1 km from the chief).
pub const OWN_ACCEL_SIGMA_MPS2: f64 = 1e-5;
/// Neighbour process noise: white acceleration, 1σ per axis, m/s² (halo
/// design: a neighbour thrusting at an eighth of its 1/12 m/s² authority).
pub const PEER_ACCEL_SIGMA_MPS2: f64 = 1e-2;
/// Ticks without a measurement after which a neighbour's filter is dropped.
pub const PEER_TIMEOUT_TICKS: u64 = 10;

/// Process noise Q per step and measurement noise R of one filter.
#[derive(Debug, Clone)]
pub struct Noise {
    pub q: Matrix6<f64>,
    pub r: Matrix6<f64>,
}

/// One 6-state Kalman filter on the CWH model.
#[derive(Debug, Clone)]
pub struct Kf {
    pub x: State6,
    pub p: Matrix6<f64>,
    last_tick: u64,
}

/// Discrete white-acceleration process noise over `dt` per axis:
/// [[dt³/3, dt²/2], [dt²/2, dt]]·σ² (Bar-Shalom, Estimation with
/// Applications to Tracking and Navigation, §6.2.2).
fn process_noise(sigma_a: f64, dt: f64) -> Matrix6<f64> {
    let q = sigma_a * sigma_a;
    let mut m = Matrix6::zeros();
    let i = Matrix3::<f64>::identity();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(i * (q * dt.powi(3) / 3.0)));
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(i * (q * dt * dt / 2.0)));
    m.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(i * (q * dt * dt / 2.0)));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(i * (q * dt)));
    m
}

impl Kf {
    fn new(z: &State6, r: &Matrix6<f64>, tick: u64) -> Self {
        Self {
            x: *z,
            p: *r,
            last_tick: tick,
        }
    }

    /// Predict over `steps` ticks of `cwh` with input `u` held, then update
    /// with measurement `z` of covariance `r`.
    // Kalman 1960; Joseph form P = (I−K)P⁻(I−K)ᵀ + KRKᵀ (Bucy & Joseph 1968) for numerical symmetry.
    fn step(
        &mut self,
        cwh: &CwhStep,
        noise: &Noise,
        u: &Vector3<f64>,
        steps: u64,
        z: &State6,
        tick: u64,
    ) {
        let (q, r) = (&noise.q, &noise.r);
        for k in 0..steps {
            // The input acts on the first step only (it was held for one tick).
            let uk = if k == 0 { *u } else { Vector3::zeros() };
            self.x = cwh.step(&self.x, &uk);
            self.p = cwh.phi * self.p * cwh.phi.transpose() + q;
        }
        let s = self.p + r;
        let Some(s_inv) = s.try_inverse() else {
            // Degenerate: take the measurement.
            self.x = *z;
            self.p = *r;
            self.last_tick = tick;
            return;
        };
        let k = self.p * s_inv;
        self.x += k * (z - self.x);
        let i_k = Matrix6::identity() - k;
        self.p = i_k * self.p * i_k.transpose() + k * r * k.transpose();
        self.last_tick = tick;
    }

    /// Predict to `tick` (the input `u` held over its first step) and update
    /// with `z`; nothing if `tick` is not newer than the last update.
    fn track(&mut self, cwh: &CwhStep, noise: &Noise, u: &Vector3<f64>, z: &State6, tick: u64) {
        if tick > self.last_tick {
            self.step(cwh, noise, u, tick - self.last_tick, z, tick);
        }
    }

    /// 1σ per axis (the largest of the three) of position, m, and velocity, m/s.
    pub fn sigmas(&self) -> (f64, f64) {
        let d = self.p.diagonal();
        (
            d[0].max(d[1]).max(d[2]).max(0.0).sqrt(),
            d[3].max(d[4]).max(d[5]).max(0.0).sqrt(),
        )
    }
}

/// The deputy's navigation: its own filter and one per sensed neighbour.
#[derive(Debug, Clone)]
pub struct Navigation {
    cwh: CwhStep,
    own_noise: Noise,
    peer_noise: Noise,
    /// Noise-free sensors: pass measurements through unchanged.
    exact: bool,
    own: Option<Kf>,
    peers: BTreeMap<DeputyId, Kf>,
    /// Tick of the last estimate.
    tick: u64,
}

fn measurement_cov(sigma_r: f64, sigma_v: f64) -> Matrix6<f64> {
    let (r, v) = (sigma_r * sigma_r, sigma_v * sigma_v);
    Matrix6::from_diagonal(&Vector6::new(r, r, r, v, v, v))
}

impl Navigation {
    pub fn new(n: f64, dt_s: f64, mass_kg: f64, sensors: &Sensors) -> Self {
        let exact = [
            sensors.position_sigma_m,
            sensors.velocity_sigma_mps,
            sensors.neighbor_position_sigma_m,
            sensors.neighbor_velocity_sigma_mps,
        ]
        .iter()
        .all(|s| *s == 0.0);
        Self {
            cwh: CwhStep::new(n, dt_s, mass_kg),
            own_noise: Noise {
                q: process_noise(OWN_ACCEL_SIGMA_MPS2, dt_s),
                r: measurement_cov(sensors.position_sigma_m, sensors.velocity_sigma_mps),
            },
            peer_noise: Noise {
                q: process_noise(PEER_ACCEL_SIGMA_MPS2, dt_s),
                r: measurement_cov(
                    sensors.neighbor_position_sigma_m,
                    sensors.neighbor_velocity_sigma_mps,
                ),
            },
            exact,
            own: None,
            peers: BTreeMap::new(),
            tick: 0,
        }
    }

    /// Replace the measured own and neighbour states of `obs` by their
    /// estimates. `u_prev` is the thrust this deputy commanded for the
    /// previous tick (Hill axes, N).
    pub fn estimate(&mut self, obs: &mut Observation, u_prev: &Vector3<f64>) {
        if self.exact {
            return;
        }
        let tick = obs.tick;
        self.tick = tick;
        let z = state6(&obs.r_hill_m, &obs.v_hill_mps);
        let kf = self
            .own
            .get_or_insert_with(|| Kf::new(&z, &self.own_noise.r, tick));
        kf.track(&self.cwh, &self.own_noise, u_prev, &z, tick);
        obs.r_hill_m = kf.x.fixed_rows::<3>(0).into_owned();
        obs.v_hill_mps = kf.x.fixed_rows::<3>(3).into_owned();
        (obs.sigma_r_m, obs.sigma_v_mps) = kf.sigmas();
        self.peers
            .retain(|_, k| tick.saturating_sub(k.last_tick) <= PEER_TIMEOUT_TICKS);
        for nb in obs.neighbors.iter_mut() {
            let z = state6(&nb.r_hill_m, &nb.v_hill_mps);
            let kf = self
                .peers
                .entry(nb.id)
                .or_insert_with(|| Kf::new(&z, &self.peer_noise.r, tick));
            kf.track(&self.cwh, &self.peer_noise, &Vector3::zeros(), &z, tick);
            nb.r_hill_m = kf.x.fixed_rows::<3>(0).into_owned();
            nb.v_hill_mps = kf.x.fixed_rows::<3>(3).into_owned();
        }
    }

    /// Forget the own state's filter: the next measurement starts a fresh
    /// one (its covariance the sensor's). For when the filter's input was
    /// wrong, e.g. thrust it counted on from a thruster found failed: the
    /// error that left in the estimate is not in its covariance.
    pub fn reset_own(&mut self) {
        self.own = None;
    }

    /// The own estimate's 1σ (m, m/s); zero with exact sensors.
    pub fn own_sigma(&self) -> (f64, f64) {
        self.own.as_ref().map_or((0.0, 0.0), Kf::sigmas)
    }

    /// The 1σ (m, m/s) of a neighbour's estimate as of the last tick; zero
    /// with exact sensors or for a neighbour not sensed that tick.
    pub fn peer_sigma(&self, id: DeputyId) -> (f64, f64) {
        self.peers
            .get(&id)
            .filter(|k| k.last_tick == self.tick)
            .map_or((0.0, 0.0), Kf::sigmas)
    }
}

/// The CWH model's error the thruster monitor allows for, white, 1σ per
/// axis, m/s²: the bound on J2 and the nonlinearity within 1 km
/// (`halo_physics::orbit::cwh_mismatch_mps2`, ≈ 6·10⁻⁵; ≈ 6·10⁻⁶ measured).
pub const MONITOR_MODEL_ERROR_MPS2: f64 = 6e-5;
/// Thrust below this Δv per tick (m/s) is taken as flown and left out of
/// the efficiency fit: at 5·10⁻⁴ m/s (6 mN for 1 s on 12 kg) the model's
/// error over a tick (≤ 6·10⁻⁵ m/s by the bound, ≈ 6·10⁻⁶ measured)
/// biases a fitted efficiency by at most 12 %.
pub const MONITOR_MIN_DV_MPS: f64 = 5e-4;
/// Measurement noise floor of the monitor's filter with exact sensors:
/// position, m, and velocity, m/s.
const MONITOR_FLOOR: (f64, f64) = (1e-3, 1e-4);

type Vector12 = nalgebra::SVector<f64, 12>;
type Matrix12 = nalgebra::SMatrix<f64, 12, 12>;

/// Fault detection for the thrusters: a Kalman filter on the CWH model
/// whose state holds, beside position and velocity, the fraction
/// a_d = 1 − η_d of each thrust direction's (±x, ±y, ±z, Hill axes)
/// commanded thrust that is missing: x⁺ = Φx + Γ(u − D(u)·a), a constant.
/// Missing thrust shows as velocity that does not change as commanded, and
/// the filter weighs every measurement since against it. A direction is
/// declared failed off once its efficiency is below 1/2 with 3σ
/// confidence; it stays failed (a thruster that comes back is a ground
/// decision, not an on-board guess). Prior: a ~ N(0, 1) per direction.
// Augmented-state estimation of input biases (Friedland, "Treatment of bias in recursive filtering", IEEE TAC 1969); Joseph form as in `Kf::step`.
#[derive(Debug, Clone)]
pub struct ThrusterMonitor {
    cwh: CwhStep,
    q: Matrix6<f64>,
    r: Matrix6<f64>,
    x: Vector12,
    p: Matrix12,
    last_tick: Option<u64>,
    failed: halo_rta::FailedThrust,
}

impl ThrusterMonitor {
    pub fn new(
        n: f64,
        dt_s: f64,
        mass_kg: f64,
        position_sigma_m: f64,
        velocity_sigma_mps: f64,
    ) -> Self {
        let (fr, fv) = MONITOR_FLOOR;
        Self {
            cwh: CwhStep::new(n, dt_s, mass_kg),
            q: process_noise(MONITOR_MODEL_ERROR_MPS2, dt_s),
            r: measurement_cov(position_sigma_m.hypot(fr), velocity_sigma_mps.hypot(fv)),
            x: Vector12::zeros(),
            p: Matrix12::identity(),
            last_tick: None,
            failed: halo_rta::FailedThrust::NONE,
        }
    }

    /// The directions declared failed so far.
    pub fn failed(&self) -> halo_rta::FailedThrust {
        self.failed
    }

    /// Fitted efficiency η of each direction and its 1σ (η 1, σ 1 for a
    /// direction never seen thrusting).
    pub fn efficiency(&self) -> [(f64, f64); 6] {
        std::array::from_fn(|d| (1.0 - self.x[6 + d], self.p[(6 + d, 6 + d)].max(0.0).sqrt()))
    }

    /// (Re)start position and velocity from measurement `z`, keeping what
    /// is known of the thrusters.
    fn restart(&mut self, z: &State6, tick: u64) {
        self.x.fixed_rows_mut::<6>(0).copy_from(z);
        let paa = self.p.fixed_view::<6, 6>(6, 6).into_owned();
        self.p = Matrix12::zeros();
        self.p.fixed_view_mut::<6, 6>(0, 0).copy_from(&self.r);
        self.p.fixed_view_mut::<6, 6>(6, 6).copy_from(&paa);
        self.last_tick = Some(tick);
    }

    /// Raw measurement `z` at `tick`, after the thrust `u_prev` (Hill
    /// axes, N) was commanded to act over the tick before it. True when a
    /// direction was newly declared failed.
    pub fn observe(&mut self, tick: u64, z: &State6, u_prev: &Vector3<f64>) -> bool {
        if !z.iter().all(|x| x.is_finite()) {
            return false;
        }
        if self.last_tick.is_none_or(|t| tick != t + 1) {
            self.restart(z, tick);
            return false;
        }
        let u = u_prev.map(|x| if x.is_finite() { x } else { 0.0 });
        // F = [[Φ, −Γ·D(u)], [0, I]]: D(u) puts uᵢ in the column of its direction.
        let mut f = Matrix12::identity();
        f.fixed_view_mut::<6, 6>(0, 0).copy_from(&self.cwh.phi);
        for axis in 0..3 {
            let mut ui = Vector3::zeros();
            ui[axis] = u[axis];
            let g = self.cwh.gamma * ui;
            if g[3 + axis].abs() >= MONITOR_MIN_DV_MPS {
                let d = halo_rta::FailedThrust::index(axis, u[axis] > 0.0);
                f.fixed_view_mut::<6, 1>(0, 6 + d).copy_from(&(-g));
            }
        }
        let mut x = f * self.x;
        x.fixed_rows_mut::<6>(0).add_assign(&(self.cwh.gamma * u));
        let mut p = f * self.p * f.transpose();
        p.fixed_view_mut::<6, 6>(0, 0).add_assign(&self.q);
        let s = p.fixed_view::<6, 6>(0, 0) + self.r;
        let Some(s_inv) = s.try_inverse() else {
            self.restart(z, tick);
            return false;
        };
        let k = p.fixed_view::<12, 6>(0, 0) * s_inv;
        x += k * (z - x.fixed_rows::<6>(0));
        let mut i_kh = Matrix12::identity();
        i_kh.fixed_view_mut::<12, 6>(0, 0).add_assign(&(-k));
        self.p = i_kh * p * i_kh.transpose() + k * self.r * k.transpose();
        self.x = x;
        self.last_tick = Some(tick);
        let mut newly = false;
        for (d, (eta, sigma)) in self.efficiency().into_iter().enumerate() {
            if !self.failed.0[d] && eta + 3.0 * sigma < 0.5 {
                self.failed.0[d] = true;
                newly = true;
            }
        }
        newly
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::Neighbor;
    use halo_physics::constants::{DEPUTY_MASS_KG, MEAN_MOTION_RADPS};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn process_noise_matches_the_integral_of_the_white_acceleration() {
        // Q = ∫₀ᵈᵗ F(τ)·σ²·F(τ)ᵀ dτ with F(τ) = [τ, 1]: checked by quadrature.
        let (s, dt) = (0.3, 2.0);
        let q = process_noise(s, dt);
        let k = 100_000;
        let (mut pp, mut pv, mut vv) = (0.0, 0.0, 0.0);
        for i in 0..k {
            let tau = (i as f64 + 0.5) * dt / k as f64;
            pp += tau * tau;
            pv += tau;
            vv += 1.0;
        }
        let h = dt / k as f64 * s * s;
        assert!((q[(0, 0)] - pp * h).abs() < 1e-9);
        assert!((q[(0, 3)] - pv * h).abs() < 1e-9);
        assert!((q[(3, 3)] - vv * h).abs() < 1e-9);
    }

    fn sensors(sr: f64, sv: f64) -> Sensors {
        Sensors {
            position_sigma_m: sr,
            velocity_sigma_mps: sv,
            neighbor_position_sigma_m: sr,
            neighbor_velocity_sigma_mps: sv,
            ..Sensors::default()
        }
    }

    use crate::observation::test_observation as obs;

    #[test]
    fn noise_free_sensors_pass_through_bit_for_bit() {
        let mut nav = Navigation::new(MEAN_MOTION_RADPS, 1.0, DEPUTY_MASS_KG, &sensors(0.0, 0.0));
        let r = Vector3::new(100.0, -3.25, 7.0);
        let v = Vector3::new(0.01, -0.2, 0.003);
        for t in 0..5 {
            let mut o = obs(t, r, v);
            nav.estimate(&mut o, &Vector3::new(1.0, 0.0, 0.0));
            assert_eq!((o.r_hill_m, o.v_hill_mps), (r, v));
        }
        assert_eq!(nav.own_sigma(), (0.0, 0.0));
    }

    #[test]
    fn the_estimate_beats_the_measurement_and_its_sigma_is_honest() {
        // A deputy coasting and thrusting on exact CWH, measured with 1 m /
        // 2 cm/s noise: after convergence the estimate's error is well below
        // the measurement's, and within 3σ of the filter's own covariance
        // nearly always.
        let (n, m) = (MEAN_MOTION_RADPS, DEPUTY_MASS_KG);
        let cwh = CwhStep::new(n, 1.0, m);
        let mut nav = Navigation::new(n, 1.0, m, &sensors(1.0, 0.02));
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (nr, nv) = (
            Normal::new(0.0, 1.0).unwrap(),
            Normal::new(0.0, 0.02).unwrap(),
        );
        let mut x = Vector6::new(80.0, 20.0, -10.0, 0.02, -0.16, 0.01);
        let mut u = Vector3::zeros();
        let (mut err_v, mut meas_v, mut outside, mut count) = (0.0, 0.0, 0, 0);
        for t in 0..3000u64 {
            let mut o = obs(
                t,
                Vector3::from_fn(|i, _| x[i] + nr.sample(&mut rng)),
                Vector3::from_fn(|i, _| x[i + 3] + nv.sample(&mut rng)),
            );
            let mv = (o.v_hill_mps - x.fixed_rows::<3>(3)).norm();
            nav.estimate(&mut o, &u);
            if t > 300 {
                let ev = o.v_hill_mps - x.fixed_rows::<3>(3);
                let er = o.r_hill_m - x.fixed_rows::<3>(0);
                err_v += ev.norm();
                meas_v += mv;
                let (sr, sv) = nav.own_sigma();
                count += 6;
                outside += er.iter().filter(|e| e.abs() > 3.0 * sr).count()
                    + ev.iter().filter(|e| e.abs() > 3.0 * sv).count();
            }
            // A burn every 200 s.
            u = if t % 200 < 5 {
                Vector3::new(0.2, -0.1, 0.0)
            } else {
                Vector3::zeros()
            };
            x = cwh.step(&x, &u);
        }
        assert!(
            err_v < 0.2 * meas_v,
            "velocity error {err_v} vs measurement {meas_v}"
        );
        assert!(
            (outside as f64) < 0.01 * count as f64,
            "{outside} of {count} components outside 3σ"
        );
    }

    #[test]
    fn a_neighbour_lost_from_view_is_forgotten() {
        let mut nav = Navigation::new(MEAN_MOTION_RADPS, 1.0, DEPUTY_MASS_KG, &sensors(1.0, 0.02));
        let nb = |r: f64| Neighbor {
            id: DeputyId(2),
            r_hill_m: Vector3::new(r, 0.0, 0.0),
            v_hill_mps: Vector3::zeros(),
        };
        let mut o = obs(0, Vector3::new(50.0, 0.0, 0.0), Vector3::zeros());
        o.neighbors.push(nb(70.0));
        nav.estimate(&mut o, &Vector3::zeros());
        assert!(nav.peer_sigma(DeputyId(2)).0 > 0.0);
        let mut o = obs(20, Vector3::new(50.0, 0.0, 0.0), Vector3::zeros());
        nav.estimate(&mut o, &Vector3::zeros());
        assert_eq!(nav.peer_sigma(DeputyId(2)), (0.0, 0.0));
        // Seen again far away: a fresh filter, not one dragged from the old state.
        let mut o = obs(21, Vector3::new(50.0, 0.0, 0.0), Vector3::zeros());
        o.neighbors.push(nb(200.0));
        nav.estimate(&mut o, &Vector3::zeros());
        assert_eq!(o.neighbors[0].r_hill_m[0], 200.0);
    }

    /// Fly `ticks` of a command pattern on exact CWH with `dead` sides
    /// failed off, measuring with noise σ_v; the tick each side was declared.
    fn monitor_run(
        dead: &[usize],
        sigma_v: f64,
        bias_mps2: f64,
        ticks: u64,
        cmd: impl Fn(u64) -> Vector3<f64>,
    ) -> [Option<u64>; 6] {
        let cwh = CwhStep::new(MEAN_MOTION_RADPS, 1.0, DEPUTY_MASS_KG);
        let mut mon = ThrusterMonitor::new(
            MEAN_MOTION_RADPS,
            1.0,
            DEPUTY_MASS_KG,
            50.0 * sigma_v,
            sigma_v,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let nv = Normal::new(0.0, sigma_v.max(1e-300)).unwrap_or_else(|_| unreachable!());
        let mut x = state6(&Vector3::new(100.0, -50.0, 10.0), &Vector3::zeros());
        let mut at = [None; 6];
        let mut failed = halo_rta::FailedThrust::NONE;
        for &d in dead {
            failed.0[d] = true;
        }
        let mut u = Vector3::zeros();
        for t in 0..ticks {
            let noise = Vector3::from_fn(|_, _| {
                if sigma_v > 0.0 {
                    nv.sample(&mut rng)
                } else {
                    0.0
                }
            });
            let mut z = x;
            for i in 0..3 {
                z[3 + i] += noise[i];
            }
            mon.observe(t, &z, &u);
            for (d, a) in at.iter_mut().enumerate() {
                if a.is_none() && mon.failed().0[d] {
                    *a = Some(t);
                }
            }
            u = cmd(t);
            x = cwh.step(&x, &failed.mask(&u));
            // What CWH leaves out (J2, nonlinearity), as a constant push.
            for i in 0..3 {
                x[3 + i] += bias_mps2;
            }
        }
        at
    }

    /// Bang-bang on every axis, a different pattern per axis.
    fn shaking(t: u64) -> Vector3<f64> {
        let s = |k: u64| if (t / k).is_multiple_of(2) { 1.0 } else { -1.0 };
        Vector3::new(s(3), s(5), 0.3 * s(7))
    }

    #[test]
    fn the_thruster_monitor_finds_a_dead_side_and_only_it() {
        let minus_y = halo_rta::FailedThrust::index(1, false);
        // Exact sensors: the first tick −y is commanded and nothing happens.
        let at = monitor_run(&[minus_y], 0.0, 0.0, 200, shaking);
        assert!(at[minus_y].is_some_and(|t| t <= 7), "{at:?}");
        assert_eq!(at.iter().filter(|a| a.is_some()).count(), 1, "{at:?}");
        // Realistic noise (2 cm/s): within a few ticks of full thrust.
        let at = monitor_run(&[minus_y], 0.02, 0.0, 2000, shaking);
        assert!(at[minus_y].is_some_and(|t| t <= 20), "{at:?}");
        assert_eq!(at.iter().filter(|a| a.is_some()).count(), 1, "{at:?}");
    }

    #[test]
    fn the_thruster_monitor_never_fails_a_healthy_thruster() {
        // Noise, long runs, full and small commands, and a model error of
        // 6·10⁻⁵ m/s² (the bound on J2 and nonlinearity within 1 km).
        for sigma in [0.0, 0.02, 0.1] {
            let at = monitor_run(&[], sigma, 6e-5, 20_000, shaking);
            assert!(at.iter().all(Option::is_none), "σ {sigma}: {at:?}");
            let at = monitor_run(&[], sigma, 6e-5, 20_000, |t| shaking(t) * 0.015);
            assert!(at.iter().all(Option::is_none), "σ {sigma}, 15 mN: {at:?}");
        }
        // … where the same small commands on a dead side are found.
        let minus_x = halo_rta::FailedThrust::index(0, false);
        let at = monitor_run(&[minus_x], 0.0, 6e-5, 200, |t| shaking(t) * 0.015);
        assert!(at[minus_x].is_some(), "{at:?}");
    }

    #[test]
    fn the_thruster_monitor_skips_gaps_and_garbage() {
        let mut mon = ThrusterMonitor::new(MEAN_MOTION_RADPS, 1.0, DEPUTY_MASS_KG, 0.0, 0.0);
        let z = state6(&Vector3::new(100.0, 0.0, 0.0), &Vector3::zeros());
        let full = Vector3::new(0.0, -1.0, 0.0);
        assert!(!mon.observe(0, &z, &full));
        // A tick missed: no residual across the gap.
        assert!(!mon.observe(2, &z, &full));
        let mut nan = z;
        nan[4] = f64::NAN;
        assert!(!mon.observe(3, &nan, &full));
        assert!(!mon.observe(4, &z, &full));
        assert!(!mon.failed().any());
        // Then a clean pair of ticks with −y commanded and no response: failed.
        assert!(mon.observe(5, &z, &full));
        assert_eq!(mon.failed().names(), vec!["-y"]);
    }
}

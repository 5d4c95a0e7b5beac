//! What the RTA reads: the deputy's sensed state ([`RtaState`]), the
//! neighbours it senses ([`Peer`]), and its prediction model with the
//! safety envelope it keeps ([`Model`], [`Limits`]).

use halo_physics::constants::*;
use halo_physics::cwh::State6;
use halo_physics::thermal_power::ThermalPower;
use nalgebra::{UnitQuaternion, Vector3};

/// The RTA's view of the deputy (sensed, Hill's frame, SI).
#[derive(Debug, Clone, Default)]
pub struct RtaState {
    pub r_hill_m: Vector3<f64>,
    pub v_hill_mps: Vector3<f64>,
    /// Unit vector from the chief to the sun; it turns at −n about ẑ.
    pub sun_hill: Vector3<f64>,
    /// Other deputies seen by the relative-navigation sensor.
    pub peers: Vec<Peer>,
    /// Δv spent so far, m/s.
    pub delta_v_used_mps: f64,
    /// 1-σ uncertainty per axis of the position and velocity estimate
    /// (m, m/s); 0 for a perfectly known state. The fuel limit widens its
    /// reserve, parking clearance and deadband by it.
    pub sigma_r_m: f64,
    pub sigma_v_mps: f64,
    /// Simulated time, s (for scheduled constraints).
    pub t_s: f64,
    /// Attitude: body → Hill, inertial body rate (body axes), wheel momentum (body axes).
    pub q_body_to_hill: UnitQuaternion<f64>,
    pub w_body_radps: Vector3<f64>,
    pub h_wheel_nms: Vector3<f64>,
    /// Camera-face temperature, K; battery charge and capacity, J.
    pub temperature_k: f64,
    pub battery_j: f64,
    pub battery_capacity_j: f64,
}

impl RtaState {
    /// A deputy at `r_hill_m` moving at `v_hill_mps` with the sun along
    /// `sun_hill`, nothing else known (no peers, no Δv spent, t = 0, the
    /// attitude and thermal/power state zero: what the thrust channel
    /// needs). The `with_*` methods add the rest.
    pub fn at(r_hill_m: Vector3<f64>, v_hill_mps: Vector3<f64>, sun_hill: Vector3<f64>) -> Self {
        Self {
            r_hill_m,
            v_hill_mps,
            sun_hill,
            ..Default::default()
        }
    }

    /// As [`RtaState::at`], from a 6-state [x, y, z, vx, vy, vz].
    pub fn of_state6(x_hill: &State6, sun_hill: Vector3<f64>) -> Self {
        Self::at(
            x_hill.fixed_rows::<3>(0).into_owned(),
            x_hill.fixed_rows::<3>(3).into_owned(),
            sun_hill,
        )
    }

    pub fn with_peers(mut self, peers: Vec<Peer>) -> Self {
        self.peers = peers;
        self
    }

    pub fn with_delta_v_used(mut self, delta_v_used_mps: f64) -> Self {
        self.delta_v_used_mps = delta_v_used_mps;
        self
    }

    /// The estimate's 1-σ uncertainty per axis (m, m/s).
    pub fn with_uncertainty(mut self, sigma_r_m: f64, sigma_v_mps: f64) -> Self {
        self.sigma_r_m = sigma_r_m;
        self.sigma_v_mps = sigma_v_mps;
        self
    }

    pub fn at_time(mut self, t_s: f64) -> Self {
        self.t_s = t_s;
        self
    }

    pub fn with_attitude(
        mut self,
        q_body_to_hill: UnitQuaternion<f64>,
        w_body_radps: Vector3<f64>,
        h_wheel_nms: Vector3<f64>,
    ) -> Self {
        self.q_body_to_hill = q_body_to_hill;
        self.w_body_radps = w_body_radps;
        self.h_wheel_nms = h_wheel_nms;
        self
    }

    pub fn with_thermal_power(
        mut self,
        temperature_k: f64,
        battery_j: f64,
        battery_capacity_j: f64,
    ) -> Self {
        self.temperature_k = temperature_k;
        self.battery_j = battery_j;
        self.battery_capacity_j = battery_capacity_j;
        self
    }
}

#[derive(Debug, Clone)]
pub struct Peer {
    pub id: u32,
    pub r_hill_m: Vector3<f64>,
    pub v_hill_mps: Vector3<f64>,
    /// True while the peer is known to cooperate (it will brake too); the
    /// deputy–deputy barrier then assumes twice the braking authority.
    pub cooperative: bool,
    /// 1-σ uncertainty per axis of this neighbour's estimate (m, m/s).
    pub sigma_r_m: f64,
    pub sigma_v_mps: f64,
}

impl Peer {
    /// A neighbour known exactly (no estimate uncertainty).
    pub fn exact(
        id: u32,
        r_hill_m: Vector3<f64>,
        v_hill_mps: Vector3<f64>,
        cooperative: bool,
    ) -> Self {
        Self {
            id,
            r_hill_m,
            v_hill_mps,
            cooperative,
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        }
    }
}

/// The safety envelope the constraints keep, from the scenario's
/// `[safety]` and `[deputy]` sections.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Chief–deputy collision distance, centre to centre, m.
    pub chief_collision_m: f64,
    /// Deputy–deputy collision distance, centre to centre, m.
    pub deputy_collision_m: f64,
    /// The inspection crash radius around the chief, m (keep-out sphere).
    pub keep_out_m: f64,
    /// Body-rate limit about each body axis, relative to Hill's frame, rad/s.
    pub body_rate_max_radps: f64,
}

impl Limits {
    /// The reference envelope (reference §4, §6): 10 m collisions, the
    /// 15 m crash radius, 2°/s.
    pub fn reference() -> Self {
        Self {
            chief_collision_m: COLLISION_DISTANCE_M,
            deputy_collision_m: COLLISION_DISTANCE_M,
            keep_out_m: CRASH_RADIUS_M,
            body_rate_max_radps: BODY_RATE_MAX_RADPS,
        }
    }
}

/// The RTA's prediction model: CWH with thrust in Hill's axes, rigid-body
/// attitude with reaction wheels, and the thermal/power models; and the
/// envelope it must keep.
#[derive(Debug, Clone, Copy)]
pub struct Model {
    pub n: f64,
    /// What the truth does beyond the CWH prediction; the thrust rows keep
    /// a margin for it ([`Truth::mismatch_mps2`]).
    pub truth: Truth,
    /// The chief's orbit inclination, rad (on the J2 truth the relative
    /// motion depends on it; the chief starts at its ascending node).
    pub chief_inclination_rad: f64,
    pub mass_kg: f64,
    pub u_max_n: f64,
    pub dt_s: f64,
    /// Ticks from a thrust command to the thrusters acting on it; the
    /// filter predicts the state over the commands in flight.
    pub thrust_latency_ticks: u32,
    /// Thrust directions known to be failed off (flight software's fault
    /// detection, [`Rta::set_failed_thrust`](crate::Rta::set_failed_thrust)):
    /// the thrust box shuts them and the braking barriers count only the
    /// authority left.
    pub failed_thrust: FailedThrust,
    pub inertia_kgm2: Vector3<f64>,
    pub torque_max_nm: f64,
    pub wheel_inertia_kgm2: f64,
    pub wheel_speed_max_radps: f64,
    pub thermal_power: ThermalPower,
    pub limits: Limits,
}

/// Thrust directions (+x, −x, +y, −y, +z, −z in Hill axes) that are
/// failed off: index 2·axis, +1 for the negative direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FailedThrust(pub [bool; 6]);

impl FailedThrust {
    pub const NONE: Self = Self([false; 6]);
    const NAMES: [&'static str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

    /// Index of the direction of `axis` (0–2) with sign `positive`.
    pub fn index(axis: usize, positive: bool) -> usize {
        2 * axis + usize::from(!positive)
    }

    /// Only the direction of `axis` (0–2) with sign `positive` failed.
    pub fn side(axis: usize, positive: bool) -> Self {
        let mut s = Self::NONE;
        s.0[Self::index(axis, positive)] = true;
        s
    }

    pub fn is_failed(&self, axis: usize, positive: bool) -> bool {
        self.0[Self::index(axis, positive)]
    }

    pub fn any(&self) -> bool {
        self.0.iter().any(|f| *f)
    }

    /// `u` (Hill axes) with the components along failed sides zeroed:
    /// what the thrusters can have produced of it.
    pub fn mask(&self, u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            if self.is_failed(i, u[i] > 0.0) && u[i] != 0.0 {
                0.0
            } else {
                u[i]
            }
        })
    }

    /// Can the thrusters left make the velocity change `dv_mps` (Hill)?
    /// Not if it needs any push along a failed side (beyond 1 nm/s, so a
    /// component kept as it is, up to rounding, needs none).
    pub fn reaches(&self, dv_mps: &Vector3<f64>) -> bool {
        (0..3).all(|i| dv_mps[i].abs() <= 1e-9 || !self.is_failed(i, dv_mps[i] > 0.0))
    }

    /// The failed directions' names ("+x", "-y", …).
    pub fn names(&self) -> Vec<&'static str> {
        (0..6)
            .filter(|&i| self.0[i])
            .map(|i| Self::NAMES[i])
            .collect()
    }
}

/// The truth model the RTA's CWH prediction must cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Truth {
    /// Exact CWH: no mismatch.
    #[default]
    Cwh,
    /// Two-body gravity (the linearisation error of CWH).
    TwoBody,
    /// Two-body + J2 (adds the J2 gradient and the chief frame's wander).
    TwoBodyJ2,
}

impl Truth {
    /// Bound on the truth's extra relative acceleration at distance `rho_m`
    /// from the chief and speed `v_mps`, m/s²
    /// ([`halo_physics::orbit::cwh_mismatch_mps2`], derived and tested there).
    pub fn mismatch_mps2(self, n: f64, rho_m: f64, v_mps: f64) -> f64 {
        match self {
            Truth::Cwh => 0.0,
            Truth::TwoBody => halo_physics::orbit::cwh_mismatch_mps2(n, rho_m, v_mps, false),
            Truth::TwoBodyJ2 => halo_physics::orbit::cwh_mismatch_mps2(n, rho_m, v_mps, true),
        }
    }
}

impl Model {
    /// The reference deputy (12 kg, 1 N, 0.0573 kg·m², 1 mN·m) at step
    /// `dt_s`, with the reference envelope.
    pub fn reference(dt_s: f64) -> Self {
        Self {
            n: MEAN_MOTION_RADPS,
            truth: Truth::Cwh,
            chief_inclination_rad: 0.0,
            mass_kg: DEPUTY_MASS_KG,
            u_max_n: THRUST_MAX_N,
            dt_s,
            thrust_latency_ticks: 0,
            failed_thrust: FailedThrust::NONE,
            inertia_kgm2: Vector3::repeat(DEPUTY_INERTIA_KGM2),
            torque_max_nm: TORQUE_MAX_NM,
            wheel_inertia_kgm2: WHEEL_INERTIA_KGM2,
            wheel_speed_max_radps: WHEEL_SPEED_MAX_RADPS,
            thermal_power: Default::default(),
            limits: Limits::reference(),
        }
    }

    /// Free (unforced) acceleration at (p, v).
    // CWH equations (Clohessy & Wiltshire 1960): f(x) = [v; 3n²x + 2nẏ, −2nẋ, −n²z].
    #[inline]
    pub fn free_accel(&self, p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let n = self.n;
        Vector3::new(
            3.0 * n * n * p[0] + 2.0 * n * v[1],
            -2.0 * n * v[0],
            -n * n * p[2],
        )
    }

    /// Per-axis thrust bounds lo ≤ u ≤ hi, N: ±u_max, 0 on a failed side.
    pub fn thrust_bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let f = &self.failed_thrust;
        let side = |axis, positive| {
            if f.is_failed(axis, positive) {
                0.0
            } else {
                self.u_max_n
            }
        };
        (
            Vector3::new(-side(0, false), -side(1, false), -side(2, false)),
            Vector3::new(side(0, true), side(1, true), side(2, true)),
        )
    }

    /// `u` clamped into [`Self::thrust_bounds`] (a non-finite component: 0).
    pub fn clamp_thrust(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let (lo, hi) = self.thrust_bounds();
        Vector3::from_fn(|i, _| {
            if u[i].is_finite() {
                u[i].clamp(lo[i], hi[i])
            } else {
                0.0
            }
        })
    }

    /// Braking acceleration left along unit direction `d` from a barrier's
    /// `a_max` (m/s²): with every thruster, `a_max` itself. The thrust box
    /// reaches max u·d = u_max·Σᵢ|dᵢ| over the live sides (≥ u_max with all
    /// six), so a fraction f = min(1, Σ_live |dᵢ|) of the full authority is
    /// left, and a_max loses (1 − f)·u_max/m, never below 10⁻⁴ m/s² (the
    /// smallest a_max a barrier accepts). The barrier treats f as constant
    /// over a step (its gradient is not in the row).
    // Support function of the box [lo, hi]: max u·d = Σᵢ max(loᵢdᵢ, hiᵢdᵢ) (Boyd & Vandenberghe 2004, §3.1).
    pub fn braking_accel(&self, a_max: f64, d: &Vector3<f64>) -> f64 {
        if !self.failed_thrust.any() {
            return a_max;
        }
        let live: f64 = (0..3)
            .filter(|&i| !self.failed_thrust.is_failed(i, d[i] >= 0.0))
            .map(|i| d[i].abs())
            .sum();
        let f = live.min(1.0);
        (a_max - (1.0 - f) * self.u_max_n / self.mass_kg).max(1e-4)
    }

    /// The reference braking authority for barrier design:
    /// a_max = u_max/m − 3n²·r_max − 2n·v_max.
    // run-time-assurance Inspection1v1RTA (reference §6): 0.07812 m/s² for r_max = 1000 m, v_max = 1 m/s.
    pub fn reference_a_max(&self, r_max_m: f64, v_max_mps: f64) -> f64 {
        self.u_max_n / self.mass_kg - 3.0 * self.n * self.n * r_max_m - 2.0 * self.n * v_max_mps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_a_max_is_0_07812() {
        let m = Model::reference(1.0);
        assert!((m.reference_a_max(1000.0, 1.0) - 0.07812).abs() < 1e-5);
    }

    #[test]
    fn a_failed_side_shuts_its_half_of_the_box_and_its_braking() {
        let mut m = Model::reference(1.0);
        let a = m.reference_a_max(1000.0, 1.0);
        let d = Vector3::new(0.6, -0.8, 0.0);
        assert_eq!(m.braking_accel(a, &d), a);
        m.failed_thrust = FailedThrust::side(1, false);
        assert_eq!(m.failed_thrust.names(), vec!["-y"]);
        // A velocity change needing −y cannot be made; +y, or none in y, can.
        let f = m.failed_thrust;
        assert!(!f.reaches(&Vector3::new(0.1, -0.01, 0.0)));
        assert!(f.reaches(&Vector3::new(-0.1, 0.01, -0.2)));
        assert!(f.reaches(&Vector3::new(0.1, -1e-12, 0.0)));
        let (lo, hi) = m.thrust_bounds();
        assert_eq!((lo[1], hi[1], lo[0], hi[2]), (0.0, 1.0, -1.0, 1.0));
        assert_eq!(
            m.clamp_thrust(&Vector3::new(2.0, -0.5, 0.3)),
            Vector3::new(1.0, 0.0, 0.3)
        );
        // Along (0.6, −0.8): only the +x side helps, 0.6 of the authority.
        let expect = a - 0.4 * m.u_max_n / m.mass_kg;
        assert!((m.braking_accel(a, &d) - expect).abs() < 1e-15);
        // Straight along the failed side: nothing left but the floor.
        assert_eq!(m.braking_accel(a, &Vector3::new(0.0, -1.0, 0.0)), 1e-4);
        // The other way along y: untouched.
        assert_eq!(m.braking_accel(a, &Vector3::new(0.0, 1.0, 0.0)), a);
        // The support function, by brute force over the box's corners.
        let (lo, hi) = m.thrust_bounds();
        let best = (0..8)
            .map(|c| Vector3::from_fn(|i, _| if c >> i & 1 == 1 { hi[i] } else { lo[i] }).dot(&d))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((best - 0.6 * m.u_max_n).abs() < 1e-12);
    }

    #[test]
    fn free_accel_is_the_cwh_drift() {
        let m = Model::reference(1.0);
        let n = m.n;
        let a = m.free_accel(&Vector3::new(2.0, 5.0, -3.0), &Vector3::new(0.1, -0.2, 0.3));
        let expected = Vector3::new(3.0 * n * n * 2.0 - 0.4 * n, -0.2 * n, 3.0 * n * n);
        assert!((a - expected).norm() < 1e-18);
    }
}

//! Reference constants (`shared/reference/physics-and-safety.md`, from the
//! STARS paper and ACT3's safe-autonomy-sims). SI units.

/// Mean motion of the chief's circular orbit, rad/s (a ≈ 7230 km, period 6118 s).
pub const MEAN_MOTION_RADPS: f64 = 0.001027;
/// Orbital period for [`MEAN_MOTION_RADPS`], s.
pub const ORBIT_PERIOD_S: f64 = std::f64::consts::TAU / MEAN_MOTION_RADPS;
/// Deputy mass, kg.
pub const DEPUTY_MASS_KG: f64 = 12.0;
/// Per-axis thrust saturation, N.
pub const THRUST_MAX_N: f64 = 1.0;
/// Thruster specific impulse, s (halo design: a hydrazine monopropellant
/// thruster, ~220 s). Used only for the propellant bookkeeping; the
/// reference dynamics keep the mass constant.
pub const THRUSTER_ISP_S: f64 = 220.0;
/// Standard gravity, m/s² (for Isp).
pub const G0_MPS2: f64 = 9.80665;

/// Earth gravitational parameter, m³/s² (WGS-84).
pub const MU_EARTH_M3PS2: f64 = 3.986004418e14;
/// Earth equatorial radius, m (WGS-84).
pub const R_EARTH_M: f64 = 6_378_137.0;
/// Earth J2 zonal harmonic (EGM-96), dimensionless.
pub const J2_EARTH: f64 = 1.08262668e-3;

/// Deputy principal inertia (each axis), kg·m².
pub const DEPUTY_INERTIA_KGM2: f64 = 0.0573;
/// Reaction-wheel inertia, kg·m².
pub const WHEEL_INERTIA_KGM2: f64 = 4.1e-5;
/// Reaction-wheel acceleration limit, rad/s².
pub const WHEEL_ACCEL_MAX_RADPS2: f64 = 181.3;
/// Reaction-wheel speed limit, rad/s.
pub const WHEEL_SPEED_MAX_RADPS: f64 = 576.0;
/// Per-axis body torque limit, N·m (gives 0.017453 rad/s² on 0.0573 kg·m²).
pub const TORQUE_MAX_NM: f64 = 1.0e-3;
/// Body-rate limit, rad/s (2°/s).
pub const BODY_RATE_MAX_RADPS: f64 = 0.034907;

/// Chief principal inertia, kg·m² (halo design: asymmetric so that
/// tumbling modes differ; reference §3).
pub const CHIEF_INERTIA_KGM2: [f64; 3] = [100.0, 150.0, 200.0];
/// Chief and deputy body radius, m.
pub const BODY_RADIUS_M: f64 = 5.0;
/// Centre-to-centre collision distance (chief–deputy and deputy–deputy), m.
pub const COLLISION_DISTANCE_M: f64 = 10.0;
/// Inspection task crash radius, m.
pub const CRASH_RADIUS_M: f64 = 15.0;
/// Speed limit near the chief: ‖v‖ ≤ v0 + v1·‖r‖ with v1 = 2n (reference, the `Inspection1v1RTA` table).
pub const SPEED_LIMIT_V0_MPS: f64 = 0.2;
/// v1 of that speed limit per unit of mean motion (v1 = 2n), 1/s per rad/s.
pub const SPEED_LIMIT_V1_PER_N: f64 = 2.0;
/// Inspection points on the chief and the radius of their sphere.
pub const INSPECTION_POINTS: usize = 100;
pub const INSPECTION_SPHERE_RADIUS_M: f64 = 10.0;
/// Camera full field of view (6-DOF inspection), degrees.
pub const CAMERA_FOV_DEG: f64 = 60.0;

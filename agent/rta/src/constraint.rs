//! What every barrier constraint shares: the state it reads, its rows, its
//! parameters, and the class-κ strengthening function.

use nalgebra::Vector3;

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
    /// Simulated time, s (for scheduled constraints).
    pub t_s: f64,
    /// Attitude: body → Hill, inertial body rate (body axes), wheel momentum (body axes).
    pub q_body_to_hill: nalgebra::UnitQuaternion<f64>,
    pub w_body_radps: Vector3<f64>,
    pub h_wheel_nms: Vector3<f64>,
    /// Camera-face temperature, K; battery charge and capacity, J.
    pub temperature_k: f64,
    pub battery_j: f64,
    pub battery_capacity_j: f64,
}

#[derive(Debug, Clone)]
pub struct Peer {
    pub id: u32,
    pub r_hill_m: Vector3<f64>,
    pub v_hill_mps: Vector3<f64>,
    /// True while the peer is known to cooperate (it will brake too); the
    /// deputy–deputy barrier then assumes twice the braking authority.
    pub cooperative: bool,
}

/// The RTA's prediction model: CWH with thrust in Hill's axes, rigid-body
/// attitude with reaction wheels, and the thermal/power models.
#[derive(Debug, Clone, Copy)]
pub struct Model {
    pub n: f64,
    pub mass_kg: f64,
    pub u_max_n: f64,
    pub dt_s: f64,
    pub inertia_kgm2: Vector3<f64>,
    pub torque_max_nm: f64,
    pub wheel_inertia_kgm2: f64,
    pub wheel_speed_max_radps: f64,
    pub thermal_power: halo_physics::thermal_power::ThermalPower,
}

impl Model {
    /// The reference deputy (12 kg, 1 N, 0.0573 kg·m², 1 mN·m) at step `dt_s`.
    pub fn reference(dt_s: f64) -> Self {
        use halo_physics::constants::*;
        Self {
            n: MEAN_MOTION_RADPS,
            mass_kg: DEPUTY_MASS_KG,
            u_max_n: THRUST_MAX_N,
            dt_s,
            inertia_kgm2: Vector3::repeat(DEPUTY_INERTIA_KGM2),
            torque_max_nm: TORQUE_MAX_NM,
            wheel_inertia_kgm2: WHEEL_INERTIA_KGM2,
            wheel_speed_max_radps: WHEEL_SPEED_MAX_RADPS,
            thermal_power: Default::default(),
        }
    }
}

/// Which actuator a barrier constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Channel {
    Thrust,
    Torque,
}

impl Model {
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
}

/// Class-κ strengthening function α(h) = c₁h + c₃h³, with the reference's
/// steeper branch outside the safe set: 10·α(h) − 0.01 for h < 0.
// Polynomial strengthener, run-time-assurance (ACT3); negative branch per reference §6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alpha {
    pub c1: f64,
    pub c3: f64,
}

impl Alpha {
    #[inline]
    pub fn eval(&self, h: f64) -> f64 {
        let a = self.c1 * h + self.c3 * h * h * h;
        if h < 0.0 {
            10.0 * a - 0.01
        } else {
            a
        }
    }
}

/// One barrier row: ḣ = lf + lg·u, constraint lg·u ≥ −lf − α(h).
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub constraint: usize,
    /// Peer id for per-neighbour constraints.
    pub peer: Option<u32>,
    /// h(x) including the bias (what the filter enforces).
    pub h: f64,
    /// The safety condition itself (the reference's φ: distance beyond the
    /// collision radius, angle outside the cone, speed margin, …); < 0 means
    /// the constraint is violated. Not the barrier h, which also reflects
    /// braking distance and margins.
    pub phi: f64,
    /// ∇h·f(x) (drift, including the sun's rotation where it matters).
    pub lf: f64,
    /// ∇h·g(x): the row's coefficients on thrust.
    pub lg: Vector3<f64>,
    /// α(h).
    pub alpha: f64,
}

impl Row {
    /// Margin of `u` on this row (≥ 0 satisfied).
    #[inline]
    pub fn margin(&self, u: &Vector3<f64>) -> f64 {
        self.lg.dot(u) + self.lf + self.alpha
    }
}

/// A tunable parameter: value, unit, valid range, meaning.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Param {
    pub name: &'static str,
    pub unit: &'static str,
    pub value: f64,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub doc: &'static str,
}

impl Param {
    pub const fn new(
        name: &'static str,
        unit: &'static str,
        value: f64,
        min: f64,
        max: f64,
        doc: &'static str,
    ) -> Self {
        Self {
            name,
            unit,
            value,
            default: value,
            min,
            max,
            doc,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("constraint `{constraint}` has no parameter `{param}`; it has: {known}")]
    Unknown {
        constraint: String,
        param: String,
        known: String,
    },
    #[error("`{constraint}.{param}` = {value} {unit} rejected: must be in [{min}, {max}] {unit}; keeping {old}")]
    OutOfRange {
        constraint: String,
        param: String,
        value: f64,
        unit: &'static str,
        min: f64,
        max: f64,
        old: f64,
    },
}

/// Hard constraints never get slack and cannot be disabled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hardness {
    Hard,
    Soft,
}

/// What a switching constraint asks the attitude to do instead of the
/// primary command (temperature, battery): the backup controllers
/// ([`crate::backup`]) fly it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttitudeBackup {
    /// Turn this body axis away from the sun.
    AxisAwayFromSun(Vector3<f64>),
    /// Turn this body axis to the sun.
    AxisToSun(Vector3<f64>),
}

/// A barrier constraint of the translational ASIF.
pub trait Barrier: Send + std::fmt::Debug {
    fn name(&self) -> &'static str;
    fn hardness(&self) -> Hardness;
    /// The actuator its rows constrain.
    fn channel(&self) -> Channel {
        Channel::Thrust
    }
    /// Switching constraints: the backup attitude to fly instead, if the
    /// prediction says the constraint would be violated (with hysteresis
    /// through `latched`). Barrier constraints return `None`.
    fn switch(&self, _s: &RtaState, _m: &Model, _latched: bool) -> Option<AttitudeBackup> {
        None
    }
    /// One paragraph for the operator's help card: what is kept, how.
    fn help(&self) -> &'static str;
    fn params(&self) -> &[Param];
    fn params_mut(&mut self) -> &mut [Param];
    /// Push this constraint's rows for state `s` (none if it does not apply).
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>);

    /// Called after a parameter changed (for constraints with derived tables).
    fn params_changed(&mut self) {}

    /// Read a parameter by name.
    fn param(&self, name: &str) -> f64 {
        self.params()
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.value)
            .unwrap_or(f64::NAN)
    }

    /// Set a parameter, validated against its range; a bad value is rejected
    /// and the old one kept.
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let cname = self.name().to_string();
        let known = self
            .params()
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>()
            .join(", ");
        let p = self
            .params_mut()
            .iter_mut()
            .find(|p| p.name == name)
            .ok_or_else(|| ParamError::Unknown {
                constraint: cname.clone(),
                param: name.to_string(),
                known,
            })?;
        if !(value.is_finite() && value >= p.min && value <= p.max) {
            return Err(ParamError::OutOfRange {
                constraint: cname,
                param: name.to_string(),
                value,
                unit: p.unit,
                min: p.min,
                max: p.max,
                old: p.value,
            });
        }
        p.value = value;
        self.params_changed();
        Ok(())
    }
}

/// Gain parameters shared by most barriers.
pub const fn gains(c1: f64, c3: f64, bias: f64) -> [Param; 3] {
    [
        Param::new(
            "c1",
            "1/s",
            c1,
            0.0,
            10.0,
            "linear gain of the class-κ function α(h) = c1·h + c3·h³",
        ),
        Param::new(
            "c3",
            "1/s per unit h²",
            c3,
            0.0,
            10.0,
            "cubic gain of the class-κ function",
        ),
        Param::new(
            "bias",
            "unit of h",
            bias,
            -1.0,
            0.0,
            "added to h; a small negative value makes the constraint slightly conservative",
        ),
    ]
}

/// α and bias from the standard gain parameters (first three entries).
pub fn alpha_of(params: &[Param]) -> (Alpha, f64) {
    (
        Alpha {
            c1: params[0].value,
            c3: params[1].value,
        },
        params[2].value,
    )
}

/// Build a row from (h, φ) and the gradient of h w.r.t. (p, v) at `s`.
#[inline]
pub fn row(
    index: usize,
    value: (f64, f64),
    grad: (&Vector3<f64>, &Vector3<f64>),
    s: &RtaState,
    m: &Model,
    params: &[Param],
) -> Row {
    let (alpha, bias) = alpha_of(params);
    let (h_raw, phi) = value;
    let (dh_dp, dh_dv) = grad;
    let h = h_raw + bias;
    let a_free = m.free_accel(&s.r_hill_m, &s.v_hill_mps);
    Row {
        constraint: index,
        peer: None,
        h,
        phi,
        lf: dh_dp.dot(&s.v_hill_mps) + dh_dv.dot(&a_free),
        lg: dh_dv / m.mass_kg,
        alpha: alpha.eval(h),
    }
}

/// The reference braking authority for barrier design:
/// a_max = u_max/m − 3n²·r_max − 2n·v_max.
// run-time-assurance Inspection1v1RTA (reference §6): 0.07812 m/s² for r_max = 1000 m, v_max = 1 m/s.
pub fn reference_a_max(m: &Model, r_max_m: f64, v_max_mps: f64) -> f64 {
    m.u_max_n / m.mass_kg - 3.0 * m.n * m.n * r_max_m - 2.0 * m.n * v_max_mps
}

#[cfg(test)]
pub mod test_support {
    //! Finite-difference check of a barrier's row against its h.
    use super::*;

    /// h of the constraint at (p, v, sun) read back from its first row.
    pub fn h_at(b: &dyn Barrier, s: &RtaState, m: &Model) -> Option<f64> {
        let mut rows = Vec::new();
        b.rows(0, s, m, &mut rows);
        rows.first().map(|r| r.h)
    }

    /// Check lf and lg against central differences of h along f and g.
    pub fn check_gradient(b: &dyn Barrier, s: &RtaState, m: &Model, tol: f64) {
        let mut rows = Vec::new();
        b.rows(0, s, m, &mut rows);
        let row = rows.first().copied().expect("constraint produced no row");
        let eps = 1e-6;
        // Directional derivative along the free flow f (and the sun's turn).
        let shift = |t: f64| {
            let mut x = s.clone();
            let a = m.free_accel(&s.r_hill_m, &s.v_hill_mps);
            x.r_hill_m += s.v_hill_mps * t;
            x.v_hill_mps += a * t;
            x.sun_hill =
                nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -m.n * t) * s.sun_hill;
            for (pe, p0) in x.peers.iter_mut().zip(&s.peers) {
                pe.r_hill_m += p0.v_hill_mps * t;
                pe.v_hill_mps += m.free_accel(&p0.r_hill_m, &p0.v_hill_mps) * t;
            }
            x
        };
        let lf_fd =
            (h_at(b, &shift(eps), m).unwrap() - h_at(b, &shift(-eps), m).unwrap()) / (2.0 * eps);
        assert!(
            (lf_fd - row.lf).abs() < tol * (1.0 + row.lf.abs()),
            "{}: lf {} vs finite difference {}",
            b.name(),
            row.lf,
            lf_fd
        );
        for k in 0..3 {
            let mut up = s.clone();
            up.v_hill_mps[k] += eps;
            let mut dn = s.clone();
            dn.v_hill_mps[k] -= eps;
            let fd =
                (h_at(b, &up, m).unwrap() - h_at(b, &dn, m).unwrap()) / (2.0 * eps) / m.mass_kg;
            assert!(
                (fd - row.lg[k]).abs() < tol * (1.0 + row.lg[k].abs()),
                "{}: lg[{k}] {} vs finite difference {}",
                b.name(),
                row.lg[k],
                fd
            );
        }
    }

    pub fn model() -> Model {
        Model::reference(1.0)
    }

    pub fn state(p: [f64; 3], v: [f64; 3]) -> RtaState {
        RtaState {
            r_hill_m: Vector3::from(p),
            v_hill_mps: Vector3::from(v),
            sun_hill: Vector3::new(0.6, -0.8, 0.0),
            temperature_k: 290.0,
            battery_j: 288_000.0,
            battery_capacity_j: 360_000.0,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_is_class_kappa_with_a_steeper_negative_branch() {
        let a = Alpha {
            c1: 0.01,
            c3: 0.001,
        };
        assert_eq!(a.eval(0.0), 0.0);
        assert!((a.eval(2.0) - (0.02 + 0.008)).abs() < 1e-15);
        // Strictly increasing across the boundary.
        let xs: Vec<f64> = (-50..=50).map(|i| i as f64 * 0.1).collect();
        assert!(xs.windows(2).all(|w| a.eval(w[1]) > a.eval(w[0])));
        assert!((a.eval(-1.0) - (10.0 * (-0.011) - 0.01)).abs() < 1e-15);
    }

    #[test]
    fn reference_a_max_is_0_07812() {
        let m = test_support::model();
        assert!((reference_a_max(&m, 1000.0, 1.0) - 0.07812).abs() < 1e-5);
    }
}

//! What every constraint shares: its specification (name, hardness,
//! channel, help card), the rows it contributes to the filter's QP, and
//! the interface the filter drives
//! ([`Barrier`]). A constraint itself is a [`Kernel`] (its h, gradient and
//! rows over a typed parameter set) wrapped in [`Constraint`].

use crate::params::{self, Alpha, Param, ParamError, ParamSet};
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

/// Hard constraints never get slack and cannot be disabled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hardness {
    Hard,
    Soft,
}

/// Which actuator a barrier constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Channel {
    Thrust,
    Torque,
}

/// A constraint's fixed description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spec {
    pub name: &'static str,
    pub hardness: Hardness,
    pub channel: Channel,
    /// One paragraph for the operator's help card: what is kept, how.
    pub help: &'static str,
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
    /// ∇h·g(x): the row's coefficients on the actuator.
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

/// A monitoring row: the condition φ reported (h = φ), nothing demanded of
/// the actuator and never binding. The switching constraints (temperature,
/// battery) act through their backups instead.
pub fn monitor_row(index: usize, phi: f64) -> Row {
    /// α of a monitoring row: always satisfied.
    const MONITOR_ONLY: f64 = 1e9;
    Row {
        constraint: index,
        peer: None,
        h: phi,
        phi,
        lf: 0.0,
        lg: Vector3::zeros(),
        alpha: MONITOR_ONLY,
    }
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

/// A constraint as the filter drives it.
pub trait Barrier: Send + Sync + std::fmt::Debug {
    fn spec(&self) -> &'static Spec;
    /// Its parameters with units, ranges, values and defaults.
    fn params(&self) -> Vec<Param>;
    /// Set a parameter, validated against its range; a bad value is
    /// rejected and the old one kept.
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError>;
    /// Push this constraint's rows for state `s` (none if it does not apply).
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>);
    /// Switching constraints: the backup attitude to fly instead, if the
    /// prediction says the constraint would be violated (with hysteresis
    /// through `latched`). Barrier constraints return `None`.
    fn switch(&self, s: &RtaState, m: &Model, latched: bool) -> Option<AttitudeBackup>;
}

/// The computation of one constraint over its typed parameters.
pub trait Kernel: Send + Sync + std::fmt::Debug + 'static {
    type Params: ParamSet;
    fn spec(&self) -> &'static Spec;
    /// Push the rows for state `s` (none if the constraint does not apply).
    fn rows(&self, p: &Self::Params, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>);
    /// See [`Barrier::switch`].
    fn switch(
        &self,
        _p: &Self::Params,
        _s: &RtaState,
        _m: &Model,
        _latched: bool,
    ) -> Option<AttitudeBackup> {
        None
    }
    /// The parameters changed: rebuild anything derived from them.
    fn rebuild(&mut self, _p: &Self::Params) {}
}

/// A kernel with its parameter values and their defaults.
#[derive(Debug, Clone)]
pub struct Constraint<K: Kernel> {
    pub kernel: K,
    pub p: K::Params,
    default: K::Params,
}

impl<K: Kernel> Constraint<K> {
    /// `kernel` with parameters `p` (also its defaults).
    pub fn new(mut kernel: K, p: K::Params) -> Self {
        kernel.rebuild(&p);
        Self {
            kernel,
            p,
            default: p,
        }
    }
}

impl<K: Kernel> Barrier for Constraint<K> {
    fn spec(&self) -> &'static Spec {
        self.kernel.spec()
    }
    fn params(&self) -> Vec<Param> {
        params::table(&self.p, &self.default)
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        params::set(&mut self.p, self.kernel.spec().name, name, value)?;
        self.kernel.rebuild(&self.p);
        Ok(())
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        self.kernel.rows(&self.p, index, s, m, out)
    }
    fn switch(&self, s: &RtaState, m: &Model, latched: bool) -> Option<AttitudeBackup> {
        self.kernel.switch(&self.p, s, m, latched)
    }
}

/// Build a translational row from (h, φ) and the gradient of h w.r.t.
/// (p, v) at `s`, with the class-κ gains and bias `(alpha, bias)`.
#[inline]
pub fn row(
    index: usize,
    value: (f64, f64),
    grad: (&Vector3<f64>, &Vector3<f64>),
    s: &RtaState,
    m: &Model,
    (alpha, bias): (Alpha, f64),
) -> Row {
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
        let name = b.spec().name;
        let lf_fd =
            (h_at(b, &shift(eps), m).unwrap() - h_at(b, &shift(-eps), m).unwrap()) / (2.0 * eps);
        assert!(
            (lf_fd - row.lf).abs() < tol * (1.0 + row.lf.abs()),
            "{name}: lf {} vs finite difference {}",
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
                "{name}: lg[{k}] {} vs finite difference {}",
                row.lg[k],
                fd
            );
        }
    }

    pub fn model() -> Model {
        Model::reference(1.0)
    }

    pub fn state(p: [f64; 3], v: [f64; 3]) -> RtaState {
        RtaState::at(
            Vector3::from(p),
            Vector3::from(v),
            Vector3::new(0.6, -0.8, 0.0),
        )
        .with_thermal_power(290.0, 288_000.0, 360_000.0)
    }
}

//! Constraint 9, translational sun keep-out: stay out of the cone of
//! half-angle θ around the anti-sun direction from the chief, where looking
//! at the chief means looking into the sun. The cone turns with the sun at −n about ẑ.
//!
//! With ĉ = −ŝ, d = ‖p‖·sin(∠(ĉ, p) − θ) the distance to the cone surface,
//! proj the nearest point on the surface, δp = p − proj and
//! δv = v − ω×proj (ω = −n ẑ): h = √(2·a_max·d) + δp·δv/d (negative inside).
//! The gradient, including ∂h/∂θ_sun for the drift term, comes from
//! forward-mode automatic differentiation (num-dual) of this formula.

use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};
use nalgebra::SVector;
use num_dual::{gradient, DualNum, DualSVec64};

type D = DualSVec64<7>;

static SPEC: Spec = Spec {
    name: "sun_keep_out",
    hardness: Hardness::Soft,
    channel: Channel::Thrust,
    help: "Keeps the deputy out of the cone (half-angle half_angle_deg) behind the chief as seen from the sun: from there \
         the camera, pointed at the chief, would look into the sun. The cone turns with the sun; the barrier is the speed \
         toward the cone surface that braking at a_max_mps2 can still cancel. Soft.",
};

param_set! {
    /// Parameters of [`SunKeepOut`].
    pub struct SunKeepOutParams { @gains
        half_angle_deg: "deg" in [1.0, 89.0] => "half-angle of the keep-out cone (half the camera field of view)",
        a_max_mps2: "m/s²" in [1e-4, 1.0] => "braking acceleration assumed available",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct SunKeepOut;

impl SunKeepOut {
    pub fn new(a_max: f64) -> Constraint<Self> {
        Constraint::new(
            Self,
            SunKeepOutParams {
                c1: 0.001,
                c3: 0.0001,
                bias: -1e-3,
                half_angle_deg: 30.0,
                a_max_mps2: a_max,
            },
        )
    }
}

/// h as a function of x = (p, v, θ_sun), generic over dual numbers.
// Conic keep-out barrier, run-time-assurance ConstraintCWHConicKeepOutZone (reference §6).
fn h_of(x: &SVector<D, 7>, half: f64, n: f64, two_a: f64) -> D {
    let p = [x[0], x[1], x[2]];
    let v = [x[3], x[4], x[5]];
    let th = x[6];
    let c = [-th.cos(), -th.sin(), D::from_re(0.0)];
    let dot = |a: &[D; 3], b: &[D; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let pc = dot(&p, &c);
    let pos_cone = [p[0] - c[0] * pc, p[1] - c[1] * pc, p[2] - c[2] * pc];
    let npc = dot(&pos_cone, &pos_cone).sqrt();
    let npc = if npc.re < 1e-9 { npc + 1e-9 } else { npc };
    let (sh, ch) = half.sin_cos();
    let mult = (npc - pc * half.tan()) * ch;
    let proj: [D; 3] =
        std::array::from_fn(|i| p[i] + c[i] * (mult * sh) + (c[i] * pc - p[i]) * (mult * ch / npc));
    // ω × proj with ω = (0, 0, −n).
    let vel_proj = [proj[1] * n, proj[0] * (-n), D::from_re(0.0)];
    let dp: [D; 3] = std::array::from_fn(|i| p[i] - proj[i]);
    let dv: [D; 3] = std::array::from_fn(|i| v[i] - vel_proj[i]);
    let pn = dot(&p, &p).sqrt();
    let mut cosang = pc / pn;
    if cosang.re > 1.0 - 1e-12 {
        cosang = D::from_re(1.0 - 1e-12);
    } else if cosang.re < -1.0 + 1e-12 {
        cosang = D::from_re(-1.0 + 1e-12);
    }
    let d = pn * (cosang.acos() - half).sin();
    let (mag, sign) = if d.re < 0.0 { (-d, -1.0) } else { (d, 1.0) };
    let mag = if mag.re < 1e-9 { mag + 1e-9 } else { mag };
    (mag * two_a).sqrt() * sign + dot(&dp, &dv) / (mag * sign)
}

impl Kernel for SunKeepOut {
    type Params = SunKeepOutParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        prm: &SunKeepOutParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let half = prm.half_angle_deg.to_radians();
        let two_a = 2.0 * prm.a_max_mps2;
        let (p, v) = (&s.r_hill_m, &s.v_hill_mps);
        let theta = s.sun_hill[1].atan2(s.sun_hill[0]);
        // On the cone axis the nearest surface point is not unique (and the
        // AD of ‖p − (p·ĉ)ĉ‖ is singular): evaluate a micrometre off the axis.
        let axis = nalgebra::Vector3::new(-theta.cos(), -theta.sin(), 0.0);
        let off = p.cross(&axis).norm();
        let p = if off < 1e-6 * (1.0 + p.norm()) {
            p + axis.cross(&nalgebra::Vector3::z()).normalize() * 1e-6 * (1.0 + p.norm())
        } else {
            *p
        };
        let p = &p;
        let x = SVector::<f64, 7>::from([p[0], p[1], p[2], v[0], v[1], v[2], theta]);
        let (h, g) = gradient(|x| h_of(&x, half, m.n, two_a), &x);
        let (alpha, bias) = prm.gains();
        let a = m.free_accel(p, v);
        let dh_dp = nalgebra::Vector3::new(g[0], g[1], g[2]);
        let dh_dv = nalgebra::Vector3::new(g[3], g[4], g[5]);
        // φ: angle between the deputy and the cone axis, beyond the half-angle.
        let axis = -nalgebra::Vector3::new(theta.cos(), theta.sin(), 0.0);
        let phi = p.normalize().dot(&axis).clamp(-1.0, 1.0).acos() - half;
        let h = h + bias;
        out.push(Row {
            constraint: index,
            peer: None,
            h,
            phi,
            // θ̇_sun = −n.
            lf: dh_dp.dot(v) + dh_dv.dot(&a) - g[6] * m.n,
            lg: dh_dv / m.mass_kg,
            alpha: alpha.eval(h),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::*;
    use nalgebra::Vector3;

    #[test]
    fn h_at_known_states() {
        let m = model();
        let c = SunKeepOut::new(0.07812);
        let mut s = state([0.0; 3], [0.0; 3]);
        s.sun_hill = Vector3::new(1.0, 0.0, 0.0);
        // Over the pole, 90° from the cone axis: d = r·sin(90° − 30°); at rest the
        // cone's rotation is in-plane with δp, so δp·δv = 0.
        s.r_hill_m = Vector3::new(0.0, 0.0, 50.0);
        let h = h_at(&c, &s, &m).unwrap();
        let d = 50.0 * 60f64.to_radians().sin();
        assert!(
            (h - ((2.0 * 0.07812 * d).sqrt() - 1e-3)).abs() < 1e-9,
            "{h}"
        );
        // On the axis itself (sunward) the value is finite and positive.
        s.r_hill_m = Vector3::new(50.0, 0.0, 0.0);
        assert!(h_at(&c, &s, &m).unwrap() > 1.0);
        // Straight behind the chief, inside the cone: negative.
        s.r_hill_m = Vector3::new(-50.0, 1.0, 0.0);
        assert!(h_at(&c, &s, &m).unwrap() < 0.0);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = model();
        let c = SunKeepOut::new(0.07812);
        for (p, v) in [
            ([-40.0, 30.0, 10.0], [0.1, -0.05, 0.02]),
            ([20.0, -60.0, -15.0], [-0.2, 0.1, 0.0]),
        ] {
            check_gradient(&c, &state(p, v), &m, 1e-4);
        }
    }
}

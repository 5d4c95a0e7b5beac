//! Sun direction in Hill's frame.

use nalgebra::Vector3;

/// Unit vector from the chief to the sun at time `t_s`.
// Reference sun model (safe-autonomy-sims): θ = θ0 + n t, ŝ = (cos θ, −sin θ, 0).
pub fn sun_hill(theta0_rad: f64, n: f64, t_s: f64) -> Vector3<f64> {
    let (s, c) = (theta0_rad + n * t_s).sin_cos();
    Vector3::new(c, -s, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sun_rotates_at_minus_n_about_z() {
        let n = 0.001027;
        let s0 = sun_hill(0.3, n, 0.0);
        let s1 = sun_hill(0.3, n, 100.0);
        assert!((s0.norm() - 1.0).abs() < 1e-15);
        let cross = s0.cross(&s1);
        assert!(cross[2] < 0.0, "rotation must be about −ẑ");
        assert!((s0.angle(&s1) - n * 100.0).abs() < 1e-9);
    }
}

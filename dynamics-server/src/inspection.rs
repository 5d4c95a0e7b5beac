//! Inspection points on the chief and the camera's visibility test.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// `count` points on a Fibonacci lattice over a sphere of `radius_m`, in
/// chief body axes.
// Fibonacci sphere lattice, González 2010 ("Measurement of areas on a sphere using Fibonacci and latitude–longitude lattices").
pub fn fibonacci_points(count: usize, radius_m: f64) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / count as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Vector3::new(rho * phi.cos(), rho * phi.sin(), z) * radius_m
        })
        .collect()
}

/// Where the camera points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraPointing {
    /// Always at the chief's centre (the translational inspection tasks).
    ChiefPointing,
    /// Along body +x: the deputy's attitude control must point it.
    Body,
}

/// Camera and point geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub half_fov_rad: f64,
    /// Radius of the sphere the points lie on, m.
    pub sphere_radius_m: f64,
}

impl Camera {
    /// Is point `p_hill` (on the chief, Hill axes, relative to the chief's
    /// centre) seen by a camera at `r_hill` looking along unit `boresight_hill`
    /// with the sun along unit `sun_hill`?
    // Reference inspection test (§4): field of view, visible cap p·r̂ ≥ R²/‖r‖, lit p·ŝ > 0.
    #[inline]
    pub fn sees(
        &self,
        p_hill: &Vector3<f64>,
        r_hill: &Vector3<f64>,
        boresight_hill: &Vector3<f64>,
        sun_hill: &Vector3<f64>,
    ) -> bool {
        if p_hill.dot(sun_hill) <= 0.0 {
            return false;
        }
        let r2 = self.sphere_radius_m * self.sphere_radius_m;
        if p_hill.dot(r_hill) < r2 {
            return false;
        }
        let los = p_hill - r_hill;
        let n = los.norm();
        n > 0.0 && los.dot(boresight_hill) >= n * self.half_fov_rad.cos()
    }
}

/// Rotate body-frame points into Hill's frame into `out` (reused buffer).
pub fn points_in_hill(
    points_body: &[Vector3<f64>],
    q_chief_to_hill: &UnitQuaternion<f64>,
    out: &mut Vec<Vector3<f64>>,
) {
    let r = q_chief_to_hill.to_rotation_matrix();
    out.clear();
    out.extend(points_body.iter().map(|p| r * p));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_has_the_right_count_and_radius_and_is_spread() {
        let pts = fibonacci_points(100, 10.0);
        assert_eq!(pts.len(), 100);
        assert!(pts.iter().all(|p| (p.norm() - 10.0).abs() < 1e-12));
        let centroid: Vector3<f64> = pts.iter().sum::<Vector3<f64>>() / 100.0;
        assert!(
            centroid.norm() < 0.2,
            "lattice should be balanced: {centroid}"
        );
        // No two points closer than ~1/2 the mean spacing.
        let mut min = f64::MAX;
        for i in 0..100 {
            for j in 0..i {
                min = min.min((pts[i] - pts[j]).norm());
            }
        }
        assert!(min > 1.0, "{min}");
    }

    #[test]
    fn visibility_tests_each_condition() {
        let cam = Camera {
            half_fov_rad: 30f64.to_radians(),
            sphere_radius_m: 10.0,
        };
        let r = Vector3::new(50.0, 0.0, 0.0);
        let at_chief = -r.normalize();
        let sun = Vector3::new(1.0, 0.0, 0.0);
        let front = Vector3::new(10.0, 0.0, 0.0);
        assert!(cam.sees(&front, &r, &at_chief, &sun));
        // Unlit.
        assert!(!cam.sees(&front, &r, &at_chief, &-sun));
        // Behind the horizon: the far side.
        assert!(!cam.sees(
            &Vector3::new(-10.0, 0.0, 0.0),
            &r,
            &at_chief,
            &Vector3::new(-1.0, 0.0, 0.0)
        ));
        // Limb point just outside the visible cap (p·r̂ < R²/‖r‖ = 2).
        let limb = Vector3::new(1.9, (100.0f64 - 1.9 * 1.9).sqrt(), 0.0);
        assert!(!cam.sees(&limb, &r, &at_chief, &Vector3::new(0.0, 1.0, 0.0)));
        let inside = Vector3::new(2.1, (100.0f64 - 2.1 * 2.1).sqrt(), 0.0);
        assert!(cam.sees(&inside, &r, &at_chief, &Vector3::new(0.0, 1.0, 0.0)));
        // Camera pointed away: outside the field of view.
        assert!(!cam.sees(&front, &r, &r.normalize(), &sun));
    }
}

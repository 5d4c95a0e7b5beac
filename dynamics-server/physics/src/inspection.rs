//! Inspection points on the chief, the camera's visibility test, and who
//! has seen which point: the one bookkeeping of coverage that the world
//! (truth), the deputies' knowledge, the guidance's predictions and the
//! training environments share.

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

/// The chief's inspection points: fixed in its body axes, and where they
/// are in Hill's frame at the chief's current attitude.
#[derive(Debug, Clone)]
pub struct Points {
    body: Vec<Vector3<f64>>,
    hill: Vec<Vector3<f64>>,
}

impl Points {
    /// `count` points on a Fibonacci sphere of `radius_m`, chief body axes
    /// aligned with Hill's frame until [`Points::orient`] says otherwise.
    pub fn new(count: usize, radius_m: f64) -> Self {
        let body = fibonacci_points(count, radius_m);
        Self {
            hill: body.clone(),
            body,
        }
    }

    pub fn len(&self) -> usize {
        self.body.len()
    }

    pub fn is_empty(&self) -> bool {
        self.body.is_empty()
    }

    /// The points in chief body axes.
    pub fn body(&self) -> &[Vector3<f64>] {
        &self.body
    }

    /// The points in Hill's frame at the last [`Points::orient`].
    pub fn hill(&self) -> &[Vector3<f64>] {
        &self.hill
    }

    /// Turn the points to the chief attitude `q_chief_to_hill`.
    pub fn orient(&mut self, q_chief_to_hill: &UnitQuaternion<f64>) {
        let r = q_chief_to_hill.to_rotation_matrix();
        for (h, b) in self.hill.iter_mut().zip(&self.body) {
            *h = r * b;
        }
    }

    /// Mark in `seen` every point not yet in it that `camera` at `r_hill`
    /// (looking along `boresight_hill`, sun along `sun_hill`) sees now,
    /// calling `on_new(index)` for each, in index order; returns how many.
    pub fn inspect(
        &self,
        seen: &mut Seen,
        camera: &Camera,
        r_hill: &Vector3<f64>,
        boresight_hill: &Vector3<f64>,
        sun_hill: &Vector3<f64>,
        mut on_new: impl FnMut(usize),
    ) -> u32 {
        let mut new = 0;
        for (i, p) in self.hill.iter().enumerate() {
            if !seen.is_seen(i) && camera.sees(p, r_hill, boresight_hill, sun_hill) {
                seen.mark(i);
                new += 1;
                on_new(i);
            }
        }
        new
    }
}

/// Which inspection points one observer has seen (a deputy's camera, the
/// fleet, or what a deputy knows), with the count kept alongside.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seen {
    flags: Vec<bool>,
    count: usize,
}

impl Seen {
    /// Nothing seen yet, of `points` points.
    pub fn new(points: usize) -> Self {
        Self {
            flags: vec![false; points],
            count: 0,
        }
    }

    /// Points tracked.
    pub fn len(&self) -> usize {
        self.flags.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flags.is_empty()
    }

    /// Seen so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Fraction seen (0 with no points).
    pub fn fraction(&self) -> f64 {
        self.count as f64 / self.flags.len().max(1) as f64
    }

    /// Has point `i` been seen? An index out of range counts as seen (there
    /// is nothing left to see there).
    pub fn is_seen(&self, i: usize) -> bool {
        self.flags.get(i).copied().unwrap_or(true)
    }

    /// Mark point `i`; true if it was not seen before. An index out of
    /// range is ignored (false).
    pub fn mark(&mut self, i: usize) -> bool {
        match self.flags.get_mut(i) {
            Some(f) if !*f => {
                *f = true;
                self.count += 1;
                true
            }
            _ => false,
        }
    }

    /// Mark everything `other` has seen; returns how many were new here.
    pub fn merge(&mut self, other: &Seen) -> usize {
        let before = self.count;
        for (i, o) in other.flags.iter().enumerate() {
            if *o {
                self.mark(i);
            }
        }
        self.count - before
    }

    /// Forget everything.
    pub fn clear(&mut self) {
        self.flags.iter_mut().for_each(|f| *f = false);
        self.count = 0;
    }

    /// The seen points' indices, ascending.
    pub fn indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.flags
            .iter()
            .enumerate()
            .filter(|(_, s)| **s)
            .map(|(i, _)| i)
    }

    /// The flags, one per point.
    pub fn flags(&self) -> &[bool] {
        &self.flags
    }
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
    fn seen_counts_each_point_once_and_merges() {
        let mut a = Seen::new(5);
        assert!(a.mark(1) && !a.mark(1) && !a.mark(9));
        assert!(a.is_seen(1) && !a.is_seen(0) && a.is_seen(9));
        let mut b = Seen::new(5);
        b.mark(1);
        b.mark(3);
        assert_eq!(a.merge(&b), 1);
        assert_eq!((a.count(), a.fraction()), (2, 0.4));
        assert_eq!(a.indices().collect::<Vec<_>>(), [1, 3]);
        a.clear();
        assert_eq!(a.count(), 0);
    }

    #[test]
    fn points_turn_with_the_chief_and_inspection_marks_what_the_camera_sees() {
        let mut pts = Points::new(100, 10.0);
        assert_eq!(pts.hill(), pts.body());
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
        pts.orient(&q);
        for (h, b) in pts.hill().iter().zip(pts.body()) {
            assert!((h - q * b).norm() < 1e-12);
        }
        let cam = Camera {
            half_fov_rad: 30f64.to_radians(),
            sphere_radius_m: 10.0,
        };
        let r = Vector3::new(50.0, 0.0, 0.0);
        let (at_chief, sun) = (-r.normalize(), Vector3::x());
        let mut seen = Seen::new(pts.len());
        let mut order = Vec::new();
        let new = pts.inspect(&mut seen, &cam, &r, &at_chief, &sun, |i| order.push(i));
        let expected: Vec<usize> = (0..pts.len())
            .filter(|&i| cam.sees(&pts.hill()[i], &r, &at_chief, &sun))
            .collect();
        assert!(new > 0 && new as usize == expected.len());
        assert_eq!(order, expected);
        // Seen once: the same view adds nothing.
        assert_eq!(pts.inspect(&mut seen, &cam, &r, &at_chief, &sun, |_| {}), 0);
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

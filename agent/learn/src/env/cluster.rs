//! The reference observation's "nearest cluster of uninspected points":
//! the lit points not yet seen are grouped by k-means with k = ⌈m/10⌉
//! (safe-autonomy-sims' `kmeans_find_nearest_cluster`), and the cluster
//! whose centre is nearest the deputy is the one reported, as a unit
//! vector from the chief's centre. It says *where on the chief* the
//! nearest unseen region is, i.e. which side to fly to.
//!
//! Here k-means is deterministic and stateless: centres seeded by
//! farthest-point traversal (Gonzalez 1985) from the point nearest the
//! deputy, then Lloyd (1982) iterations until no point changes cluster
//! (at most [`MAX_ITERATIONS`]). Clusters left empty are dropped.

use nalgebra::Vector3;

/// Points per cluster the cluster count is drawn from (k = ⌈m/10⌉).
pub const POINTS_PER_CLUSTER: usize = 10;
/// Lloyd iterations at most (the reference's `max_iter`).
pub const MAX_ITERATIONS: usize = 50;

/// Index of the centre nearest `x` (first on ties).
fn nearest(centres: &[Vector3<f64>], x: &Vector3<f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, c) in centres.iter().enumerate() {
        let d = (c - x).norm_squared();
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// k-means of `pts` with k = ⌈m/10⌉: the non-empty cluster centres, in
/// seeding order. Empty for no points.
pub fn kmeans(pts: &[Vector3<f64>], r_deputy: &Vector3<f64>) -> Vec<Vector3<f64>> {
    if pts.is_empty() {
        return Vec::new();
    }
    let k = pts.len().div_ceil(POINTS_PER_CLUSTER);
    // Farthest-point seeding from the point nearest the deputy.
    let mut centres = vec![pts[nearest(pts, r_deputy)]];
    let mut gap: Vec<f64> = pts
        .iter()
        .map(|p| (p - centres[0]).norm_squared())
        .collect();
    while centres.len() < k {
        let (far, d) = gap
            .iter()
            .enumerate()
            .fold((0, -1.0), |b, (i, &d)| if d > b.1 { (i, d) } else { b });
        if d <= 0.0 {
            break; // fewer distinct points than clusters
        }
        centres.push(pts[far]);
        for (g, p) in gap.iter_mut().zip(pts) {
            *g = g.min((p - pts[far]).norm_squared());
        }
    }
    // Lloyd: assign to the nearest centre, move each centre to its mean.
    let mut label = vec![usize::MAX; pts.len()];
    for _ in 0..MAX_ITERATIONS {
        let mut changed = false;
        for (l, p) in label.iter_mut().zip(pts) {
            let c = nearest(&centres, p);
            changed |= *l != c;
            *l = c;
        }
        let mut sum = vec![Vector3::zeros(); centres.len()];
        let mut count = vec![0usize; centres.len()];
        for (&l, p) in label.iter().zip(pts) {
            sum[l] += p;
            count[l] += 1;
        }
        for ((c, s), &n) in centres.iter_mut().zip(&sum).zip(&count) {
            if n > 0 {
                *c = s / n as f64;
            }
        }
        if !changed {
            break;
        }
    }
    let mut used = vec![false; centres.len()];
    for &l in &label {
        used[l] = true;
    }
    centres
        .into_iter()
        .zip(used)
        .filter_map(|(c, u)| u.then_some(c))
        .collect()
}

/// Unit vector from the chief's centre to the centre of the cluster of
/// `pts` (chief-centred, e.g. Hill's frame) nearest the deputy at
/// `r_deputy`; zeros when there are no points (or the centre is the
/// chief's own).
pub fn nearest_cluster_direction(pts: &[Vector3<f64>], r_deputy: &Vector3<f64>) -> Vector3<f64> {
    let centres = kmeans(pts, r_deputy);
    if centres.is_empty() {
        return Vector3::zeros();
    }
    let c = centres[nearest(&centres, r_deputy)];
    let n = c.norm();
    if n > 0.0 {
        c / n
    } else {
        Vector3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `count` points spread ±0.5 m about `centre`.
    fn blob(centre: Vector3<f64>, count: usize) -> Vec<Vector3<f64>> {
        (0..count)
            .map(|i| {
                let t = i as f64 / count as f64;
                centre + 0.5 * Vector3::new((7.0 * t).sin(), (11.0 * t).cos(), t - 0.5)
            })
            .collect()
    }

    #[test]
    fn no_points_no_direction_and_few_points_are_one_cluster_at_their_mean() {
        assert_eq!(
            nearest_cluster_direction(&[], &Vector3::x()),
            Vector3::zeros()
        );
        let pts = blob(Vector3::new(0.0, 8.0, 0.0), 10);
        let centres = kmeans(&pts, &Vector3::new(50.0, 0.0, 0.0));
        assert_eq!(centres.len(), 1);
        let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        assert!((centres[0] - mean).norm() < 1e-12);
        let d = nearest_cluster_direction(&pts, &Vector3::new(50.0, 0.0, 0.0));
        assert!((d - mean / mean.norm()).norm() < 1e-12 && (d.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_cluster_reported_is_the_one_nearest_the_deputy_seen_from_the_chief() {
        // Two groups of 10 on opposite sides (+y and −y), so k = 2.
        let plus = Vector3::new(1.0, 8.0, 0.0);
        let minus = Vector3::new(1.0, -8.0, 0.0);
        let mut pts = blob(plus, 10);
        pts.extend(blob(minus, 10));
        let toward = |c: Vector3<f64>| c / c.norm();
        let d = nearest_cluster_direction(&pts, &Vector3::new(60.0, 30.0, 0.0));
        assert!(d.dot(&toward(plus)) > 0.999, "{d}");
        let d = nearest_cluster_direction(&pts, &Vector3::new(60.0, -30.0, 0.0));
        assert!(d.dot(&toward(minus)) > 0.999, "{d}");
        // From the chief's centre, not from the deputy: a deputy far out
        // on +x sees the same +y cluster direction as one close in.
        let far = nearest_cluster_direction(&pts, &Vector3::new(400.0, 10.0, 0.0));
        assert!(far.dot(&toward(plus)) > 0.999, "{far}");
    }

    #[test]
    fn the_result_is_a_lloyd_fixed_point() {
        // Fibonacci points on a 10 m sphere: 100 points, 10 clusters.
        let pts = halo_physics::inspection::fibonacci_points(100, 10.0);
        let r = Vector3::new(30.0, -40.0, 20.0);
        let centres = kmeans(&pts, &r);
        assert_eq!(centres.len(), 10);
        // Every centre is the mean of the points nearest it.
        for (i, c) in centres.iter().enumerate() {
            let mine: Vec<_> = pts.iter().filter(|p| nearest(&centres, p) == i).collect();
            assert!(!mine.is_empty());
            let mean = mine.iter().copied().sum::<Vector3<f64>>() / mine.len() as f64;
            assert!((mean - c).norm() < 1e-9, "centre {i}: {c} vs {mean}");
        }
        // Deterministic.
        assert_eq!(centres, kmeans(&pts, &r));
    }
}

//! Seeded random streams and the random draws built on them.
//!
//! Two ways to draw a direction exist on purpose, each fixed by what was
//! seeded with it (shipped policies were trained on, and every published
//! figure comes from, exactly these streams): cube rejection
//! ([`unit_by_rejection`]) for the world's starts and the RTA benchmark,
//! and the z–φ method ([`unit_z_phi`]) for the training environments'
//! starts. Replacing one by the other would change every seeded start.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Mix a seed with a stream number (SplitMix64 finaliser), so that each
/// deputy's random stream is independent of join order.
// SplitMix64, Steele, Lea & Flood 2014.
pub fn stream_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform direction by rejection: draw the cube [−1, 1]³ from
/// `uniform` (one call per coordinate) until the point lies in the unit
/// ball and farther than `min_norm` from the centre, then normalise.
// Rejection sampling of the ball, Marsaglia 1972 ("Choosing a point from the surface of a sphere").
pub fn unit_by_rejection(mut uniform: impl FnMut() -> f64, min_norm: f64) -> Vector3<f64> {
    loop {
        let v = Vector3::new(uniform(), uniform(), uniform());
        let n = v.norm();
        if n > min_norm && n <= 1.0 {
            return v / n;
        }
    }
}

/// A uniform direction from `rng` by cube rejection (the world's draw).
pub fn random_unit(rng: &mut impl Rng) -> Vector3<f64> {
    unit_by_rejection(|| rng.random_range(-1.0..1.0), 1e-3)
}

/// A uniform direction by the z–φ method: z ~ U[−1, 1), φ ~ U[0, 2π)
/// (the training environments' draw).
// Archimedes' hat-box theorem: z of a uniform point on the sphere is uniform.
pub fn unit_z_phi(rng: &mut impl Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let rho = (1.0 - z * z).sqrt();
    Vector3::new(rho * phi.cos(), rho * phi.sin(), z)
}

/// Three independent N(0, σ²) draws; exactly zero (no draw) when σ = 0.
pub fn gauss3(rng: &mut impl Rng, sigma: f64) -> Vector3<f64> {
    if sigma == 0.0 {
        return Vector3::zeros();
    }
    Vector3::new(
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    ) * sigma
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn directions_are_unit_and_spread_over_the_sphere() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let draws: [fn(&mut ChaCha8Rng) -> Vector3<f64>; 2] = [random_unit, unit_z_phi];
        for draw in draws {
            let n = 20_000;
            let mut mean = Vector3::zeros();
            let mut zz = 0.0;
            for _ in 0..n {
                let u = draw(&mut rng);
                assert!((u.norm() - 1.0).abs() < 1e-12);
                mean += u;
                zz += u.z * u.z;
            }
            // Uniform on the sphere: zero mean, E[z²] = 1/3.
            assert!((mean / n as f64).norm() < 0.02, "{mean}");
            assert!((zz / n as f64 - 1.0 / 3.0).abs() < 0.01);
        }
    }

    #[test]
    fn streams_differ_and_zero_noise_draws_nothing() {
        assert_ne!(stream_seed(1, 1), stream_seed(1, 2));
        assert_ne!(stream_seed(1, 1), stream_seed(2, 1));
        let mut a = ChaCha8Rng::seed_from_u64(5);
        let mut b = a.clone();
        assert_eq!(gauss3(&mut a, 0.0), Vector3::zeros());
        assert_eq!(a.random::<u64>(), b.random::<u64>());
    }
}

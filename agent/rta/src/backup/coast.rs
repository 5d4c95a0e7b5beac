//! A coast predicted on CWH: the chief's and the neighbours' clearance
//! over one orbit, as a function of the parking orbit's centre offset.

use nalgebra::Vector3;

/// Neighbours' predicted coasting motion, to keep a parking orbit clear of
/// them: their free drift from the sensed state over one orbit, sampled.
#[derive(Debug, Clone)]
pub struct DriftTable {
    /// Position rows of Φ(t_k), t_k = k·T/K, k = 1..=K (T one orbit).
    rows: Vec<nalgebra::Matrix3x6<f64>>,
    /// t_k, s.
    t_s: Vec<f64>,
    n: f64,
    /// B_k: the own drift's response to the centre offset s (the position
    /// rows' ẋ column times n/2), the same for every coast; and
    /// max‖B_{k+1} − B_k‖.
    b: Vec<Vector3<f64>>,
    gb: f64,
}

/// Samples of one orbit the peer check uses (48 s apart at the reference n).
const DRIFT_SAMPLES: usize = 128;

/// Samples of one orbit [`coast_clearance_m`]'s table has (6 s apart at
/// the reference n: the bend allowed between samples is then under 0.2 m).
pub const FINE_DRIFT_SAMPLES: usize = 1024;

impl DriftTable {
    pub fn new(n: f64) -> Self {
        Self::with_samples(n, DRIFT_SAMPLES)
    }

    /// A table of `samples` evenly spaced over one orbit.
    pub fn with_samples(n: f64, samples: usize) -> Self {
        let phi: Vec<nalgebra::Matrix6<f64>> = sample_times(n, samples)
            .iter()
            .map(|&t| halo_physics::cwh::phi(n, t))
            .collect();
        Self::from_transitions(n, &phi)
    }

    /// How many samples of the orbit the table has.
    pub fn samples(&self) -> usize {
        self.t_s.len()
    }

    /// A table from transition matrices `phi[k]` over t_k = (k+1)·T/K, T
    /// one orbit at `n` and K = `phi.len()`: the truth's
    /// ([`halo_physics::orbit::hill_stm_samples`]) where it is not CWH.
    pub fn from_transitions(n: f64, phi: &[nalgebra::Matrix6<f64>]) -> Self {
        let t_s = sample_times(n, phi.len());
        let rows: Vec<nalgebra::Matrix3x6<f64>> = phi
            .iter()
            .map(|p| p.fixed_rows::<3>(0).into_owned())
            .collect();
        let b: Vec<Vector3<f64>> = rows.iter().map(|m| m.column(3) * (n / 2.0)).collect();
        let gb = largest_step(&b);
        Self {
            rows,
            t_s,
            n,
            b,
            gb,
        }
    }
}

/// t_k = k·T/K, k = 1..=K, over one orbit T at `n`, s.
fn sample_times(n: f64, samples: usize) -> Vec<f64> {
    let period = std::f64::consts::TAU / n;
    (1..=samples)
        .map(|k| k as f64 * period / samples as f64)
        .collect()
}

/// max‖v_{k+1} − v_k‖ (0 for fewer than two): one square root, of the
/// largest square (the root is monotone, so the same figure).
fn largest_step(v: &[Vector3<f64>]) -> f64 {
    v.windows(2)
        .map(|w| (w[1] - w[0]).norm_squared())
        .fold(0.0, f64::max)
        .sqrt()
}

/// A body assumed to coast: position, velocity (Hill, m, m/s).
pub type Coasting = (Vector3<f64>, Vector3<f64>);

/// For each neighbour, the relative position at each sample as a function
/// of the parking orbit's centre offset s: d_k(s) = A_k + B_k·s (the own
/// free drift is linear in the initial ẋ = n·s/2; B_k is the table's).
pub struct PeerDrift<'t> {
    pairs: Vec<PairDrift>,
    table: &'t DriftTable,
    clear_m: f64,
}

/// One neighbour: A_k and a bound on its move between samples,
/// max‖A_{k+1} − A_k‖.
struct PairDrift {
    a: Vec<Vector3<f64>>,
    ga: f64,
}

impl<'t> PeerDrift<'t> {
    /// The own coast from `r` with velocity (n·s/2, v_y, v_z) (v_x is the
    /// search's: give v_y = −2n·x for a closed orbit, or the deputy's own
    /// for its motion as it is), against each of `peers` coasting.
    pub fn new(
        t: &'t DriftTable,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
        peers: &[Coasting],
        clear_m: f64,
    ) -> Self {
        let own0 = nalgebra::Vector6::new(r[0], r[1], r[2], 0.0, v[1], v[2]);
        let pairs = peers
            .iter()
            .map(|(rp, vp)| {
                let rel0 = own0 - halo_physics::cwh::state6(rp, vp);
                let a: Vec<Vector3<f64>> = t.rows.iter().map(|m| m * rel0).collect();
                let ga = largest_step(&a);
                PairDrift { a, ga }
            })
            .collect();
        Self {
            pairs,
            table: t,
            clear_m,
        }
    }

    /// Does the orbit with centre offset `s` keep `clear_m + extra_m` from
    /// every coasting neighbour over the next orbit? (Each sample's distance
    /// must beat the clearance by half the largest move between samples, so
    /// no pass between samples is missed; the path between samples bends by
    /// under 0.1 m at 48 s spacing.)
    pub fn clears(&self, s: f64, extra_m: f64) -> bool {
        self.pairs.iter().all(|PairDrift { a, ga }| {
            // Between samples d moves at most ga + gb·|s|: a sample must beat
            // the clearance by half of that.
            let need = self.clear_m + extra_m + 0.5 * (ga + self.table.gb * s.abs());
            let need2 = need * need;
            a.iter()
                .zip(&self.table.b)
                .all(|(ak, bk)| (ak + bk * s).norm_squared() >= need2)
        })
    }

    /// The worst shortfall of the orbit with centre offset `s` over the next
    /// orbit: min over neighbours and samples of distance − (clearance + half
    /// the move between samples), m (negative: it comes that much too close;
    /// +∞ with no neighbour).
    pub fn margin(&self, s: f64) -> f64 {
        self.margin_of_first(s, 1, usize::MAX)
    }

    /// [`Self::margin`] from every [`COARSE_STRIDE`]-th sample only (a
    /// cheaper ranking for a coarse search; not a check).
    pub(super) fn coarse_margin(&self, s: f64) -> f64 {
        self.margin_of_first(s, COARSE_STRIDE, usize::MAX)
    }

    /// [`Self::margin`] from every `stride`-th of the first `samples`
    /// samples.
    fn margin_of_first(&self, s: f64, stride: usize, samples: usize) -> f64 {
        self.pairs
            .iter()
            .map(|PairDrift { a, ga }| {
                let need = self.clear_m + 0.5 * (ga + self.table.gb * s.abs());
                let d2 = a
                    .iter()
                    .zip(&self.table.b)
                    .take(samples)
                    .step_by(stride)
                    .map(|(ak, bk)| (ak + bk * s).norm_squared())
                    .fold(f64::INFINITY, f64::min);
                d2.sqrt() - need
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// The coarse search of the widest orbit ranks orbits on every 8th sample
/// of the one-orbit coast (382 s apart); the pattern search from the best
/// of them, and the final choice, use every sample.
const COARSE_STRIDE: usize = 8;

/// The least distance from the chief, m, that the CWH coast from the
/// deputy's position with velocity `v` keeps over the next orbit, and over
/// its first `horizon_s`, less half the largest move between samples
/// (`table`: one of [`FINE_DRIFT_SAMPLES`] for a tight figure).
pub fn coast_clearance_m(
    table: &DriftTable,
    r_hill_m: &Vector3<f64>,
    v_hill_mps: &Vector3<f64>,
    horizon_s: f64,
) -> (f64, f64) {
    let chief = [(Vector3::zeros(), Vector3::zeros())];
    let c = PeerDrift::new(table, r_hill_m, v_hill_mps, &chief, 0.0);
    let sc = 2.0 * v_hill_mps[0] / table.n;
    let first = table
        .t_s
        .iter()
        .take_while(|t| **t <= horizon_s)
        .count()
        .max(1);
    (c.margin(sc), c.margin_of_first(sc, 1, first))
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_physics::constants::MEAN_MOTION_RADPS;
    use halo_physics::cwh::{free_drift, state6};

    #[test]
    fn the_coast_clearance_is_the_closest_approach_of_the_cwh_coast_less_the_sample_step() {
        // Against the closed-form CWH coast sampled 40× finer: the figure
        // never exceeds the true closest approach, and is within the bend
        // allowance (half the move between the table's samples) of it; the
        // first-120 s figure likewise against that window alone.
        let n = MEAN_MOTION_RADPS;
        let table = DriftTable::with_samples(n, FINE_DRIFT_SAMPLES);
        let period = std::f64::consts::TAU / n;
        for (r, v) in [
            ([0.0, 40.0, 0.0], [n * 20.0, 1.5e-3, 0.0]),
            ([3.48, 14.48, 4.31], [0.0025, 0.0067, -0.02]),
            ([-30.0, 5.0, 10.0], [0.01, 0.06, -0.004]),
        ] {
            let (r, v) = (Vector3::from(r), Vector3::from(v));
            let (orbit, soon) = coast_clearance_m(&table, &r, &v, 120.0);
            let x0 = state6(&r, &v);
            let closest = |t_max: f64| {
                (0..=40 * FINE_DRIFT_SAMPLES)
                    .map(|k| k as f64 * period / (40 * FINE_DRIFT_SAMPLES) as f64)
                    // (The table's first sample is one step in.)
                    .filter(|t| *t >= period / FINE_DRIFT_SAMPLES as f64 && *t <= t_max)
                    .map(|t| free_drift(n, &x0, t).fixed_rows::<3>(0).norm())
                    .fold(f64::INFINITY, f64::min)
            };
            let (true_orbit, true_soon) = (closest(period), closest(120.0));
            assert!(orbit <= true_orbit + 1e-9, "{orbit} vs {true_orbit}");
            assert!(orbit > true_orbit - 0.5, "{orbit} vs {true_orbit}");
            assert!(
                soon <= true_soon + 1e-9 && soon > true_soon - 0.5,
                "{soon} vs {true_soon}"
            );
        }
    }
}

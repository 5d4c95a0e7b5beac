//! Metrics that tell controllers apart: the milestones of a mission
//! (time and fleet Δv to 95 % and 99 % coverage, coverage at fixed
//! times, Δv per deputy), and paired comparisons of two evaluations on
//! the same seeds (the sign test); and the summary statistics (median,
//! interquartile mean, percentile).

use serde::{Deserialize, Serialize};

/// Mission times the fleet's coverage is sampled at, s.
pub const COVERAGE_AT_S: [f64; 4] = [1000.0, 2000.0, 3000.0, 6000.0];

/// When an evaluation episode ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Until {
    /// At the coverage target (`mission.end_on_coverage`), or the time limit.
    #[default]
    Coverage,
    /// At the time limit (`mission.max_time_s`) only: every controller flies
    /// the same time, so coverage at the end separates them.
    Time,
}

/// The milestones of one mission, tracked tick by tick.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Milestones {
    pub time_to_95_s: Option<f64>,
    pub time_to_99_s: Option<f64>,
    /// The fleet's total Δv when it first reached 95 % / 99 %, m/s.
    pub delta_v_to_95_mps: Option<f64>,
    pub delta_v_to_99_mps: Option<f64>,
    /// The fleet's coverage at each of [`COVERAGE_AT_S`] (none: the
    /// mission ended before).
    pub coverage_at: Vec<Option<f64>>,
}

impl Milestones {
    pub fn new() -> Self {
        Self {
            coverage_at: vec![None; COVERAGE_AT_S.len()],
            ..Default::default()
        }
    }

    /// After a tick ending at `t_s`, with fleet coverage `coverage` and
    /// fleet Δv `delta_v_mps` so far.
    pub fn observe(&mut self, t_s: f64, dt_s: f64, coverage: f64, delta_v_mps: f64) {
        for (level, t, dv) in [
            (0.95, &mut self.time_to_95_s, &mut self.delta_v_to_95_mps),
            (0.99, &mut self.time_to_99_s, &mut self.delta_v_to_99_mps),
        ] {
            if t.is_none() && coverage >= level {
                *t = Some(t_s);
                *dv = Some(delta_v_mps);
            }
        }
        for (slot, &at) in self.coverage_at.iter_mut().zip(&COVERAGE_AT_S) {
            // The tick that ends at the sample time (within half a tick).
            if slot.is_none() && t_s + 0.5 * dt_s >= at {
                *slot = Some(coverage);
            }
        }
    }
}

/// Two-sided exact sign test: the probability, under "neither is better"
/// (each non-tied pair a fair coin), of a split at least as uneven as
/// `wins` to `losses` (Conover, Practical Nonparametric Statistics, §3.4).
pub fn sign_test_p(wins: u64, losses: u64) -> f64 {
    let n = wins + losses;
    if n == 0 {
        return 1.0;
    }
    let k = wins.min(losses);
    // P(X ≤ k), X ~ Binomial(n, 1/2), summed in logs: ln C(n, i) − n ln 2.
    let ln2n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0f64; // ln C(n, 0)
    let mut tail = 0.0f64;
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_c - ln2n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// One metric compared pair by pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    pub metric: String,
    /// Seeds where both have the metric.
    pub pairs: u64,
    /// Seeds where A is better (lower), worse, equal.
    pub a_better: u64,
    pub b_better: u64,
    pub ties: u64,
    /// Median of A − B over the pairs.
    pub median_difference: f64,
    pub sign_test_p: f64,
}

/// Interquartile mean: the mean of the middle 50 % (Agarwal et al. 2021).
pub fn iqm(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let (lo, hi) = (n / 4, n - n / 4);
    let mid = &v[lo..hi.max(lo + 1)];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// Nearest-rank percentile, p in [0, 100].
pub fn percentile(xs: &[f64], p: f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((p / 100.0) * v.len() as f64).ceil() as usize;
    v[k.clamp(1, v.len()) - 1]
}

/// The median of `v` (the mean of the middle two for an even count; NaN
/// when empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Compare `a` and `b` (one value per seed, `None` where the episode has
/// none) where lower is better.
pub fn paired(metric: &str, a: &[Option<f64>], b: &[Option<f64>]) -> Paired {
    let (mut wa, mut wb, mut ties) = (0, 0, 0);
    let mut diffs = Vec::new();
    for (x, y) in a.iter().zip(b) {
        let (Some(x), Some(y)) = (x, y) else { continue };
        diffs.push(x - y);
        match x.total_cmp(y) {
            std::cmp::Ordering::Less => wa += 1,
            std::cmp::Ordering::Greater => wb += 1,
            std::cmp::Ordering::Equal => ties += 1,
        }
    }
    let median = median(diffs.clone());
    Paired {
        metric: metric.into(),
        pairs: diffs.len() as u64,
        a_better: wa,
        b_better: wb,
        ties,
        median_difference: median,
        sign_test_p: sign_test_p(wa, wb),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_and_percentile_match_hand_computed_values() {
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0];
        // Middle 50 %: 2, 3, 4, 5.
        assert_eq!(iqm(&xs), 3.5);
        assert_eq!(percentile(&xs, 90.0), 100.0);
        assert_eq!(percentile(&xs, 50.0), 3.0);
        assert_eq!(iqm(&[0.7]), 0.7);
    }

    #[test]
    fn the_sign_test_matches_the_binomial_by_hand() {
        // 10 of 10: 2 · 2⁻¹⁰.
        assert!((sign_test_p(10, 0) - 2.0 / 1024.0).abs() < 1e-15);
        // 8 to 2: 2 · (1 + 10 + 45) / 1024.
        assert!((sign_test_p(8, 2) - 112.0 / 1024.0).abs() < 1e-15);
        // Even splits and nothing to compare: no evidence either way.
        assert_eq!(sign_test_p(5, 5), 1.0);
        assert_eq!(sign_test_p(0, 0), 1.0);
        // Symmetric, and fine for large n (60 to 40 of 100: p ≈ 0.0569).
        assert_eq!(sign_test_p(3, 9), sign_test_p(9, 3));
        assert!(
            (sign_test_p(60, 40) - 0.056_887).abs() < 1e-5,
            "{}",
            sign_test_p(60, 40)
        );
    }

    #[test]
    fn pairs_count_wins_losses_and_ties_only_where_both_have_the_metric() {
        let a = [Some(1.0), Some(2.0), None, Some(3.0), Some(5.0)];
        let b = [Some(2.0), Some(2.0), Some(1.0), Some(1.0), None];
        let p = paired("dv", &a, &b);
        assert_eq!((p.pairs, p.a_better, p.b_better, p.ties), (3, 1, 1, 1));
        assert_eq!(p.median_difference, 0.0);
        assert_eq!(p.sign_test_p, 1.0);
    }

    #[test]
    fn milestones_record_the_first_crossing_and_the_coverage_at_each_time() {
        let mut m = Milestones::new();
        for t in 1..=2500 {
            let t = t as f64;
            m.observe(t, 1.0, (t / 2000.0).min(1.0), 0.001 * t);
        }
        assert_eq!(m.time_to_95_s, Some(1900.0));
        assert_eq!(m.time_to_99_s, Some(1980.0));
        assert!((m.delta_v_to_95_mps.unwrap() - 1.9).abs() < 1e-12);
        assert_eq!(m.coverage_at, vec![Some(0.5), Some(1.0), None, None]);
    }
}

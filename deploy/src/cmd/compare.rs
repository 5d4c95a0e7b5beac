//! `halo compare A B`: two evaluations on the same seeds (`halo eval
//! --per-episode`), compared seed by seed with the sign test.

use anyhow::Context;
use clap::Args;
use halo_learn::eval::EpisodeOutcome;
use halo_learn::metrics::{paired, Paired, COVERAGE_AT_S};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
halo eval --policy balanced --until time --episodes 100 --per-episode balanced.jsonl\n  \
halo eval --controller nmt  --until time --episodes 100 --per-episode nmt.jsonl\n  \
halo compare balanced.jsonl nmt.jsonl\n  halo compare balanced.jsonl nmt.jsonl --json\n\n\
Each metric is compared on the seeds both files have it for (lower is better; coverage: higher). \
p is the two-sided exact sign test's; ties are left out of it. Exit status 2 when the files share no seed.")]
pub struct CompareArgs {
    /// Per-episode outcomes of A (`halo eval --per-episode`).
    pub a: PathBuf,
    /// Per-episode outcomes of B, on the same seeds.
    pub b: PathBuf,
    #[arg(long)]
    pub json: bool,
}

/// The outcomes in a `halo eval --per-episode` file, by seed.
pub fn read(path: &Path) -> anyhow::Result<BTreeMap<u64, EpisodeOutcome>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = BTreeMap::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let o: EpisodeOutcome = serde_json::from_str(line).with_context(|| {
            format!(
                "{} line {}: not an episode outcome of `halo eval --per-episode`",
                path.display(),
                i + 1
            )
        })?;
        out.insert(o.seed, o);
    }
    Ok(out)
}

/// Every metric of A against B on the seeds both have.
pub fn compare(
    a: &BTreeMap<u64, EpisodeOutcome>,
    b: &BTreeMap<u64, EpisodeOutcome>,
) -> Vec<Paired> {
    let seeds: Vec<u64> = a.keys().filter(|s| b.contains_key(s)).copied().collect();
    let col = |f: &dyn Fn(&EpisodeOutcome) -> Option<f64>| -> (Vec<Option<f64>>, Vec<Option<f64>>) {
        (
            seeds.iter().map(|s| f(&a[s])).collect(),
            seeds.iter().map(|s| f(&b[s])).collect(),
        )
    };
    let mut rows = Vec::new();
    let mut push = |name: &str, f: &dyn Fn(&EpisodeOutcome) -> Option<f64>| {
        let (x, y) = col(f);
        rows.push(paired(name, &x, &y));
    };
    push("fleet Δv, m/s", &|o| Some(o.delta_v_mps));
    push("time to 95 %, s", &|o| o.milestones.time_to_95_s);
    push("time to 99 %, s", &|o| o.milestones.time_to_99_s);
    push("Δv to 95 %, m/s", &|o| o.milestones.delta_v_to_95_mps);
    push("Δv to 99 %, m/s", &|o| o.milestones.delta_v_to_99_mps);
    for (i, t) in COVERAGE_AT_S.iter().enumerate() {
        // Higher is better: compared as the coverage missing.
        push(&format!("coverage missing at {t:.0} s"), &|o| {
            o.milestones
                .coverage_at
                .get(i)
                .copied()
                .flatten()
                .map(|c| 1.0 - c)
        });
    }
    push("RTA interventions per deputy", &|o| {
        Some(o.rta_interventions)
    });
    rows
}

pub fn run(c: CompareArgs) -> anyhow::Result<ExitCode> {
    let (a, b) = (read(&c.a)?, read(&c.b)?);
    let rows = compare(&a, &b);
    let shared = a.keys().filter(|s| b.contains_key(s)).count();
    if shared == 0 {
        eprintln!(
            "error: {} and {} share no seed: evaluate both with the same --seed and --episodes",
            c.a.display(),
            c.b.display()
        );
        return Ok(ExitCode::from(2));
    }
    if c.json {
        println!(
            "{}",
            serde_json::json!({ "a": c.a, "b": c.b, "seeds": shared, "metrics": rows })
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "A = {}, B = {}: {shared} seeds in both",
        c.a.display(),
        c.b.display()
    );
    println!(
        "{:<30} {:>5} {:>6} {:>6} {:>5} {:>12} {:>9}",
        "metric (lower is better)", "pairs", "A", "B", "ties", "median A−B", "sign p"
    );
    for r in &rows {
        if r.pairs == 0 {
            println!("{:<30} {:>5}   (no seed has it in both)", r.metric, 0);
            continue;
        }
        println!(
            "{:<30} {:>5} {:>6} {:>6} {:>5} {:>12.4} {:>9.3e}",
            r.metric, r.pairs, r.a_better, r.b_better, r.ties, r.median_difference, r.sign_test_p
        );
    }
    println!("A, B: seeds where it is better; p: two-sided exact sign test (ties left out).");
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_learn::metrics::Milestones;

    fn outcome(seed: u64, dv: f64, t95: Option<f64>) -> EpisodeOutcome {
        EpisodeOutcome {
            seed,
            success: true,
            coverage: 1.0,
            delta_v_mps: dv,
            milestones: Milestones {
                time_to_95_s: t95,
                ..Milestones::new()
            },
            delta_v_per_deputy_mps: vec![dv],
            crashes: 0,
            crash_radius_entries: 0,
            collisions: 0,
            violations: 0,
            rta_violations: 0,
            rta_interventions: 0.0,
            sim_time_s: 100.0,
        }
    }

    #[test]
    fn seeds_are_paired_by_number_and_a_metric_only_one_side_has_is_left_out() {
        let a: BTreeMap<u64, EpisodeOutcome> = [
            (1, outcome(1, 1.0, Some(10.0))),
            (2, outcome(2, 1.0, None)),
            (3, outcome(3, 3.0, Some(5.0))),
        ]
        .into();
        let b: BTreeMap<u64, EpisodeOutcome> = [
            (1, outcome(1, 2.0, Some(20.0))),
            (2, outcome(2, 2.0, Some(1.0))),
            (9, outcome(9, 0.0, Some(0.0))),
        ]
        .into();
        let rows = compare(&a, &b);
        let dv = &rows[0];
        assert_eq!(
            (dv.pairs, dv.a_better, dv.b_better),
            (2, 2, 0),
            "seeds 1 and 2 only"
        );
        let t95 = &rows[1];
        assert_eq!(
            (t95.pairs, t95.a_better),
            (1, 1),
            "seed 2: A never reached 95 %"
        );
        // A round trip through the per-episode file format.
        let line = serde_json::to_string(&a[&1]).unwrap();
        let back: EpisodeOutcome = serde_json::from_str(&line).unwrap();
        assert_eq!(back.milestones, a[&1].milestones);
    }
}

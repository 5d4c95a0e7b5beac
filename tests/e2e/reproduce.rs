//! The shipped policies are reproducible from this checkout: replaying the
//! first rows of each network's recorded training command gives its
//! committed training log, value for value (`halo policies --verify`). A
//! change that alters any training (environment, reward, learner, the
//! flight software a planner flies) fails here the day it lands.

use crate::harness::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Every shipped set and the networks it trains itself (fuel-saver flies
/// balanced's NNCS, verified under balanced).
const SHIPPED: [(&str, &[&str]); 6] = [
    ("balanced", &["nncs", "planner"]),
    ("fast", &["nncs", "planner"]),
    ("fuel-saver", &["planner"]),
    ("docking", &["docking"]),
    ("ppo-inspection", &["inspection"]),
    ("ppo-inspection-6dof", &["inspection-6dof"]),
];

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .map(|p| p.join("models"))
        .find(|m| m.join("balanced").is_dir())
        .expect("the checkout's models/ folder")
}

fn verify(dir: &Path, name: &str, sets: &[String]) -> (bool, serde_json::Value, String) {
    let mut args = vec!["policies", "--verify", "--rows", "3", "--json"];
    args.extend(sets.iter().map(String::as_str));
    let mut p = Proc::spawn(name, &args, None, &dir.join(format!("{name}.out")));
    let ok = p.wait(Duration::from_secs(600)).success();
    let out = p.output();
    (ok, last_json(&out), out)
}

#[test]
fn every_shipped_training_replays_its_committed_log() {
    let dir = test_dir("reproduce");
    let m = models();
    let sets: Vec<String> = SHIPPED
        .iter()
        .map(|(s, _)| m.join(s).display().to_string())
        .collect();
    let (ok, v, out) = verify(&dir, "verify", &sets);
    for (set, nets) in SHIPPED {
        for net in nets {
            let row = v["networks"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["set"] == set && r["network"] == *net)
                .unwrap_or_else(|| panic!("{set}/{net} not verified:\n{out}"));
            assert_eq!(row["identical"], true, "{set}/{net}: {row}");
            assert_eq!(row["rows"], 3, "{set}/{net}: {row}");
        }
    }
    let replayed = v["networks"].as_array().unwrap().len();
    assert_eq!(replayed, 8, "every network, once: {out}");
    assert!(ok && v["ok"] == true, "{out}");
}

#[test]
fn a_log_that_training_does_not_reproduce_is_named_with_its_row() {
    let dir = test_dir("reproduce-tampered");
    let set = dir.join("docking");
    std::fs::create_dir_all(&set).unwrap();
    for f in ["manifest.json", "weights.safetensors", "train-docking.csv"] {
        std::fs::copy(models().join("docking").join(f), set.join(f)).unwrap();
    }
    // Change the second row's return in its last digit.
    let log = set.join("train-docking.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cols: Vec<String> = lines[2].split(',').map(String::from).collect();
    let r: f64 = cols[2].parse().unwrap();
    cols[2] = (r + 1e-9).to_string();
    lines[2] = cols.join(",");
    std::fs::write(&log, lines.join("\n") + "\n").unwrap();
    let (ok, v, out) = verify(&dir, "verify", &[set.display().to_string()]);
    assert!(!ok, "a tampered log passed:\n{out}");
    assert_eq!(v["ok"], false);
    let row = &v["networks"][0];
    assert_eq!(row["identical"], false, "{row}");
    assert_eq!(row["first_difference"]["row"], 2, "{row}");
}

//! The safety tooling's command line: plant-bus credentials and the
//! Monte Carlo.

use crate::harness::*;

#[test]
fn plant_keys_are_private_files_and_bad_ones_are_refused_by_name() {
    use std::os::unix::fs::PermissionsExt;
    let dir = test_dir("keys");
    let out = dir.join("k");
    let (ok, text) = run(
        &dir,
        "keys",
        &[
            "keys",
            "--out",
            out.to_str().unwrap(),
            "--agents",
            "2",
            "--json",
        ],
    );
    assert!(ok, "{text}");
    let v = last_json(&text);
    assert_eq!(v["keys"].as_array().unwrap().len(), 2, "{v}");
    for f in ["plant-secret", "plant-key-1", "plant-key-2"] {
        let meta = std::fs::metadata(out.join(f)).unwrap();
        assert_eq!(meta.permissions().mode() & 0o777, 0o600, "{f}");
        assert_eq!(
            std::fs::read_to_string(out.join(f)).unwrap().trim().len(),
            64,
            "{f}"
        );
    }
    let bad = dir.join("bad-secret");
    std::fs::write(&bad, "not hex\n").unwrap();
    refused(
        &dir,
        "bad-secret",
        &["dynamics", "--plant-secret-file", bad.to_str().unwrap()],
        "bad plant-bus secret",
    );
    refused(
        &dir,
        "missing-key",
        &[
            "agent",
            "--id",
            "1",
            "--plant-key-file",
            dir.join("nope").to_str().unwrap(),
        ],
        "cannot read",
    );
    let bad_dir = dir.join("empty");
    std::fs::create_dir_all(&bad_dir).unwrap();
    refused(
        &dir,
        "up-no-secret",
        &["up", "--plant-keys", bad_dir.to_str().unwrap()],
        "plant-secret",
    );
}

#[test]
fn montecarlo_prints_its_table_and_refuses_bad_input() {
    let dir = test_dir("montecarlo");
    let (ok, out) = run(
        &dir,
        "mc",
        &[
            "montecarlo",
            "--episodes",
            "3",
            "--active-s",
            "300",
            "--coast-s",
            "200",
            "--baseline-only",
            "--json",
        ],
    );
    assert!(ok, "{out}");
    let v = last_json(&out);
    assert_eq!(v["episodes"], 3, "{v}");
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows[0]["factor"], "all");
    assert_eq!(rows[0]["episodes"], 3);
    assert_eq!(rows[0]["hard_breaches"], 0, "{v}");
    assert!(rows.iter().any(|r| r["factor"] == "others = baseline"));
    let (ok, out) = run(
        &dir,
        "mc-human",
        &[
            "montecarlo",
            "--episodes",
            "1",
            "--active-s",
            "100",
            "--coast-s",
            "0",
            "--baseline-only",
        ],
    );
    assert!(ok && out.contains("closest approach"), "{out}");
    refused(
        &dir,
        "mc-zero",
        &["montecarlo", "--episodes", "0"],
        "--episodes must be ≥ 1",
    );
    refused(
        &dir,
        "mc-neg",
        &["montecarlo", "--active-s=-5"],
        "--active-s must be",
    );
}

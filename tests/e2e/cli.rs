//! Bad input gets clear errors, not panics.

use crate::harness::*;
use std::time::Duration;

fn run(dir: &std::path::Path, name: &str, args: &[&str]) -> (bool, String) {
    let mut p = Proc::spawn(name, args, None, &dir.join(format!("{name}.out")));
    let ok = p.wait(Duration::from_secs(60)).success();
    (ok, p.output())
}

#[test]
fn bad_scenarios_and_flags_are_rejected_with_the_field_named() {
    let dir = test_dir("cli");
    let bad = scenario(&dir, "[mission]\ndt_s = -2.0\n");
    let (ok, out) = run(
        &dir,
        "bad-range",
        &[
            "up",
            "--scenario",
            bad.to_str().unwrap(),
            "--out",
            dir.join("x").to_str().unwrap(),
        ],
    );
    assert!(!ok);
    assert!(out.contains("mission.dt_s"), "{out}");
    assert!(!out.contains("panicked"), "{out}");

    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "[chief]\ntumbel = \"spin\"\n").unwrap();
    let (ok, out) = run(
        &dir,
        "unknown-key",
        &["scenario", "check", unknown.to_str().unwrap()],
    );
    assert!(!ok);
    assert!(out.contains("tumbel"), "{out}");

    let (ok, out) = run(&dir, "bad-clock", &["up", "--clock", "fast"]);
    assert!(!ok);
    assert!(out.contains("lockstep"), "{out}");

    let (ok, out) = run(
        &dir,
        "missing",
        &["up", "--scenario", "/nonexistent/x.toml"],
    );
    assert!(!ok);
    assert!(out.contains("/nonexistent/x.toml"), "{out}");

    let (ok, out) = run(&dir, "bad-factor", &["up", "--clock", "realtime:-3"]);
    assert!(!ok);
    assert!(out.contains("factor"), "{out}");
}

#[test]
fn default_scenario_prints_and_checks() {
    let dir = test_dir("scenario-cmd");
    let (ok, out) = run(&dir, "default", &["scenario", "default"]);
    assert!(ok);
    assert!(out.contains("[mission]") && out.contains("coverage_target"));
    let f = dir.join("default.toml");
    std::fs::write(&f, &out).unwrap();
    let (ok, out) = run(&dir, "check", &["scenario", "check", f.to_str().unwrap()]);
    assert!(ok, "{out}");
}

#[test]
fn help_teaches_the_roles() {
    let dir = test_dir("help");
    let (ok, out) = run(&dir, "help", &["--help"]);
    assert!(ok);
    for word in ["up", "dynamics", "agent", "ground", "bench", "scenario"] {
        assert!(out.contains(word), "--help lacks {word}: {out}");
    }
    let (ok, out) = run(&dir, "up-help", &["up", "--help"]);
    assert!(ok);
    for flag in [
        "--agents",
        "--clock",
        "--controller",
        "--max-time",
        "--seed",
        "--out",
        "--tumble",
        "--scenario",
    ] {
        assert!(out.contains(flag), "up --help lacks {flag}");
    }
}

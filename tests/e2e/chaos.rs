//! `halo chaos`: the CI subset of the fault matrix passes its invariants,
//! and a row that breaks one makes the run fail.

use crate::harness::*;

#[test]
fn the_ci_subset_of_the_fault_matrix_holds_every_invariant() {
    // Each row in its own network namespace, packet loss by iptables: root.
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!(
            "skipped: the chaos rows need root (network namespaces, iptables); CI runs as root"
        );
        return;
    }
    let dir = test_dir("chaos-ci");
    let out = dir.join("runs");
    // Five missions of 12 s of wall time each, one after the other.
    let mut p = Proc::spawn(
        "chaos",
        &[
            "chaos",
            "--subset",
            "ci",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
        &dir.join("chaos.out"),
    );
    let ok = p.wait(LONG).success();
    let text = p.output();
    let v = last_json(&text);
    assert!(ok, "{text}");
    assert_eq!(v["ok"], true, "{v}");
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 7, "{v}");
    for r in rows {
        assert_eq!(r["ok"], true, "{r}");
        assert_eq!(r["collisions"], 0);
        assert_eq!(r["hard_breaches"], 0);
        assert_eq!(r["records_missing"], 0);
        assert_eq!(r["commands_lost"], 0, "{r}");
        assert_eq!(r["commands_duplicated"], 0, "{r}");
        assert_eq!(r["commands_misreported"], 0, "{r}");
    }
    // The station restarted with commands in flight: all three answered.
    let restart = rows
        .iter()
        .find(|r| r["name"] == "ground restarted, commands in flight")
        .unwrap();
    assert_eq!(
        (&restart["faults"], &restart["commands"]),
        (&2.into(), &3.into()),
        "{restart}"
    );
    let s = read_json(&std::path::Path::new(restart["run"].as_str().unwrap()).join("summary.json"));
    for c in s["commands"].as_array().unwrap() {
        assert_eq!(c["status"], "applied", "{c}");
    }
    // The dynamics server restarted and resumed: the mission ran to its end.
    let dynamics = rows
        .iter()
        .find(|r| r["name"] == "dynamics server restarted")
        .unwrap();
    let s =
        read_json(&std::path::Path::new(dynamics["run"].as_str().unwrap()).join("summary.json"));
    assert_eq!(s["end_reason"], "max-time", "{s}");
    assert_eq!(s["steps"], 2400, "{s}");
    // Random loss acts (TCP resends, the crosslink flaps degraded) and
    // loses nothing.
    let lossy = rows
        .iter()
        .find(|r| r["name"] == "crosslink random loss 50 %")
        .unwrap();
    let s = read_json(&std::path::Path::new(lossy["run"].as_str().unwrap()).join("summary.json"));
    let degraded = s["links"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["link"] == "crosslink")
        .flat_map(|l| l["transitions"].as_array().unwrap().iter())
        .any(|t| t["to"] == "degraded");
    assert!(
        degraded,
        "50 % loss left every crosslink nominal: {}",
        s["links"]
    );
    // Link cuts are detected (both ends) and healed, with numbers.
    let cut = rows
        .iter()
        .find(|r| r["name"] == "crosslink black-hole")
        .unwrap();
    let d = cut["detection_s"][0].as_f64().expect("detected");
    assert!((1.9..3.1).contains(&d), "{cut}");
    assert!(
        cut["recovery_s"][0].as_f64().expect("recovered") < 3.0,
        "{cut}"
    );
}

#[test]
fn a_row_that_breaks_an_invariant_fails_the_run_and_says_why() {
    // A fault on a deputy the fleet does not have cannot be applied: the
    // matrix is refused before anything flies, naming the row.
    let dir = test_dir("chaos-bad");
    let m = dir.join("m.toml");
    std::fs::write(
        &m,
        "[base.agents]\ncount = 2\n[[row]]\nname = \"nobody\"\nfaults = [{ target = \"deputy:5\", kind = \"stop\", at_s = 10.0, for_s = 10.0 }]\n",
    )
    .unwrap();
    refused(
        &dir,
        "chaos-bad",
        &["chaos", "--matrix", m.to_str().unwrap()],
        "no deputy 5 in a fleet of 2",
    );
    let m2 = dir.join("m2.toml");
    std::fs::write(&m2, "[[row]]\nname = \"x\"\nfautls = []\n").unwrap();
    refused(
        &dir,
        "chaos-typo",
        &["chaos", "--matrix", m2.to_str().unwrap()],
        "not a chaos matrix",
    );
}

//! The flat comparison policies train on the reference environments and
//! evaluate there; the flags that shape their learner are checked first.

use crate::cli::assert_eval_metrics;
use crate::harness::*;

#[test]
fn flat_policies_train_on_the_reference_environments_and_evaluate_there() {
    let dir = test_dir("flat");
    let out_dir = dir.join("f6");
    let p = out_dir.to_str().unwrap();
    let train = [
        "train",
        "--task",
        "inspection-6dof",
        "--algo",
        "ppo",
        "--steps",
        "2048",
        "--rta",
        "inspection-1v1",
        "--ppo",
        "hidden=16x16,lr-schedule=linear",
        "--out",
        p,
    ];
    let (ok, out) = run(&dir, "train6", &train);
    assert!(ok, "{out}");
    // A fresh (not resumed) run starts its log afresh: one run, one log.
    let (ok, out) = run(&dir, "train6-again", &train);
    assert!(ok, "{out}");
    let csv = std::fs::read_to_string(out_dir.join("train-inspection-6dof.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    let m = read_json(&out_dir.join("manifest.json"));
    assert_eq!(m["task"], "inspection-6dof");
    assert_eq!(
        m["networks"]["inspection-6dof"]["spec"]["obs"],
        "inspection6-v2"
    );
    assert_eq!(
        m["networks"]["inspection-6dof"]["spec"]["heads"],
        serde_json::json!([3, 3, 3, 3, 3, 3])
    );
    assert_eq!(m["training"]["inspection-6dof"]["rta"], "inspection-1v1");
    // `--ppo` set the learner: the network's widths, and it is in the
    // recorded command that `halo policies --verify` replays.
    assert_eq!(
        m["networks"]["inspection-6dof"]["sizes"],
        serde_json::json!([22, 16, 16, 18])
    );
    let cmd = m["training"]["inspection-6dof"]["command"]
        .as_str()
        .unwrap();
    assert!(
        cmd.contains("--ppo hidden=16x16,lr-schedule=linear"),
        "{cmd}"
    );
    let eval = |name: &str, extra: &[&str]| {
        run(
            &dir,
            name,
            &[
                &[
                    "eval",
                    "--policy",
                    p,
                    "--task",
                    "inspection-6dof",
                    "--episodes",
                    "3",
                    "--json",
                ][..],
                extra,
            ]
            .concat(),
        )
    };
    let (ok, out) = eval("eval-off", &[]);
    let v = last_json(&out);
    // An untrained policy without the RTA leaves the bounds: a hard breach,
    // `ok` false and exit status 1 — the two always agree.
    assert_eq!(Some(ok), v["ok"].as_bool(), "{out}");
    assert_eq!(v["controller"], "flat");
    assert_eq!(v["rta"], "off");
    assert_eq!(v["episodes"], 3);
    assert_eq!(v["rta_interventions_mean"], 0.0);
    assert_eval_metrics(&v);
    assert!(v.get("rate_limit_exceedances").is_some(), "{v}");
    let (ok, out) = eval("eval-rta", &["--rta", "inspection-1v1", "--write-metrics"]);
    assert_eq!(Some(ok), last_json(&out)["ok"].as_bool(), "{out}");
    assert_eq!(last_json(&out)["rta"], "inspection-1v1");
    // The manifest says which revision and command trained the network and
    // which measured the stored metrics, separately.
    let m = read_json(&out_dir.join("manifest.json"));
    let (t, e) = (
        &m["training"]["inspection-6dof"],
        &m["metrics"]["inspection-6dof"],
    );
    assert!(t["command"].as_str().unwrap().contains(" train "), "{t}");
    assert!(e["command"].as_str().unwrap().contains(" eval "), "{e}");
    assert!(
        e["command"].as_str().unwrap().contains("--write-metrics"),
        "{e}"
    );
    for rev in [&t["git_rev"], &e["git_rev"]] {
        assert!(!rev.as_str().unwrap().is_empty(), "{m}");
    }
    // Wrong uses are explained, not crashed on.
    let (ok, out) = eval("eval-agents", &["--agents", "2"]);
    assert!(!ok && out.contains("flies one deputy"), "{out}");
    refused(
        &dir,
        "eval-task",
        &[
            "eval",
            "--policy",
            p,
            "--task",
            "inspection",
            "--episodes",
            "1",
        ],
        "--task inspection-6dof",
    );
    refused(
        &dir,
        "train-bad-rta",
        &[
            "train",
            "--task",
            "inspection-6dof",
            "--algo",
            "ppo",
            "--steps",
            "10",
            "--rta",
            "nope",
            "--out",
            p,
        ],
        "nope",
    );
    // The reference's continuous thrust: a Gaussian policy whose mean the
    // evaluation flies, on the same task.
    let cont = dir.join("fc");
    let c = cont.to_str().unwrap();
    let (ok, out) = run(
        &dir,
        "train-continuous",
        &[
            "train",
            "--task",
            "inspection",
            "--algo",
            "ppo",
            "--continuous",
            "--steps",
            "2048",
            "--out",
            c,
        ],
    );
    assert!(ok, "{out}");
    let m = read_json(&cont.join("manifest.json"));
    assert_eq!(
        m["networks"]["inspection"]["spec"]["action"],
        "thrust-continuous-per-axis"
    );
    assert_eq!(m["training"]["inspection"]["actions"], "continuous");
    let (ok, out) = run(
        &dir,
        "eval-continuous",
        &[
            "eval",
            "--policy",
            c,
            "--task",
            "inspection",
            "--episodes",
            "2",
            "--json",
        ],
    );
    let v = last_json(&out);
    assert_eq!(Some(ok), v["ok"].as_bool(), "{out}");
    assert_eq!(
        (v["controller"].as_str(), v["episodes"].as_u64()),
        (Some("flat"), Some(2))
    );
    refused(
        &dir,
        "train-continuous-docking",
        &[
            "train",
            "--task",
            "docking",
            "--algo",
            "ppo",
            "--continuous",
            "--steps",
            "10",
            "--out",
            c,
        ],
        "--continuous is for --task waypoint",
    );
    // A flat network does not go into another kind of policy's directory.
    refused(
        &dir,
        "train-into-other",
        &[
            "train",
            "--task",
            "inspection",
            "--algo",
            "ppo",
            "--steps",
            "10",
            "--out",
            p,
        ],
        "holds a policy of task inspection-6dof",
    );
    // Flags that do not apply to a task are refused, not ignored.
    refused(
        &dir,
        "train-rta-waypoint",
        &[
            "train", "--task", "waypoint", "--algo", "ppo", "--steps", "10", "--rta", "off",
            "--out", p,
        ],
        "--rta is for the flat tasks",
    );
    refused(
        &dir,
        "train-rta-weight-waypoint",
        &[
            "train",
            "--task",
            "waypoint",
            "--algo",
            "ppo",
            "--steps",
            "10",
            "--rta-weight",
            "1",
            "--out",
            p,
        ],
        "--rta-weight is for --task docking",
    );
    refused(
        &dir,
        "train-hop-times-docking",
        &[
            "train",
            "--task",
            "docking",
            "--algo",
            "ppo",
            "--steps",
            "10",
            "--hop-times",
            "300",
            "--out",
            p,
        ],
        "--hop-times is for --task waypoint",
    );
    refused(
        &dir,
        "train-rta-weight-nan",
        &[
            "train",
            "--task",
            "docking",
            "--algo",
            "ppo",
            "--steps",
            "10",
            "--rta-weight",
            "NaN",
            "--out",
            p,
        ],
        "--rta-weight must be in [0, 100]",
    );
    // The NNCS's and the docking policy's own settings: their task only,
    // each in its range.
    for (name, flag, value, task, expect) in [
        (
            "train-drift-radius-inside-crash",
            "--drift-radius",
            "10",
            "waypoint",
            "--drift-radius must be in [15, 100] m, got 10",
        ),
        (
            "train-drift-horizon-zero",
            "--drift-horizon",
            "0",
            "waypoint",
            "--drift-horizon must be in [1, 10000] s, got 0",
        ),
        (
            "train-drift-radius-docking",
            "--drift-radius",
            "25",
            "docking",
            "--drift-radius is for --task waypoint",
        ),
        (
            "train-rta-margin-waypoint",
            "--rta-margin",
            "0.03",
            "waypoint",
            "--rta-margin is for --task docking",
        ),
        (
            "train-rta-margin-too-wide",
            "--rta-margin",
            "0.2",
            "docking",
            "--rta-margin must be in [0, 0.15] m/s, got 0.2",
        ),
    ] {
        refused(
            &dir,
            name,
            &[
                "train", "--task", task, "--algo", "ppo", "--steps", "10", flag, value, "--out", p,
            ],
            expect,
        );
    }
    refused(
        &dir,
        "train-ppo-unknown-key",
        &[
            "train", "--task", "docking", "--algo", "ppo", "--steps", "10", "--ppo", "warp=9",
            "--out", p,
        ],
        "--ppo warp=9: unknown key; expected one of hidden,",
    );
    refused(
        &dir,
        "train-ppo-dqn",
        &[
            "train",
            "--task",
            "inspection-multi",
            "--algo",
            "dqn",
            "--steps",
            "10",
            "--ppo",
            "lr=1e-4",
            "--out",
            dir.join("multi").to_str().unwrap(),
        ],
        "--ppo sets the learner of the PPO tasks",
    );
    refused(
        &dir,
        "train-agents-0",
        &[
            "train",
            "--task",
            "inspection-multi",
            "--algo",
            "dqn",
            "--steps",
            "10",
            "--agents",
            "1,0",
            "--out",
            dir.join("multi").to_str().unwrap(),
        ],
        "0 deputies per mission",
    );
}

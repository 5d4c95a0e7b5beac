//! Bad input gets clear errors, not panics.

use crate::harness::*;
use std::time::Duration;

fn run(dir: &std::path::Path, name: &str, args: &[&str]) -> (bool, String) {
    let mut p = Proc::spawn(name, args, None, &dir.join(format!("{name}.out")));
    let ok = p.wait(Duration::from_secs(60)).success();
    (ok, p.output())
}

/// Run `halo ARGS`: it must fail, say `expect`, and not panic.
fn refused(dir: &std::path::Path, name: &str, args: &[&str], expect: &str) {
    let (ok, out) = run(dir, name, args);
    assert!(!ok, "{name}: succeeded\n{out}");
    assert!(out.contains(expect), "{name}: no {expect:?} in\n{out}");
    assert!(!out.contains("panicked"), "{name}: {out}");
}

#[test]
fn bad_scenarios_and_flags_are_rejected_with_the_field_named() {
    let dir = test_dir("cli");
    let bad = scenario(&dir, "[mission]\ndt_s = -2.0\n");
    refused(
        &dir,
        "bad-range",
        &[
            "up",
            "--scenario",
            bad.to_str().unwrap(),
            "--out",
            dir.join("x").to_str().unwrap(),
        ],
        "mission.dt_s",
    );

    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "[chief]\ntumbel = \"spin\"\n").unwrap();
    refused(
        &dir,
        "unknown-key",
        &["scenario", "check", unknown.to_str().unwrap()],
        "tumbel",
    );

    refused(&dir, "bad-clock", &["up", "--clock", "fast"], "lockstep");

    refused(
        &dir,
        "missing",
        &["up", "--scenario", "/nonexistent/x.toml"],
        "/nonexistent/x.toml",
    );

    refused(
        &dir,
        "bad-factor",
        &["up", "--clock", "realtime:-3"],
        "factor",
    );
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

/// Run `halo rta filter ARGS` on `input`; its answer lines.
fn rta_filter(args: &[&str], input: &str) -> Vec<serde_json::Value> {
    use std::io::Write;
    let mut child = std::process::Command::new(HALO)
        .args(["rta", "filter"])
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect()
}

#[test]
fn rta_filter_answers_every_line_and_reports_bad_ones() {
    let input = concat!(
        // Safe: passes.
        r#"{"position":[60,0,0],"velocity":[0,-0.1233,0],"sun":[1,0,0],"u_des":[0.01,0,0]}"#,
        "\n",
        // Full thrust at the chief from 15 m while closing: cut.
        r#"{"position":[15,0,0],"velocity":[-0.6,0,0],"sun":[0,1,0],"u_des":[-1,0,0]}"#,
        "\n",
        "not json\n",
        r#"{"position":[60,0,0],"velocity":[0,0,0],"sun":[2,0,0],"u_des":[0,0,0]}"#,
        "\n",
        r#"{"position":[60,0,0],"velocity":[0,0,0],"u_des":[0,0,0]}"#,
        "\n",
        r#"{"position":[60,0,0],"velocity":[0,0,0],"sun":[1,0,0],"u_des":[0,0,0],"others":[{"position":[40,0,0],"velocity":[0,0,0]}]}"#,
        "\n",
    );
    let lines = rta_filter(&["--set", "inspection-1v1"], input);
    assert_eq!(lines.len(), 6, "one answer per line");
    assert_eq!(lines[0]["intervened"], false);
    assert_eq!(lines[0]["u_act"][0], 0.01);
    assert_eq!(lines[1]["intervened"], true);
    assert!(lines[1]["u_act"][0].as_f64().unwrap() > -1.0);
    assert!(!lines[1]["active"].as_array().unwrap().is_empty());
    assert_eq!(lines[1]["fallback"], false);
    assert!(lines[2]["error"].as_str().unwrap().starts_with("line 3"));
    assert!(lines[3]["error"].as_str().unwrap().contains("unit vector"));
    assert!(lines[4]["error"].as_str().unwrap().contains("sun"));
    assert!(lines[5].get("u_act").is_some(), "{}", lines[5]);
}

#[test]
fn rta_filter_matches_the_reference_filter_case_by_case() {
    // Cases and the answers of the reference `Inspection1v1RTA`
    // (run-time-assurance 1.18.6), regenerated by tests/data/gen_reference_rta.py.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/reference_rta_1v1.jsonl"
    );
    let text = std::fs::read_to_string(path).expect("reference cases");
    let cases: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("reference line"))
        .collect();
    assert!(cases.len() >= 100, "{} cases", cases.len());
    let input: String = cases
        .iter()
        .map(|c| {
            let mut c = c.clone();
            c.as_object_mut().unwrap().remove("reference");
            format!("{c}\n")
        })
        .collect();
    let answers = rta_filter(&["--set", "inspection-1v1", "--no-guard"], &input);
    assert_eq!(answers.len(), cases.len(), "one answer per case");
    let (mut compared, mut mismatches) = (0, Vec::new());
    for (i, (c, a)) in cases.iter().zip(&answers).enumerate() {
        let r = &c["reference"];
        // The reference passes the desired command when its QP fails (a
        // known defect halo does not copy): not compared.
        if r["solver_failed"] == true {
            continue;
        }
        compared += 1;
        let u = |v: &serde_json::Value, k: usize| v[k].as_f64().unwrap();
        // The reference computes in float32 (jax): agree to 1e-4 N.
        let err = (0..3)
            .map(|k| (u(&a["u_act"], k) - u(&r["u_act"], k)).abs())
            .fold(0.0, f64::max);
        if err > 1e-4 || a["intervened"] != r["intervening"] {
            mismatches.push(format!(
                "case {}: halo {} reference {} (max |Δu| {err:.2e} N)",
                i + 1,
                a,
                r
            ));
        }
    }
    assert!(compared >= 300, "only {compared} comparable cases");
    assert!(
        mismatches.is_empty(),
        "{} of {compared} cases differ:\n{}",
        mismatches.len(),
        mismatches.join("\n")
    );
}

#[test]
fn rta_filter_answers_each_line_from_a_fresh_filter_unless_stateful() {
    // Line 1 latches the fuel limit (19.99 of 20 m/s spent); line 2, with
    // nothing spent, must get the answer it gets alone.
    let latch = r#"{"position":[60,0,0],"velocity":[0,0.05,0],"sun":[0,1,0],"u_des":[0.5,0,0],"delta_v_used":19.99}"#;
    let fresh = r#"{"position":[60,0,0],"velocity":[0,0.05,0],"sun":[0,1,0],"u_des":[0.5,0,0]}"#;
    let both = format!("{latch}\n{fresh}\n");
    let alone = &rta_filter(&["--set", "multi"], &format!("{fresh}\n"))[0];
    let lines = rta_filter(&["--set", "multi"], &both);
    assert_eq!(lines[0]["fallback"], true, "{}", lines[0]);
    assert!(lines[0]["fallback_reason"]
        .as_str()
        .unwrap()
        .contains("fuel_limit"));
    assert_eq!(
        lines[1]["u_act"], alone["u_act"],
        "{} vs {}",
        lines[1], alone
    );
    assert_eq!(lines[1]["fallback"], alone["fallback"]);
    // --stateful: the latch holds for the next line, as over a mission.
    let lines = rta_filter(&["--set", "multi", "--stateful"], &both);
    assert_eq!(lines[1]["fallback"], true, "{}", lines[1]);
    assert!(lines[1]["fallback_reason"]
        .as_str()
        .unwrap()
        .contains("fuel_limit"));
}

#[test]
fn rta_filter_guards_the_held_step_unless_told_not_to() {
    // 100 m out, moving across the line of sight at 0.398 m/s, 5 mm/s under
    // the docking set's speed limit; full thrust across the velocity would
    // add ≈ 9 mm/s within the 1 s step, which the linear row cannot see.
    let case = concat!(
        r#"{"position":[0,100,0],"velocity":[0.398,0,0],"sun":[1,0,0],"u_des":[0,0,1]}"#,
        "\n"
    );
    let guarded = &rta_filter(&["--set", "docking"], case)[0];
    let blend = guarded["guard_blend"].as_f64().expect("the guard acts");
    assert!(blend > 0.0 && blend < 1.0, "{guarded}");
    assert_eq!(guarded["fallback"], true);
    let why = guarded["fallback_reason"].as_str().unwrap();
    assert!(why.starts_with("speed_limit: sampled-data guard"), "{why}");
    assert!(guarded["u_act"][2].as_f64().unwrap() < 0.9, "{guarded}");
    // --no-guard: the reference's continuous-time filter passes it.
    let plain = &rta_filter(&["--set", "docking", "--no-guard"], case)[0];
    assert!(plain["guard_blend"].is_null(), "{plain}");
    assert_eq!(plain["intervened"], false, "{plain}");
    assert_eq!(plain["u_act"][2], 1.0);
}

#[test]
fn rta_help_cards_list_every_constraint_with_ranges() {
    let dir = test_dir("rta-help");
    let (ok, out) = run(
        &dir,
        "rta-help",
        &["rta", "constraints", "--set", "multi", "--json"],
    );
    assert!(ok, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    let names: Vec<&str> = v["constraints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for n in [
        "chief_collision",
        "deputy_collision",
        "passively_safe",
        "keep_in_zone",
        "speed_limit",
        "velocity_x",
        "velocity_y",
        "velocity_z",
        "sun_keep_out",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    for c in v["constraints"].as_array().unwrap() {
        assert!(!c["help"].as_str().unwrap().is_empty());
        for p in c["params"].as_array().unwrap() {
            assert!(
                p["min"].as_f64().unwrap() <= p["value"].as_f64().unwrap()
                    && p["value"].as_f64().unwrap() <= p["max"].as_f64().unwrap()
            );
            assert!(!p["unit"].as_str().unwrap().is_empty());
        }
    }
}

/// The last line of `out` that is a JSON object.
/// Every metric the issue names is in an `eval --json` line.
fn assert_eval_metrics(v: &serde_json::Value) {
    for k in [
        "episodes",
        "success_rate",
        "coverage_mean",
        "coverage_iqm",
        "delta_v_mean_mps",
        "delta_v_p90_mps",
        "time_to_95_s",
        "crashes",
        "violations",
        "rta_interventions_mean",
    ] {
        assert!(v.get(k).is_some(), "eval --json lacks {k}: {v}");
    }
}

fn last_json(out: &str) -> serde_json::Value {
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in {out}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

#[test]
fn train_checkpoints_and_resumes_and_eval_reports_every_metric() {
    let dir = test_dir("train");
    let out_dir = dir.join("p");
    let p = out_dir.to_str().unwrap();
    let base = [
        "train", "--task", "waypoint", "--algo", "ppo", "--seed", "3", "--out", p,
    ];
    let (ok, out) = run(&dir, "train1", &[&base[..], &["--steps", "4096"]].concat());
    assert!(ok, "{out}");
    let (ok, out) = run(
        &dir,
        "train2",
        &[&base[..], &["--steps", "8192", "--resume"]].concat(),
    );
    assert!(ok, "{out}");
    assert!(out.contains("resuming from"), "{out}");
    // The log continues where the first run stopped: 2048, 4096, then 6144, 8192.
    let csv = std::fs::read_to_string(out_dir.join("train-nncs.csv")).unwrap();
    let steps: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps, vec![2048, 4096, 6144, 8192], "{csv}");
    let m = read_json(&out_dir.join("manifest.json"));
    assert_eq!(m["networks"]["nncs"]["spec"]["obs"], "nncs-v1");
    assert_eq!(m["training"]["nncs"]["steps"], 8192);
    assert_eq!(m["weights_sha256"].as_str().unwrap().len(), 64);
    // Without a planner it is not a flyable set, and eval says why.
    refused(
        &dir,
        "eval-partial",
        &[
            "eval",
            "--policy",
            p,
            "--task",
            "inspection",
            "--episodes",
            "1",
        ],
        "no \"planner\" network",
    );
    // A bad combination is explained.
    refused(
        &dir,
        "bad-combo",
        &[
            "train", "--task", "waypoint", "--algo", "dqn", "--steps", "10", "--out", p,
        ],
        "--task waypoint --algo ppo",
    );

    // The classical comparisons through the same evaluation.
    let (ok, out) = run(
        &dir,
        "eval-baseline",
        &[
            "eval",
            "--controller",
            "baseline",
            "--task",
            "inspection",
            "--episodes",
            "2",
            "--seed",
            "7",
            "--json",
        ],
    );
    assert!(ok, "{out}");
    let v = last_json(&out);
    assert_eval_metrics(&v);
    assert_eq!(v["episodes"], 2);
    assert_eq!(v["agents"], 1);
    assert!(v["coverage_mean"].as_f64().unwrap() > 0.5, "{v}");

    let (ok, out) = run(&dir, "policies", &["policies", "--json"]);
    assert!(ok, "{out}");
    let list = last_json(&format!(
        "{{\"l\":{}}}",
        out.lines().rev().find(|l| l.starts_with('[')).unwrap()
    ));
    let names: Vec<&str> = list["l"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    for shipped in ["balanced", "fuel-saver", "fast", "docking"] {
        assert!(names.contains(&shipped), "{names:?}");
    }
}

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
        "inspection6-v1"
    );
    assert_eq!(
        m["networks"]["inspection-6dof"]["spec"]["heads"],
        serde_json::json!([3, 3, 3, 3, 3, 3])
    );
    assert_eq!(m["training"]["inspection-6dof"]["rta"], "inspection-1v1");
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
    let (ok, out) = eval("eval-rta", &["--rta", "inspection-1v1"]);
    assert_eq!(Some(ok), last_json(&out)["ok"].as_bool(), "{out}");
    assert_eq!(last_json(&out)["rta"], "inspection-1v1");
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

#[test]
fn set_overrides_fields_and_bad_ones_name_the_field_before_anything_starts() {
    let dir = test_dir("set");
    let f = scenario(&dir, "[mission]\nseed = 3\n");
    let f = f.to_str().unwrap();
    let (ok, out) = run(
        &dir,
        "check-set",
        &[
            "scenario",
            "check",
            f,
            "--set",
            "sensors.position_sigma_m=1.5",
            "--set",
            "rta.params.speed_limit.v0_mps=0.3",
        ],
    );
    assert!(ok, "{out}");
    assert!(
        out.contains("seed = 3") && out.contains("position_sigma_m = 1.5"),
        "{out}"
    );
    assert!(
        out.contains("[rta.params.speed_limit]") && out.contains("v0_mps = 0.3"),
        "{out}"
    );
    refused(
        &dir,
        "check-set-unknown",
        &["scenario", "check", f, "--set", "sensors.sigma=1"],
        "sigma",
    );
    refused(
        &dir,
        "check-set-param",
        &[
            "scenario",
            "check",
            f,
            "--set",
            "rta.params.speed_limit.v9=1",
        ],
        "v0_mps, v1_per_s",
    );
    // A bad RTA parameter stops `halo up` before any process starts.
    let out_dir = dir.join("up-out");
    refused(
        &dir,
        "up-bad-param",
        &[
            "up",
            "--set",
            "rta.params.speed_limit.v0_mps=99",
            "--out",
            out_dir.to_str().unwrap(),
        ],
        "rta.params.speed_limit.v0_mps",
    );
    assert!(!out_dir.join("processes.json").exists());
    refused(
        &dir,
        "up-agents-0",
        &["up", "--agents", "0"],
        "--agents must be ≥ 1",
    );
    refused(
        &dir,
        "up-bad-set",
        &["up", "--set", "seed=7"],
        "section and a field",
    );
}

#[test]
fn every_subcommand_help_describes_itself() {
    let dir = test_dir("sub-help");
    let (ok, out) = run(&dir, "bench-nncs-help", &["bench", "nncs", "--help"]);
    assert!(ok, "{out}");
    assert!(out.contains("NNCS forward pass"), "{out}");
    assert!(!out.contains("environment steps"), "{out}");
    let (ok, out) = run(&dir, "bench-env-help", &["bench", "env", "--help"]);
    assert!(ok && out.contains("environment steps per second"), "{out}");
    let (ok, out) = run(&dir, "eval-help", &["eval", "--help"]);
    assert!(ok, "{out}");
    for value in ["inspection-multi", "inspection-6dof", "baseline", "chaotic"] {
        assert!(out.contains(value), "eval --help lacks {value}: {out}");
    }
    let (ok, out) = run(&dir, "up-help-set", &["up", "--help"]);
    assert!(ok && out.contains("--set"), "{out}");
}

#[test]
fn an_installed_binary_finds_the_shipped_policies_without_halo_models() {
    let dir = test_dir("installed");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("halo");
    std::fs::copy(HALO, &exe).unwrap();
    let out = std::process::Command::new(&exe)
        .args(["policies", "--json"])
        .current_dir(&dir)
        .env_remove("HALO_MODELS")
        .output()
        .expect("run the copied binary");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    assert!(
        names.contains(&"balanced") && names.contains(&"docking"),
        "{names:?}"
    );
}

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

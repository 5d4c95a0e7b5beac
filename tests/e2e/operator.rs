//! The operator retunes a flying deputy's RTA from the ground CLI, through
//! the running ground station, and every answer comes back.

use crate::harness::*;
use serde_json::Value;
use std::time::Duration;

/// `halo ground rta ... --json`: exit code and the outcome object.
fn rta(dir: &std::path::Path, n: usize, net: &[&str], args: &[&str]) -> (i32, Value) {
    let name = format!("operator-{n}");
    let mut all = vec!["ground", "rta"];
    all.extend_from_slice(net);
    all.extend_from_slice(args);
    all.push("--json");
    let mut p = Proc::spawn(&name, &all, None, &dir.join(format!("{name}.out")));
    let code = p.wait(Duration::from_secs(60)).code().unwrap_or(-1);
    let out = p.output();
    let line = out
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON outcome from {args:?}: {out}"));
    (code, serde_json::from_str(line).expect("outcome JSON"))
}

/// `halo ground ARGS…`: exit code and everything it printed.
pub(crate) fn console(dir: &std::path::Path, name: &str, args: &[&str]) -> (i32, String) {
    let mut all = vec!["ground"];
    all.extend_from_slice(args);
    let mut p = Proc::spawn(name, &all, None, &dir.join(format!("{name}.out")));
    let code = p.wait(Duration::from_secs(60)).code().unwrap_or(-1);
    (code, p.output())
}

pub(crate) fn json_line(out: &str) -> Value {
    let line = out
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON in: {out}"));
    serde_json::from_str(line).expect("JSON")
}

/// A two-deputy mission paced at 20× real time (still flying while we talk
/// to it), once deputy 2 is on the radio: its folder, the launcher, and
/// its processes.json.
pub(crate) fn flying(name: &str) -> (std::path::PathBuf, Proc, Value) {
    let dir = test_dir(name);
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 1000000.0\nend_on_coverage = false\n",
    );
    let p = up(
        name,
        &dir,
        &[
            "--scenario",
            sc.to_str().unwrap(),
            "--agents",
            "2",
            "--clock",
            "realtime:20",
        ],
    );
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=2",
        Duration::from_secs(60),
    );
    wait_for_log(
        &dir.join("run/logs/agent-2.log"),
        "on the radio",
        Duration::from_secs(60),
    );
    (dir, p, procs)
}

#[test]
fn operator_retunes_a_flying_deputy_and_bad_commands_are_refused_with_reasons() {
    let (dir, mut p, procs) = flying("operator");
    let (mission, radio) = (
        procs["mission"].as_str().unwrap().to_string(),
        procs["radio"].as_str().unwrap().to_string(),
    );
    let login = format!("{}/radio-operator", procs["auth"].as_str().unwrap());
    let net = [
        "--mission",
        mission.as_str(),
        "--radio",
        radio.as_str(),
        "--radio-login",
        login.as_str(),
    ];

    // A valid retune is applied.
    let (code, o) = rta(
        &dir,
        1,
        &net,
        &["--deputy", "2", "set", "speed_limit", "v0_mps", "0.3"],
    );
    assert_eq!(code, 0, "{o}");
    assert_eq!(o["applied"], true, "{o}");
    // Out of range: refused with the reason, the old value kept.
    let (code, o) = rta(
        &dir,
        2,
        &net,
        &["--deputy", "2", "set", "speed_limit", "v0_mps", "99"],
    );
    assert_eq!(code, 1, "{o}");
    assert_eq!(o["applied"], false);
    assert_eq!(o["answered"], true);
    let reason = o["reason"].as_str().unwrap();
    assert!(
        reason.contains("v0_mps") && reason.contains("keeping 0.3"),
        "{reason}"
    );
    // Hard constraints cannot be turned off.
    let (code, o) = rta(
        &dir,
        3,
        &net,
        &["--deputy", "2", "disable", "deputy_collision"],
    );
    assert_eq!(code, 1, "{o}");
    assert!(o["reason"].as_str().unwrap().contains("hard"), "{o}");
    // A soft one can, and the priority order can change.
    let (code, o) = rta(&dir, 4, &net, &["--deputy", "2", "disable", "sun_keep_out"]);
    assert_eq!(code, 0, "{o}");
    // The flying deputy's live configuration shows the changes; the other deputy is untouched.
    let (code, o) = rta(&dir, 5, &net, &["--deputy", "2", "show"]);
    assert_eq!(code, 0, "{o}");
    let find = |o: &Value, name: &str| -> Value {
        o["detail"]["constraints"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap_or_else(|| panic!("no {name} in {o}"))
            .clone()
    };
    let v0 = |c: &Value| -> f64 {
        c["params"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == "v0_mps")
            .unwrap()["value"]
            .as_f64()
            .unwrap()
    };
    assert_eq!(v0(&find(&o, "speed_limit")), 0.3);
    assert_eq!(find(&o, "sun_keep_out")["enabled"], false);
    let (_, o1) = rta(&dir, 6, &net, &["--deputy", "1", "show"]);
    assert_eq!(v0(&find(&o1, "speed_limit")), 0.2);
    assert_eq!(find(&o1, "sun_keep_out")["enabled"], true);
    // Nobody answers for a deputy that does not exist.
    let (code, o) = rta(
        &dir,
        7,
        &net,
        &["--deputy", "7", "show", "--timeout-ms", "300"],
    );
    assert_eq!(code, 2, "{o}");
    assert!(o["reason"].as_str().unwrap().contains("no answer"), "{o}");
    assert_eq!(o["answered"], false);

    // The console finds the mission from its run folder: status, history
    // and timeline agree with what was done and with the telemetry.
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let (code, out) = console(&dir, "status", &["status", "--run", run, "--json"]);
    assert_eq!(code, 0, "{out}");
    let st = json_line(&out);
    let deps = st["deputies"].as_array().unwrap();
    assert_eq!(deps.len(), 2, "{st}");
    for d in deps {
        assert_eq!(d["mode"], "autonomous", "{d}");
        assert_eq!(d["ground_link"], "nominal", "{d}");
        assert!(d["policy"].is_string(), "{d}");
        assert!(d["range_m"].as_f64().unwrap() > 10.0, "{d}");
        let r: Vec<f64> = d["r_hill_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - d["range_m"].as_f64().unwrap()).abs() < 1e-9, "{d}");
        assert!(d["telemetry_records"].as_u64().unwrap() > 0, "{d}");
    }
    let (code, out) = console(&dir, "status-text", &["status", "--run", run]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("autonomous") && out.contains("range [m]"),
        "{out}"
    );
    let (code, out) = console(&dir, "history", &["history", "--run", run, "--json"]);
    assert_eq!(code, 0, "{out}");
    let h = json_line(&out);
    let statuses: Vec<&str> = h["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["status"].as_str().unwrap())
        .collect();
    assert_eq!(
        statuses,
        [
            "applied",
            "refused",
            "refused",
            "applied",
            "applied",
            "applied",
            "no-answer"
        ],
        "{h}"
    );
    assert!(
        h["rows"][0]["operator"].as_str() == Some("operator"),
        "the login the radio authenticated: {h}"
    );
    let (code, out) = console(
        &dir,
        "timeline",
        &["timeline", "--run", run, "--deputy", "2", "--json"],
    );
    assert_eq!(code, 0, "{out}");
    let t = json_line(&out);
    assert!(
        t["rows"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["deputy"] == 2),
        "{t}"
    );
    let (code, out) = console(&dir, "timeline-bad", &["timeline", "--run", "/nonexistent"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("processes.json"), "{out}");

    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
    // The mission is over: the console says so, and fails.
    let (code, out) = console(&dir, "status-after", &["status", "--run", run]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("not running"), "{out}");
    // The station logged every command and its outcome.
    let g = read_json(&dir.join("run/ground.json"));
    let cmds = g["commands"].as_array().unwrap();
    assert_eq!(cmds.len(), 7, "{cmds:?}");
    let applied: Vec<bool> = cmds
        .iter()
        .map(|c| c["applied"].as_bool().unwrap())
        .collect();
    assert_eq!(applied, [true, false, false, true, true, true, false]);
    let seqs: Vec<u64> = cmds.iter().map(|c| c["seq"].as_u64().unwrap()).collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["collisions"], 0);
    let log = std::fs::read_to_string(dir.join("run/logs/agent-2.log")).unwrap();
    assert!(log.contains("ground command applied") && log.contains("ground command refused"));
}

/// The deputy's row of `halo ground status --json`, once `ok` holds for it
/// (polled: telemetry comes every telemetry period).
fn status_until(dir: &std::path::Path, run: &str, id: u64, ok: impl Fn(&Value) -> bool) -> Value {
    let deadline = std::time::Instant::now() + Duration::from_secs(90);
    let mut n = 0;
    loop {
        n += 1;
        let (code, out) = console(
            dir,
            &format!("poll-{id}-{n}"),
            &["status", "--run", run, "--json"],
        );
        assert_eq!(code, 0, "{out}");
        let st = json_line(&out);
        let row = st["deputies"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["id"] == id)
            .cloned()
            .unwrap_or(Value::Null);
        if ok(&row) {
            return row;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "deputy {id} never got there: {row}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
}

#[test]
fn operator_switches_policy_overrides_releases_and_explains_in_flight() {
    let (dir, mut p, _) = flying("operator-ops");
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let cmd = |name: &str, args: &[&str]| -> (i32, Value) {
        let mut all = args.to_vec();
        all.extend_from_slice(&["--run", run, "--json"]);
        let (code, out) = console(&dir, name, &all);
        (code, json_line(&out))
    };

    // What can fly, here: the shipped policy sets and the controllers.
    let (code, out) = console(&dir, "policy-list", &["policy", "list", "--json"]);
    assert_eq!(code, 0, "{out}");
    let list = json_line(&out);
    let names: Vec<&str> = list["policy_sets"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    assert!(
        names.contains(&"fuel-saver") && names.contains(&"balanced"),
        "{list}"
    );
    assert!(
        list["controllers"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["name"] == "baseline"),
        "{list}"
    );

    // Switch policy sets and controllers in flight; telemetry follows.
    let (code, o) = cmd(
        "policy-set",
        &["policy", "set", "--deputy", "2", "fuel-saver"],
    );
    assert_eq!(code, 0, "{o}");
    status_until(&dir, run, 2, |d| d["policy"] == "fuel-saver");
    let (code, o) = cmd(
        "policy-classic",
        &["policy", "set", "--deputy", "1", "baseline"],
    );
    assert_eq!(code, 0, "{o}");
    status_until(&dir, run, 1, |d| d["policy"] == "baseline");
    let (code, o) = cmd(
        "policy-missing",
        &["policy", "set", "--deputy", "2", "no-such-policy"],
    );
    assert_eq!(code, 1, "{o}");
    assert!(
        o["reason"]
            .as_str()
            .unwrap()
            .contains("cannot fly policy `no-such-policy`"),
        "{o}"
    );
    status_until(&dir, run, 2, |d| d["policy"] == "fuel-saver");

    // Hold: the deputy stays where it was when the override started (with
    // the sun keep-out off: early in the mission it pushes the deputy out
    // of the sun's cone, through the hold, as it does any primary).
    let (code, o) = cmd(
        "sun-off",
        &["rta", "--deputy", "2", "disable", "sun_keep_out"],
    );
    assert_eq!(code, 0, "{o}");
    let (code, o) = cmd("hold", &["override", "--deputy", "2", "hold"]);
    assert_eq!(code, 0, "{o}");
    // Answered after its first tick, with what the RTA did to it then.
    assert!(
        o["detail"]["modified"].is_boolean() && o["detail"]["tick"].is_u64(),
        "{o}"
    );
    let first = status_until(&dir, run, 2, |d| {
        d["mode"] == "override" && d["overriding"] == "hold"
    });
    std::thread::sleep(Duration::from_secs(5)); // 100 s of mission time
    let later = status_until(&dir, run, 2, |d| {
        d["t_s"].as_f64() > first["t_s"].as_f64().map(|t| t + 60.0)
    });
    let at = |d: &Value| -> Vec<f64> {
        d["r_hill_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let moved: f64 = at(&first)
        .iter()
        .zip(at(&later))
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    assert!(
        moved < 10.0,
        "held deputy moved {moved} m: {first} → {later}"
    );
    // Out of range: refused, the hold goes on.
    let (code, o) = cmd(
        "goto-far",
        &["override", "--deputy", "2", "goto", "1e6", "0", "0"],
    );
    assert_eq!(code, 1, "{o}");
    assert!(
        o["reason"].as_str().unwrap().contains("override refused"),
        "{o}"
    );
    // Release: the deputy's own policy flies again; a second release has nothing to end.
    let (code, o) = cmd("release", &["release", "--deputy", "2"]);
    assert_eq!(code, 0, "{o}");
    status_until(&dir, run, 2, |d| {
        d["mode"] == "autonomous" && d["policy"] == "fuel-saver"
    });
    let (code, o) = cmd("release-again", &["release", "--deputy", "2"]);
    assert_eq!(code, 1, "{o}");
    assert!(
        o["reason"].as_str().unwrap().contains("nothing to release"),
        "{o}"
    );

    // A constraint's help card, with the deputy's current values.
    let (code, card) = cmd(
        "explain",
        &["rta", "--deputy", "1", "explain", "keep_in_zone"],
    );
    assert_eq!(code, 0, "{card}");
    assert_eq!(card["name"], "keep_in_zone", "{card}");
    assert!(
        card["help"].as_str().is_some_and(|h| !h.is_empty()),
        "{card}"
    );
    assert!(
        card["params"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["unit"] == "m"),
        "{card}"
    );
    let (code, out) = console(
        &dir,
        "explain-bad",
        &["rta", "--run", run, "--deputy", "1", "explain", "nope"],
    );
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("flies no constraint `nope`"), "{out}");

    // The history has every command, with who sent it and what became of it.
    let (code, h) = cmd("history", &["history"]);
    assert_eq!(code, 0, "{h}");
    let seen: Vec<(String, String)> = h["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["status"].as_str().unwrap().to_string(),
                serde_json::to_string(&r["command"]).unwrap(),
            )
        })
        .collect();
    let statuses: Vec<&str> = seen.iter().map(|(s, _)| s.as_str()).collect();
    assert_eq!(
        statuses,
        [
            "applied", "applied", "refused", "applied", "applied", "refused", "applied", "refused",
            "applied", "applied"
        ],
        "{seen:?}"
    );

    // A 2 m/s burn at full thrust is more than the RTA lets through (the
    // speed limit's or the sun keep-out's barrier, as the geometry has it):
    // the answer says it modified it, by how much, and what bound.
    let (code, o) = cmd(
        "burn",
        &["override", "--deputy", "1", "burn", "2", "0", "0"],
    );
    assert_eq!(code, 0, "{o}");
    assert_eq!(o["detail"]["modified"], true, "{o}");
    assert!(
        o["detail"]["correction_n"]
            .as_f64()
            .is_some_and(|c| c > 0.0)
            && o["detail"]["binding"]
                .as_array()
                .is_some_and(|b| !b.is_empty()),
        "{o}"
    );
    let (code, o) = cmd("release-burn", &["release", "--deputy", "1"]);
    assert_eq!(code, 0, "{o}");

    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["hard_violations"], 0, "{s}");
}

#[test]
fn a_script_runs_in_order_stops_at_a_refusal_and_a_bad_one_sends_nothing() {
    let (dir, mut p, _) = flying("operator-script");
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[step]]\ncommand = \"override hold\"\n[[step]]\ncommand = \"override hover\"\n",
    )
    .unwrap();
    let (code, out) = console(
        &dir,
        "script-bad",
        &[
            "script",
            "--run",
            run,
            "--deputy",
            "2",
            bad.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("line 4") && out.contains("nothing was sent"),
        "{out}"
    );
    let (_, out) = console(&dir, "history-0", &["history", "--run", run, "--json"]);
    assert_eq!(
        json_line(&out)["rows"].as_array().unwrap().len(),
        0,
        "{out}"
    );

    let good = dir.join("good.toml");
    std::fs::write(
        &good,
        "[[step]]\ncommand = \"rta disable sun_keep_out\"\n\
         [[step]]\ncommand = \"override hold\"\n\
         [[step]]\ncommand = \"rta set speed_limit v0_mps 99\"\nwait = \"answered\"\n\
         [[step]]\ncommand = \"release\"\ndelay_s = 1.0\n\
         [[step]]\ncommand = \"release\"\n\
         [[step]]\ncommand = \"override park\"\n",
    )
    .unwrap();
    let (code, out) = console(
        &dir,
        "script-good",
        &[
            "script",
            "--run",
            run,
            "--deputy",
            "2",
            "--json",
            good.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{out}");
    let r = json_line(&out);
    let statuses: Vec<&str> = r["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["status"].as_str().unwrap())
        .collect();
    assert_eq!(
        statuses,
        ["applied", "applied", "refused", "applied", "refused"],
        "{r}"
    );
    assert_eq!(r["not_sent"], 1, "{r}");
    assert!(r["stopped"].as_str().unwrap().contains("line 12"), "{r}");
    // The station sent exactly those, in that order.
    let (_, out) = console(&dir, "history-1", &["history", "--run", run, "--json"]);
    let h = json_line(&out);
    let sent: Vec<String> = h["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| serde_json::to_string(&r["command"]).unwrap())
        .collect();
    assert_eq!(sent.len(), 5, "{h}");
    assert!(
        sent[1].contains("hold") && sent[3].contains("release"),
        "{sent:?}"
    );

    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
}

#[test]
fn lowering_the_keep_in_radius_makes_the_rta_bring_the_deputy_inside_it() {
    // From the ground, in flight: deputy 2's keep-in zone shrinks below its
    // range. Its RTA then keeps it from drifting out and brings it in: the
    // telemetry's range ends inside the new radius (plus the constraint's
    // braking margin), and stays there.
    let (dir, mut p, _) = flying("operator-keep-in");
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let start = status_until(&dir, run, 2, |d| d["range_m"].as_f64().is_some());
    let range0 = start["range_m"].as_f64().unwrap();
    let radius = (range0 - 15.0).max(30.0);
    let r = format!("{radius}");
    let (code, out) = console(
        &dir,
        "keep-in",
        &[
            "rta",
            "--run",
            run,
            "--deputy",
            "2",
            "set",
            "keep_in_zone",
            "r_max_m",
            &r,
            "--json",
        ],
    );
    assert_eq!(code, 0, "{out}");
    // 400 s of mission time later, and 200 s after that: inside.
    let t0 = start["t_s"].as_f64().unwrap();
    for after in [400.0, 600.0] {
        let d = status_until(&dir, run, 2, |d| {
            d["t_s"].as_f64().is_some_and(|t| t >= t0 + after)
        });
        let range = d["range_m"].as_f64().unwrap();
        assert!(
            range <= radius + 2.0,
            "range {range} m > keep-in {radius} m (started at {range0} m): {d}"
        );
    }
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
}

/// A tmux server of its own (`-L`), killed on drop.
struct Tmux(String);

impl Tmux {
    fn run(&self, args: &[&str]) -> String {
        let o = std::process::Command::new("tmux")
            .args(["-L", &self.0])
            .args(args)
            .output()
            .expect("tmux runs (.ci/run installs it)");
        String::from_utf8_lossy(&o.stdout).to_string()
    }
    /// The pane's text once `ok` holds (30 s at most).
    fn pane_until(&self, what: &str, ok: impl Fn(&str) -> bool) -> String {
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        loop {
            let pane = self.run(&["capture-pane", "-p", "-t", "watch"]);
            if ok(&pane) {
                return pane;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "never {what}:\n{pane}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = std::process::Command::new("tmux")
            .args(["-L", &self.0, "kill-server"])
            .output();
    }
}

#[test]
fn watch_draws_the_live_fleet_in_a_real_terminal_and_quits_on_q() {
    let (dir, mut p, _procs) = flying("watch");
    let run = dir.join("run");
    let tmux = Tmux(format!("halo-watch-{}", std::process::id()));
    let cmd = format!(
        "{} ground watch --run {} --refresh-ms 300; echo watch-exit=$?; sleep 60",
        env!("CARGO_BIN_EXE_halo"),
        run.display()
    );
    tmux.run(&[
        "new-session",
        "-d",
        "-s",
        "watch",
        "-x",
        "160",
        "-y",
        "40",
        &cmd,
    ]);
    let first = tmux.pane_until("drew the fleet", |p| {
        p.contains("RTA timeline") && p.matches("autonomous").count() >= 2
    });
    assert!(
        first.contains("range [m]") && first.contains("ground (station's view)"),
        "{first}"
    );
    // It refreshes in place: the station's uptime moves on.
    let up = |p: &str| {
        p.split("station up ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse::<f64>().ok())
    };
    let t0 = up(&first).expect("the header shows the station's uptime");
    tmux.pane_until("refreshed", |p| up(p).is_some_and(|t| t >= t0 + 1.0));
    tmux.run(&["send-keys", "-t", "watch", "q"]);
    let last = tmux.pane_until("quit", |p| p.contains("watch-exit="));
    assert!(last.contains("watch-exit=0"), "{last}");
    // The terminal was restored: the alternate screen is gone.
    assert!(!last.contains("RTA timeline"), "{last}");
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
}

#[test]
fn a_deputy_without_sensor_data_is_shown_in_safe_mode_and_back() {
    let (dir, mut p, procs) = flying("safe-mode");
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    status_until(&dir, run, 1, |d| d["mode"] == "autonomous");
    let server = pid_of(&procs, "dynamics");
    // SAFETY: kill(2) on a pid our own launcher started.
    assert_eq!(unsafe { libc::kill(server, libc::SIGSTOP) }, 0);
    let safe = status_until(&dir, run, 1, |d| d["mode"] == "safe");
    assert_eq!(safe["ground_link"], "nominal", "the radio is fine: {safe}");
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(server, libc::SIGCONT) }, 0);
    status_until(&dir, run, 1, |d| d["mode"] == "autonomous");
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
}

#[test]
fn switching_what_flies_changes_the_behaviour_not_only_the_name() {
    // The same deputy, 100 s of mission time on its policy set, then 100 s
    // on the adversarial controller (it rams): the RTA must step in far
    // more often after the switch.
    let (dir, mut p, _) = flying("policy-behaviour");
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let ticks = |d: &Value| d["rta_intervened_ticks"].as_u64().unwrap_or(0);
    let t = |d: &Value| d["t_s"].as_f64().unwrap_or(0.0);
    let a = status_until(&dir, run, 1, |d| {
        d["policy"] == "balanced" && d["t_s"].is_number()
    });
    let b = status_until(&dir, run, 1, |d| t(d) >= t(&a) + 100.0);
    let (code, out) = console(
        &dir,
        "policy-adversarial",
        &[
            "policy",
            "set",
            "--run",
            run,
            "--deputy",
            "1",
            "adversarial",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let c = status_until(&dir, run, 1, |d| d["policy"] == "adversarial");
    let e = status_until(&dir, run, 1, |d| t(d) >= t(&c) + 100.0);
    let per_s = |x: &Value, y: &Value| (ticks(y) - ticks(x)) as f64 / (t(y) - t(x));
    let (before, after) = (per_s(&a, &b), per_s(&c, &e));
    eprintln!("RTA interventions per s: {before:.3} on balanced, {after:.3} on adversarial");
    assert!(
        after > 0.3 && after > 3.0 * before,
        "RTA interventions per second of mission time: {before:.3} on balanced, {after:.3} on adversarial"
    );
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["hard_violations"], 0, "{s}");
}

//! Only the ground commands the fleet: a `halo up` mission is secured by
//! default (per-run logins in its run folder, access control on the
//! ground router, a login on the crosslinks). Rogue clients — none, a
//! wrong password, a deputy's login, an observer's — cannot command any
//! deputy or ask the station what they may not, and the fleet keeps flying.

use crate::harness::*;
use crate::operator::{console, flying, json_line};
use halo_link::auth::Login;
use halo_link::{self as link};
use halo_proto::command::{Command, CommandBody, OverrideCommand};
use halo_proto::operator::{OperatorRequest, StationQuery};
use halo_proto::{encode, DeputyId, Keys};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Deputy `id`'s row of `status --json`, asked with the run's operator login.
fn mode_of(dir: &Path, run: &str, name: &str, id: u64) -> String {
    let (code, out) = console(dir, name, &["status", "--run", run, "--json"]);
    assert_eq!(code, 0, "{out}");
    let st = json_line(&out);
    st["deputies"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["id"] == id)
        .and_then(|d| d["mode"].as_str())
        .unwrap_or("unheard")
        .to_string()
}

#[test]
fn rogue_clients_cannot_command_the_fleet_or_query_the_station_and_the_fleet_flies_on() {
    use std::os::unix::fs::PermissionsExt;
    let (dir, mut p, procs) = flying("security");
    let run = dir.join("run");
    let run_s = run.to_str().unwrap().to_string();
    let auth = PathBuf::from(procs["auth"].as_str().expect("secured by default"));
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&auth), 0o700);
    for f in [
        "radio-users",
        "radio-operator",
        "radio-observer",
        "radio-deputy-1",
        "fleet",
    ] {
        assert_eq!(mode(&auth.join(f)), 0o600, "{f}");
    }
    let (mission, radio) = (
        procs["mission"].as_str().unwrap().to_string(),
        procs["radio"].as_str().unwrap().to_string(),
    );
    let explicit = ["--mission", mission.as_str(), "--radio", radio.as_str()];
    // `ground <command>`, the mission's endpoints and `extra`, then `tail`
    // (after a subcommand word such as `hold` only its own flags go).
    let with = |command: &str, extra: &[&str], tail: &[&str]| -> Vec<String> {
        std::iter::once(&command)
            .chain(&explicit)
            .chain(extra)
            .chain(tail)
            .map(|s| s.to_string())
            .collect()
    };
    let run_cli = |name: &str, args: Vec<String>| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        console(&dir, name, &a)
    };

    // The operator's own login (found in the run folder) works.
    assert_eq!(mode_of(&dir, &run_s, "status-operator", 1), "autonomous");

    // No login, or a wrong password: the radio refuses the connection.
    let (code, out) = run_cli("no-login", with("status", &["--timeout-ms", "2000"], &[]));
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("no --radio-login"), "{out}");
    let wrong = dir.join("wrong-password");
    std::fs::write(&wrong, "operator:not-the-password\n").unwrap();
    let wrong_s = wrong.to_str().unwrap();
    // `override --deputy 1 hold` logged in from `login`.
    let hold_as = |name: &str, login: &str| {
        run_cli(
            name,
            with(
                "override",
                &[
                    "--radio-login",
                    login,
                    "--deputy",
                    "1",
                    "--timeout-ms",
                    "2000",
                ],
                &["hold"],
            ),
        )
    };
    let (code, out) = hold_as("wrong-password", wrong_s);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("is not one this secured ground station knows"),
        "{out}"
    );

    // The observer may ask, not command.
    let observer = auth.join("radio-observer").display().to_string();
    let (code, out) = run_cli(
        "observer-status",
        with("status", &["--radio-login", &observer, "--json"], &[]),
    );
    assert_eq!(code, 0, "{out}");
    let (code, out) = hold_as("observer-override", &observer);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("only operator logins send commands"), "{out}");

    // Deputy 2's login, in a client of our own: it may not put on deputy
    // 1's command key, hear deputy 1's commands, or query the station.
    let mut net = net_of(&procs);
    net.radio_login = Some(auth.join("radio-deputy-2"));
    let keys = Keys::new(&mission).unwrap();
    let rt = runtime();
    let (heard, answers) = rt.block_on(async {
        let s = link::open_radio(&net, Duration::from_secs(10))
            .await
            .expect("deputy 2's login is admitted");
        // Newer than any sequence number the station has used: deputy 1
        // would apply it if it arrived.
        let forged = Command {
            seq: FORGED_SEQ,
            request: FORGED_SEQ,
            body: CommandBody::Override(OverrideCommand::Hold),
        };
        for _ in 0..5 {
            s.put(keys.command(DeputyId(1)), encode(&forged).unwrap())
                .await
                .unwrap();
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let operator = Login::load(&auth.join("radio-operator")).unwrap().user;
        let req = OperatorRequest {
            request: 7,
            deputy: DeputyId(1),
            body: CommandBody::Override(OverrideCommand::Hold),
            timeout_ms: 1000,
        };
        let mut answers = 0;
        for (key, payload) in [
            (keys.ground_command(&operator), encode(&req).unwrap()),
            (keys.ground_query(), encode(&StationQuery::Status).unwrap()),
        ] {
            let r = s
                .get(key)
                .payload(payload)
                .timeout(Duration::from_millis(1500))
                .await
                .unwrap();
            while r.recv_async().await.is_ok() {
                answers += 1;
            }
        }
        // The operator commands deputy 1: a spy with deputy 2's login (its
        // own session, so its own puts are not counted) must not hear it.
        let spy_session = link::open_radio(&net, Duration::from_secs(10))
            .await
            .unwrap();
        let spy = spy_session
            .declare_subscriber(keys.command(DeputyId(1)))
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(200)).await;
        let (code, out) = console(
            &dir,
            "operator-rta-set",
            &[
                "rta",
                "--run",
                &run_s,
                "--deputy",
                "1",
                "set",
                "speed_limit",
                "v0_mps",
                "0.3",
                "--json",
            ],
        );
        assert_eq!(code, 0, "{out}");
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut heard = 0;
        while let Ok(Some(_)) = spy.try_recv() {
            heard += 1;
        }
        spy_session.close().await.unwrap();
        s.close().await.unwrap();
        (heard, answers)
    });
    assert_eq!(heard, 0, "deputy 2's login heard deputy 1's commands");
    assert_eq!(answers, 0, "the station answered deputy 2's login");
    assert_eq!(
        mode_of(&dir, &run_s, "status-after-forgery", 1),
        "autonomous",
        "a forged override reached deputy 1"
    );

    // The crosslinks: a peer without the fleet login hears nothing of the
    // fleet; the same peer with it does (so the silence is the login's).
    let peers = crosslinks(&procs);
    let net = net_of(&procs);
    let heard_with = |login: Option<PathBuf>| {
        rt.block_on(async {
            let cfg =
                link::crosslink_config("tcp/127.0.0.1:0", &peers, login.as_deref(), &net).unwrap();
            let s = zenoh::open(cfg).await.unwrap();
            let sub = s.declare_subscriber(keys.fleet_all()).await.unwrap();
            let mut n = 0;
            let until = tokio::time::Instant::now() + Duration::from_secs(3);
            while let Ok(Ok(_)) = tokio::time::timeout_at(until, sub.recv_async()).await {
                n += 1;
            }
            s.close().await.unwrap();
            n
        })
    };
    assert_eq!(
        heard_with(None),
        0,
        "a crosslink peer without the fleet login heard the fleet"
    );
    assert!(
        heard_with(Some(auth.join("fleet"))) > 0,
        "the fleet login hears the fleet"
    );

    // The fleet flew on: both deputies still on the radio, and the mission
    // ends cleanly with no breach.
    assert_eq!(mode_of(&dir, &run_s, "status-end", 2), "autonomous");
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let ground = std::fs::read_to_string(run.join("logs/ground.log")).unwrap();
    assert!(ground.contains("radio secured"), "{ground}");
    // Deputy 1 acted on the station's commands only.
    let record = read_json(&run.join("agent-1.json"));
    let seqs: Vec<u64> = record["commands"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["seq"].as_u64())
        .collect();
    assert!(!seqs.is_empty() && !seqs.contains(&FORGED_SEQ), "{record}");
}

/// The forged command's sequence number and request id.
const FORGED_SEQ: u64 = u64::MAX / 2;

#[test]
fn an_insecure_run_is_explicit_and_a_station_without_logins_refuses_to_start() {
    let dir = test_dir("insecure");
    let mission = format!("t-insecure-{}", std::process::id());
    refused(
        &dir,
        "ground without logins",
        &[
            "ground",
            "serve",
            "--mission",
            &mission,
            "--radio",
            "tcp/127.0.0.1:0",
        ],
        "--insecure",
    );
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 20.0\nend_on_coverage = false\n",
    );
    let mut p = up(
        "insecure",
        &dir,
        &[
            "--scenario",
            sc.to_str().unwrap(),
            "--agents",
            "1",
            "--insecure",
        ],
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let procs = read_json(&dir.join("run/processes.json"));
    assert!(procs.get("auth").is_none(), "{procs}");
    assert!(!dir.join("run/auth").exists());
    let ground = std::fs::read_to_string(dir.join("run/logs/ground.log")).unwrap();
    assert!(ground.contains("radio INSECURE"), "{ground}");
}

//! Several hosts: the dynamics server, the ground station and two deputies
//! each in a network namespace of its own with its own address (10.77.0.x
//! on a bridge the test creates), each started from its role file in
//! `deploy/hosts/` with `halo host`. Mid-mission the test cuts the link
//! between the ground host and deputy 2's host, then heals it.
//!
//! Needs root (network namespaces); CI runs as root. Without it the test
//! says so and does nothing.

use crate::harness::*;
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// The test's namespaces and bridge; removed on drop (killing whatever
/// still runs inside).
struct Hosts {
    names: Vec<String>,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("run ip");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Hosts {
    /// A switch namespace with a bridge, and one namespace per host with
    /// its address on a veth into the bridge.
    fn new(tag: &str, hosts: &[(&str, &str)]) -> Self {
        let sw = format!("{tag}-sw");
        let mut names = vec![sw.clone()];
        ip(&["netns", "add", &sw]);
        ip(&["-n", &sw, "link", "add", "br0", "type", "bridge"]);
        ip(&["-n", &sw, "link", "set", "br0", "up"]);
        for (i, (name, addr)) in hosts.iter().enumerate() {
            let ns = format!("{tag}-{name}");
            names.push(ns.clone());
            ip(&["netns", "add", &ns]);
            let (a, b) = (format!("v{tag}{i}a"), format!("v{tag}{i}b"));
            ip(&["link", "add", &a, "type", "veth", "peer", "name", &b]);
            ip(&["link", "set", &a, "netns", &sw]);
            ip(&["link", "set", &b, "netns", &ns]);
            ip(&["-n", &sw, "link", "set", &a, "master", "br0", "up"]);
            ip(&["-n", &ns, "addr", "add", &format!("{addr}/24"), "dev", &b]);
            ip(&["-n", &ns, "link", "set", &b, "up"]);
            ip(&["-n", &ns, "link", "set", "lo", "up"]);
        }
        Self { names }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in &self.names {
            // Kill what still runs in it, then remove it (its veths go too).
            let _ = Command::new("ip")
                .args(["netns", "pids", ns])
                .output()
                .map(|o| {
                    for pid in String::from_utf8_lossy(&o.stdout).split_whitespace() {
                        let _ = Command::new("kill").args(["-9", pid]).status();
                    }
                });
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// `halo host FILE` inside namespace `ns`.
fn host(name: &str, ns: &str, file: &Path, capture: &Path) -> Proc {
    let args = [
        "netns",
        "exec",
        ns,
        HALO,
        "host",
        file.to_str().expect("utf8 path"),
    ];
    let stdout = std::fs::File::create(capture).expect("capture file");
    let stderr = stdout.try_clone().expect("clone");
    let child = Command::new("ip")
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .expect("spawn ip netns exec");
    Proc::adopt(name, child, capture)
}

#[test]
fn a_mission_over_four_hosts_survives_a_cut_between_two_of_them() {
    if !is_root() {
        eprintln!("skipped: network namespaces need root (CI runs as root)");
        return;
    }
    let dir = test_dir("hosts");
    // The committed role files and scenario, with keys made for this run.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("hosts");
    for f in [
        "dynamics.toml",
        "ground.toml",
        "deputy-1.toml",
        "deputy-2.toml",
        "scenario.toml",
    ] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let (ok, out) = run(
        &dir,
        "keys",
        &[
            "keys",
            "--out",
            dir.join("keys").to_str().unwrap(),
            "--agents",
            "2",
        ],
    );
    assert!(ok, "{out}");
    let tag = format!("h{}", std::process::id() % 100_000);
    let hosts = Hosts::new(
        &tag,
        &[
            ("dyn", "10.77.0.1"),
            ("gnd", "10.77.0.2"),
            ("d1", "10.77.0.11"),
            ("d2", "10.77.0.12"),
        ],
    );
    let ns = |n: &str| format!("{tag}-{n}");
    let mut dynamics = host(
        "dynamics host",
        &ns("dyn"),
        &dir.join("dynamics.toml"),
        &dir.join("dynamics.out"),
    );
    let mut ground = host(
        "ground host",
        &ns("gnd"),
        &dir.join("ground.toml"),
        &dir.join("ground.out"),
    );
    std::thread::sleep(Duration::from_millis(500));
    let mut d1 = host(
        "deputy 1 host",
        &ns("d1"),
        &dir.join("deputy-1.toml"),
        &dir.join("d1.out"),
    );
    let mut d2 = host(
        "deputy 2 host",
        &ns("d2"),
        &dir.join("deputy-2.toml"),
        &dir.join("d2.out"),
    );
    wait_for_log(
        &dir.join("d2.out"),
        "link nominal deputy=2 link=ground",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_secs(1));
    // Cut ground host ↔ deputy 2's host (both directions), then heal.
    ip(&[
        "-n",
        &ns("gnd"),
        "route",
        "add",
        "blackhole",
        "10.77.0.12/32",
    ]);
    ip(&["-n", &ns("d2"), "route", "add", "blackhole", "10.77.0.2/32"]);
    std::thread::sleep(Duration::from_secs(3));
    ip(&[
        "-n",
        &ns("gnd"),
        "route",
        "del",
        "blackhole",
        "10.77.0.12/32",
    ]);
    ip(&["-n", &ns("d2"), "route", "del", "blackhole", "10.77.0.2/32"]);
    assert!(dynamics.wait(LONG).success(), "{}", dynamics.output());
    assert!(
        d1.wait(Duration::from_secs(30)).success(),
        "{}",
        d1.output()
    );
    assert!(
        d2.wait(Duration::from_secs(30)).success(),
        "{}",
        d2.output()
    );
    // The station runs until stopped.
    ground.terminate();
    assert!(
        ground.wait(Duration::from_secs(20)).success(),
        "{}",
        ground.output()
    );
    drop(hosts);

    let world = read_json(&dir.join("out/world.json"));
    assert_eq!(world["end_reason"], "max-time", "{world}");
    let b = &world["breaches"];
    for k in [
        "chief_collision",
        "deputy_collision",
        "keep_out",
        "fuel_budget",
    ] {
        assert_eq!(b[k], 0, "{k}: {b}");
    }
    let g = read_json(&dir.join("out/ground.json"));
    let dep = |id: u64| -> &Value {
        g["deputies"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["id"] == id)
            .unwrap()
    };
    // Nothing of deputy 2's telemetry is missing at the ground.
    assert_eq!(dep(2)["missing"], serde_json::json!([]), "{}", dep(2));
    assert_eq!(dep(1)["telemetry_messages"], dep(2)["telemetry_messages"]);
    // The station saw deputy 2's link go lost and come back; deputy 1's not.
    let link = |id: u64| -> &Value {
        g["links"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["peer"] == serde_json::json!({ "deputy": id }))
            .unwrap()
    };
    let tos = |l: &Value| -> Vec<String> {
        l["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["to"].as_str().unwrap().to_string())
            .collect()
    };
    let t2 = tos(link(2));
    assert!(t2.iter().any(|t| t == "lost"), "{t2:?}");
    let after_cut = t2.iter().rposition(|t| t == "lost").unwrap();
    assert!(t2[after_cut..].iter().any(|t| t == "nominal"), "{t2:?}");
    let t1 = tos(link(1));
    // (Lost at the very end, when it exits, or not: the station may stop first.)
    assert!(t1[..t1.len() - 1].iter().all(|t| t != "lost"), "{t1:?}");
    // Deputy 2's crosslink to deputy 1 was not on the cut path.
    let a2 = read_json(&dir.join("out/agent-2.json"));
    let cross = a2["links"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["peer"] == serde_json::json!({ "deputy": 1 }))
        .unwrap();
    assert_eq!(cross["transitions"].as_array().unwrap().len(), 1, "{cross}");
}

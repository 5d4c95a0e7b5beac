//! `halo host FILE`: run the one process a host's role file names
//! (`deploy/hosts/*.toml`): the dynamics server, the ground station or a
//! deputy, with the endpoints, keys and scenario written down once per
//! host. The same binary on every host; the role file is all that differs.

use anyhow::Context;
use clap::Args;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "A role file (paths in it are relative to the file):\n\n  \
role = \"agent\"                      # dynamics | ground | agent\n  \
mission = \"demo\"                    # the zenoh namespace, the same on every host\n  \
scenario = \"scenario.toml\"          # the same file on every host (checked at join)\n  \
plant = \"tcp/10.77.0.1:7450\"        # the dynamics server listens here; deputies connect\n  \
radio = \"tcp/10.77.0.2:7451\"        # the ground station listens here; deputies connect\n  \
out = \"out\"                         # reports (world.json, ground.json, agent-<id>.json)\n  \
lease_ms = 10000                    # optional, the same on every host\n  \
zenoh_cfg = []                      # optional extra zenoh settings, KEY=JSON5\n  \
id = 1                              # agent: its deputy id\n  \
crosslink = \"tcp/10.77.0.11:7460\"   # agent: where its crosslinks listen\n  \
peers = [\"tcp/10.77.0.10:7460\"]     # agent: neighbours it connects to\n  \
plant_key_file = \"keys/plant-key-1\" # agent: from `halo keys`\n  \
radio_login_file = \"keys/radio-deputy-1\"  # agent: its radio login, from `halo keys`\n  \
fleet_login_file = \"keys/fleet\"     # agent: the crosslinks' login, from `halo keys`\n  \
radio_users_file = \"keys/radio-users\"    # ground: the radio's logins, from `halo keys`\n  \
insecure = false                    # ground: true serves the radio without logins (not with radio_users_file)\n  \
plant_secret_file = \"keys/plant-secret\"  # dynamics: from `halo keys`\n\n\
Examples: deploy/hosts/ (README → Deploying to several hosts)."
)]
pub struct HostArgs {
    /// The role file.
    pub file: PathBuf,
    /// Print the command it runs instead of running it.
    #[arg(long)]
    pub dry_run: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
enum Role {
    Dynamics,
    Ground,
    Agent,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RoleFile {
    role: Role,
    mission: String,
    scenario: PathBuf,
    plant: String,
    radio: String,
    out: Option<PathBuf>,
    lease_ms: Option<u64>,
    #[serde(default)]
    zenoh_cfg: Vec<String>,
    id: Option<u32>,
    crosslink: Option<String>,
    #[serde(default)]
    peers: Vec<String>,
    plant_key_file: Option<PathBuf>,
    plant_secret_file: Option<PathBuf>,
    radio_login_file: Option<PathBuf>,
    fleet_login_file: Option<PathBuf>,
    radio_users_file: Option<PathBuf>,
    #[serde(default)]
    insecure: bool,
}

/// The `halo` arguments the role file stands for.
fn argv(file: &Path, r: &RoleFile) -> anyhow::Result<Vec<String>> {
    let dir = file.parent().unwrap_or(Path::new("."));
    let path = |p: &Path| dir.join(p).display().to_string();
    let mut a: Vec<String> = match r.role {
        Role::Dynamics => vec!["dynamics".into()],
        Role::Ground => vec!["ground".into(), "serve".into()],
        Role::Agent => {
            let id = r.id.context("an agent's role file needs `id`")?;
            vec!["agent".into(), "--id".into(), id.to_string()]
        }
    };
    a.extend(["--scenario".into(), path(&r.scenario)]);
    a.extend([
        "--mission".into(),
        r.mission.clone(),
        "--plant".into(),
        r.plant.clone(),
        "--radio".into(),
        r.radio.clone(),
    ]);
    if let Some(l) = r.lease_ms {
        a.extend(["--lease-ms".into(), l.to_string()]);
    }
    for z in &r.zenoh_cfg {
        a.extend(["--zenoh-cfg".into(), z.clone()]);
    }
    if let Some(o) = &r.out {
        a.extend(["--out".into(), path(o)]);
    }
    let only = |what: &str, set: bool, role: &str| -> anyhow::Result<()> {
        anyhow::ensure!(!set, "`{what}` is for {role} role files only");
        Ok(())
    };
    if !matches!(r.role, Role::Agent) {
        only("id", r.id.is_some(), "agent")?;
        only(
            "crosslink",
            r.crosslink.is_some() || !r.peers.is_empty(),
            "agent",
        )?;
        only("plant_key_file", r.plant_key_file.is_some(), "agent")?;
        only("radio_login_file", r.radio_login_file.is_some(), "agent")?;
        only("fleet_login_file", r.fleet_login_file.is_some(), "agent")?;
    }
    if !matches!(r.role, Role::Ground) {
        only("radio_users_file", r.radio_users_file.is_some(), "ground")?;
        only("insecure", r.insecure, "ground")?;
    }
    if !matches!(r.role, Role::Dynamics) {
        only(
            "plant_secret_file",
            r.plant_secret_file.is_some(),
            "dynamics",
        )?;
    }
    match r.role {
        Role::Agent => {
            if let Some(c) = &r.crosslink {
                a.extend(["--crosslink".into(), c.clone()]);
            }
            for p in &r.peers {
                a.extend(["--peer".into(), p.clone()]);
            }
            if let Some(k) = &r.plant_key_file {
                a.extend(["--plant-key-file".into(), path(k)]);
            }
            if let Some(k) = &r.radio_login_file {
                a.extend(["--radio-login".into(), path(k)]);
            }
            if let Some(k) = &r.fleet_login_file {
                a.extend(["--fleet-login".into(), path(k)]);
            }
        }
        Role::Dynamics => {
            if let Some(k) = &r.plant_secret_file {
                a.extend(["--plant-secret-file".into(), path(k)]);
            }
        }
        Role::Ground => match (&r.radio_users_file, r.insecure) {
            (Some(_), true) => anyhow::bail!(
                "a ground role file has either `radio_users_file` or `insecure = true`, not both"
            ),
            (Some(f), false) => a.extend(["--radio-users".into(), path(f)]),
            (None, true) => a.push("--insecure".into()),
            (None, false) => {}
        },
    }
    Ok(a)
}

pub fn run(args: HostArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let r: RoleFile = toml::from_str(&text).with_context(|| {
        format!(
            "{} is not a role file (see `halo host --help`)",
            args.file.display()
        )
    })?;
    let a = argv(&args.file, &r)?;
    if args.dry_run {
        println!("halo {}", a.join(" "));
        return Ok(ExitCode::SUCCESS);
    }
    let exe = std::env::current_exe().context("cannot find the halo executable")?;
    // Become that process: same pid, signals and exit status.
    let err = std::os::unix::process::CommandExt::exec(std::process::Command::new(exe).args(&a));
    Err(anyhow::anyhow!("cannot run halo {}: {err}", a.join(" ")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> RoleFile {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn the_example_role_files_stand_for_their_commands() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("hosts");
        for (file, role, extra) in [
            ("dynamics.toml", "dynamics", "keys/plant-secret"),
            ("ground.toml", "ground serve", "keys/radio-users"),
            (
                "deputy-2.toml",
                "agent --id 2",
                "--peer tcp/10.77.0.11:7460",
            ),
            ("deputy-2.toml", "agent --id 2", "keys/radio-deputy-2"),
            ("deputy-1.toml", "agent --id 1", "--fleet-login"),
        ] {
            let path = dir.join(file);
            let r = parse(&std::fs::read_to_string(&path).unwrap());
            let a = argv(&path, &r).unwrap().join(" ");
            assert!(a.starts_with(role), "{file}: {a}");
            assert!(a.contains(extra), "{file}: {a}");
            assert!(
                a.contains("--mission demo --plant tcp/10.77.0.1:7450"),
                "{file}: {a}"
            );
        }
    }

    #[test]
    fn a_field_of_another_role_is_refused() {
        let base = "mission = \"m\"\nscenario = \"s.toml\"\nplant = \"tcp/1.2.3.4:1\"\nradio = \"tcp/1.2.3.4:2\"\n";
        let r = parse(&format!("role = \"ground\"\nid = 3\n{base}"));
        let e = argv(Path::new("g.toml"), &r).unwrap_err().to_string();
        assert!(e.contains("`id` is for agent role files only"), "{e}");
        let r = parse(&format!(
            "role = \"agent\"\nplant_secret_file = \"k\"\nid = 1\n{base}"
        ));
        let e = argv(Path::new("a.toml"), &r).unwrap_err().to_string();
        assert!(
            e.contains("`plant_secret_file` is for dynamics role files only"),
            "{e}"
        );
        let r = parse(&format!("role = \"agent\"\n{base}"));
        assert!(argv(Path::new("a.toml"), &r)
            .unwrap_err()
            .to_string()
            .contains("needs `id`"));
        assert!(toml::from_str::<RoleFile>(&format!("role = \"moon\"\n{base}")).is_err());
    }
}

//! `halo keys`: plant-bus credentials for a mission spread over hosts, and
//! where the dynamics server and a deputy find theirs.
//!
//! `halo up` needs none of this: it draws a fresh secret per launch and
//! hands it over in the environment ([`crate::launch::plant_keys`]).

use crate::launch::plant_keys::fresh_secret;
pub use crate::launch::plant_keys::{load_key, load_secret};
use anyhow::Context;
use clap::Args;
use halo_proto::DeputyId;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const ABOUT: &str =
    "Write plant-bus credentials and radio logins for a mission run by hand or over several hosts.\n\n\
Only deputy k's own process may command spacecraft k. The dynamics server holds the mission \
secret (`plant-secret`, give it with `halo dynamics --plant-secret-file`); deputy k holds only \
its key (`plant-key-<k>`, `halo agent --id k --plant-key-file`), which tags each actuator \
command; the server refuses and counts every command whose tag does not verify.\n\n\
Radio logins (`user:password` files): `radio-users` is the ground station's list (`halo ground serve \
--radio-users`); `radio-deputy-<k>` is deputy k's (`halo agent --radio-login`), `radio-operator` the \
operator's and `radio-observer` a read-only one (`halo ground … --radio-login`); `fleet` is the \
crosslinks' (`halo agent --fleet-login`). Copy each file to the host that needs it only. `halo up` \
needs none of this: it makes fresh credentials each launch.";

#[derive(Debug, Args)]
#[command(about = ABOUT, long_about = ABOUT)]
pub struct KeysArgs {
    /// Folder to write plant-secret, plant-key-1 … plant-key-N and the radio logins into (files mode 0600).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of deputies (ids 1..=N).
    #[arg(long, default_value_t = 3)]
    pub agents: u32,
    /// Print the written paths as JSON.
    #[arg(long)]
    pub json: bool,
}

fn write_private(path: &Path, text: &str) -> anyhow::Result<()> {
    Ok(halo_link::auth::write_private(path, &format!("{text}\n"))?)
}

pub fn run(args: KeysArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(args.agents >= 1, "--agents must be ≥ 1");
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let secret = fresh_secret()?;
    let secret_path = args.out.join("plant-secret");
    write_private(&secret_path, &secret.to_hex())?;
    let mut keys = Vec::new();
    for k in 1..=args.agents {
        let p = args.out.join(format!("plant-key-{k}"));
        write_private(&p, &secret.key_for(DeputyId(k)).to_hex())?;
        keys.push(p);
    }
    let radio = halo_link::auth::RunLogins::generate(&args.out, args.agents)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "secret": secret_path,
                "keys": keys,
                "radio_users": radio.dictionary,
                "radio_deputies": radio.deputies,
                "radio_operator": radio.operator,
                "radio_observer": radio.observer,
                "fleet": radio.fleet,
            })
        );
    } else {
        println!(
            "mission secret (dynamics server only): {}",
            secret_path.display()
        );
        for (k, p) in keys.iter().enumerate() {
            println!(
                "deputy {} key (its host only):        {}",
                k + 1,
                p.display()
            );
        }
        println!(
            "radio logins (ground station only):   {}",
            radio.dictionary.display()
        );
        for (k, p) in radio.deputies.iter().enumerate() {
            println!(
                "deputy {} radio login (its host only): {}",
                k + 1,
                p.display()
            );
        }
        println!(
            "operator radio login:                 {}",
            radio.operator.display()
        );
        println!(
            "observer radio login (read-only):     {}",
            radio.observer.display()
        );
        println!(
            "crosslink login (every deputy):       {}",
            radio.fleet.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

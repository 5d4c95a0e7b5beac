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
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const ABOUT: &str =
    "Write plant-bus credentials for a mission run by hand or over several hosts.\n\n\
Only deputy k's own process may command spacecraft k. The dynamics server holds the mission \
secret (`plant-secret`, give it with `halo dynamics --plant-secret-file`); deputy k holds only \
its key (`plant-key-<k>`, `halo agent --id k --plant-key-file`), which tags each actuator \
command; the server refuses and counts every command whose tag does not verify. Copy each key \
file to its deputy's host only. `halo up` needs none of this: it makes fresh credentials each \
launch.";

#[derive(Debug, Args)]
#[command(about = ABOUT, long_about = ABOUT)]
pub struct KeysArgs {
    /// Folder to write plant-secret and plant-key-1 … plant-key-N into (files mode 0600).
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
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    writeln!(f, "{text}").with_context(|| format!("cannot write {}", path.display()))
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
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "secret": secret_path, "keys": keys })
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
    }
    Ok(ExitCode::SUCCESS)
}

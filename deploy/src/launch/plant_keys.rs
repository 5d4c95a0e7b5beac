//! Plant-bus credentials: where the dynamics server and a deputy find
//! theirs, and a fresh mission secret for a launch (`halo keys` writes them
//! to files for runs by hand).

use anyhow::Context;
use halo_proto::actuator::{PlantKey, PlantSecret};
use std::io::Read;
use std::path::Path;

/// The dynamics server's mission secret, 64 hex digits.
pub const SECRET_ENV: &str = "HALO_PLANT_SECRET";
/// One deputy's plant key, 64 hex digits.
pub const KEY_ENV: &str = "HALO_PLANT_KEY";

/// 32 bytes from the kernel's CSPRNG.
pub fn fresh_secret() -> anyhow::Result<PlantSecret> {
    let mut b = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .context("cannot read /dev/urandom for the plant-bus secret")?;
    Ok(PlantSecret::from_bytes(b))
}

fn read_hex(file: Option<&Path>, env: &str) -> anyhow::Result<Option<String>> {
    let from_env = std::env::var(env).ok().filter(|v| !v.trim().is_empty());
    match (file, from_env) {
        (Some(_), Some(_)) => {
            anyhow::bail!("give the plant credential once: both a file and {env} are set")
        }
        (Some(f), None) => std::fs::read_to_string(f)
            .with_context(|| format!("cannot read {}", f.display()))
            .map(Some),
        (None, v) => Ok(v),
    }
}

/// The server's secret from `--plant-secret-file` or [`SECRET_ENV`].
pub fn load_secret(file: Option<&Path>) -> anyhow::Result<Option<PlantSecret>> {
    read_hex(file, SECRET_ENV)?
        .map(|t| PlantSecret::from_hex(&t).context("bad plant-bus secret"))
        .transpose()
}

/// A deputy's key from `--plant-key-file` or [`KEY_ENV`].
pub fn load_key(file: Option<&Path>) -> anyhow::Result<Option<PlantKey>> {
    read_hex(file, KEY_ENV)?
        .map(|t| PlantKey::from_hex(&t).context("bad plant key"))
        .transpose()
}

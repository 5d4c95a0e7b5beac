//! One module per `halo` subcommand: its arguments and its handler.

pub mod agent;
pub mod bench;
pub mod chaos;
pub mod coa;
pub mod compare;
pub mod console;
pub mod dynamics;
pub mod eval;
pub mod fault;
pub mod ground;
pub mod host;
pub mod keys;
pub mod montecarlo;
pub mod pareto;
pub mod policies;
pub mod rta;
pub mod scenario;
pub mod script;
pub mod train;
pub mod up;
pub mod verify;
pub mod watch;

use anyhow::Context;

/// The async runtime of the network roles (zenoh needs the multi-thread flavour).
pub fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")
}

/// Warn when a benchmark runs in a debug build.
pub fn warn_if_debug(what: &str) {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; benchmark with `cargo run --release -- {what} ...`");
    }
}

/// The newest folder under `runs/` whose launcher is still listening (it
/// has a `control.sock`): the mission `halo ground …` and `halo fault`
/// talk to by default.
pub fn newest_live_run() -> anyhow::Result<std::path::PathBuf> {
    let mut runs: Vec<std::path::PathBuf> = std::fs::read_dir("runs")
        .context("no runs/ folder here (no `halo up` was started from this folder); give --run DIR, or --mission and --radio")?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("control.sock").exists())
        .collect();
    runs.sort();
    runs.pop()
        .context("no running mission under runs/ (none has a control.sock); start one with `halo up`, or give --run DIR, or --mission and --radio")
}

/// Print `value` as one JSON line, or pretty for people.
pub fn emit(value: &serde_json::Value, json_out: bool) {
    if json_out {
        println!("{value}");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(value).unwrap_or_default()
        );
    }
}

/// This run's provenance for a manifest: the revision this binary was built
/// from and the command line, exactly.
pub fn provenance() -> halo_learn::Provenance {
    halo_learn::Provenance {
        git_rev: git_rev(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    }
}

/// The git revision of the checkout this binary was built from (not the
/// working directory's), with `+dirty` when its source (anything outside `models/`) has uncommitted changes;
/// `unknown` without git or the checkout.
fn git_rev() -> String {
    let src = env!("CARGO_MANIFEST_DIR");
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(src)
            .args(args)
            .output()
            .ok()
    };
    let Some(rev) = git(&["rev-parse", "--short=12", "HEAD"])
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    else {
        return "unknown".into();
    };
    // The policies under models/ are data, not source: an evaluation that
    // writes its metrics into a manifest does not make the next one dirty.
    let dirty = git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ":/",
        ":(top,exclude)models",
    ])
    .is_some_and(|o| o.status.success() && !o.stdout.is_empty());
    if dirty {
        format!("{rev}+dirty")
    } else {
        rev
    }
}

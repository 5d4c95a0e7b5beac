//! `halo`: one binary, one subcommand per role. See `halo --help`.

mod bench;
mod children;
mod cli;
mod learn_cli;
mod roles;
mod rta_cli;
mod up;

use clap::Parser;
use std::sync::atomic::{AtomicU64, Ordering};

/// The system allocator, counting allocations (for `halo bench nncs`).
struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: defers every call to the system allocator unchanged.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Heap allocations made by this process so far.
pub fn alloc_count() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    let default_filter = match &cli.command {
        // The launcher shows a progress bar; keep its own log quiet.
        cli::Command::Up(_)
        | cli::Command::Bench(_)
        | cli::Command::Train(_)
        | cli::Command::Eval(_)
        | cli::Command::Policies { .. } => "warn",
        // An operator command prints its outcome; zenoh's session chatter is noise.
        cli::Command::Ground(g) if matches!(g.command, cli::GroundCommand::Rta { .. }) => {
            "warn,zenoh=error"
        }
        _ => "info",
    };
    // An empty RUST_LOG counts as unset.
    let filter = match std::env::var("RUST_LOG") {
        Ok(v) if !v.trim().is_empty() => tracing_subscriber::EnvFilter::try_new(v)
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter)),
        _ => tracing_subscriber::EnvFilter::new(default_filter),
    };
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match roles::dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

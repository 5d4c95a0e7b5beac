//! `halo`: one binary, one subcommand per role. See `halo --help`.

mod args;
mod cli;
mod cmd;
mod launch;
mod progress;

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
    use cli::Command;
    let cli = cli::Cli::parse();
    let default_filter = match &cli.command {
        // The launcher shows a progress bar; keep its own log quiet.
        Command::Up(_)
        | Command::Bench(_)
        | Command::Train(_)
        | Command::Eval(_)
        | Command::Compare(_)
        | Command::Pareto(_)
        | Command::Montecarlo(_)
        | Command::Policies(_)
        | Command::Fault(_)
        | Command::Chaos(_) => "warn",
        // An operator command prints its outcome; zenoh's session chatter is noise.
        Command::Ground(g) if !matches!(g.command, cmd::ground::GroundCommand::Serve { .. }) => {
            // A refused login is said by halo itself (`LinkError::Refused`).
            "warn,zenoh=error,zenoh_transport::unicast::establishment=off"
        }
        // A deputy's crosslinks are zenoh peers with gossip off on purpose
        // (only the configured links, no relays): zenoh warns about that at
        // every start, which is noise here.
        // A refused radio login is said by the deputy itself (rate-limited).
        Command::Agent(_) => {
            "info,zenoh::net::routing::hat::peer=error,zenoh_transport::unicast::establishment=off"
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
    if matches!(
        cli.command,
        Command::Scenario(_) | Command::Rta(_) | Command::Policies(_)
    ) {
        quiet_on_broken_pipe();
    }
    let result = match cli.command {
        Command::Up(a) => cmd::up::run(a),
        Command::Dynamics(a) => cmd::dynamics::run(a),
        Command::Agent(a) => cmd::agent::run(a),
        Command::Ground(a) => cmd::ground::run(a),
        Command::Fault(a) => cmd::fault::run(a),
        Command::Host(a) => cmd::host::run(a),
        Command::Chaos(a) => cmd::chaos::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Scenario(a) => cmd::scenario::run(a),
        Command::Rta(a) => cmd::rta::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Pareto(a) => cmd::pareto::run(a),
        Command::Policies(a) => cmd::policies::run(a),
        Command::Keys(a) => cmd::keys::run(a),
        Command::Montecarlo(a) => cmd::montecarlo::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// For commands that only print (no network): die quietly on a closed pipe
/// (`halo rta constraints | head`) instead of panicking in println!. Network
/// roles keep Rust's default (SIGPIPE ignored) so a dropped TCP peer is an
/// error, not a signal.
fn quiet_on_broken_pipe() {
    // SAFETY: resetting a signal disposition before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

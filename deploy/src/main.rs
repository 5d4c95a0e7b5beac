//! `halo`: one binary, one subcommand per role. See `halo --help`.

mod bench;
mod children;
mod cli;
mod roles;
mod rta_cli;
mod up;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    let default_filter = match &cli.command {
        // The launcher shows a progress bar; keep its own log quiet.
        cli::Command::Up(_) | cli::Command::Bench(_) => "warn",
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

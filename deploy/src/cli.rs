//! The `halo` command line: the subcommands, each defined with its handler
//! in its own module under [`crate::cmd`] (the argument groups several of
//! them share are [`crate::args`]).

use crate::cmd;
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "halo",
    version,
    about = "Safe, supervised multi-satellite proximity operations",
    long_about = "halo runs deputy spacecraft around a chief: a dynamics server owns the physics, each deputy is its own \
process, and a ground station supervises them, all over zenoh.\n\n\
Start here:\n  halo up                      fly the default mission (3 deputies, lockstep) and print a summary\n  \
halo up --agents 5 --tumble chaotic\n  halo scenario default        print the commented default scenario\n  \
halo policies                list the shipped policy sets\n\n\
Set RUST_LOG (e.g. RUST_LOG=halo_agent=debug) for more detail."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Launch a whole mission on this machine: dynamics server, ground station and N deputies as separate processes.
    Up(cmd::up::UpArgs),
    /// Run the dynamics server (plant-bus router, world, clock).
    Dynamics(cmd::dynamics::DynamicsArgs),
    /// Run one deputy's flight software.
    ///
    /// Exit status: 0 when the mission ends or the deputy is stopped (SIGINT,
    /// SIGTERM); 3 when no sensor data came for `agents.plant_lost_exit_s`
    /// (60 s: the dynamics server gone, hung or cut off; it commands no
    /// thrust meanwhile); 1 on any other error.
    Agent(cmd::agent::AgentArgs),
    /// Ground station: serve, or command a running one.
    Ground(cmd::ground::GroundArgs),
    /// Run the process a host's role file names (dynamics server, ground station or a deputy): one binary on every host.
    Host(cmd::host::HostArgs),
    /// Inject a fault (a link cut, stalled or slowed; a process killed, paused or restarted) into a running `halo up` mission.
    Fault(cmd::fault::FaultArgs),
    /// Fly a matrix of fault scenarios (each a whole mission in its own network namespace) and judge each: collisions, breaches, records lost, detection and recovery times.
    Chaos(cmd::chaos::ChaosArgs),
    /// Benchmarks; each prints one JSON object on stdout with --json.
    Bench(cmd::bench::BenchArgs),
    /// Print or check scenario files.
    Scenario(cmd::scenario::ScenarioArgs),
    /// Run time assurance: filter cases from stdin, read the constraints' help cards.
    Rta(cmd::rta::RtaArgs),
    /// Train a policy set: its NNCS (`--task waypoint --algo ppo`), then its planner (`--task inspection-multi --algo dqn`).
    Train(cmd::train::TrainArgs),
    /// Evaluate a policy set or a classical controller over seeded episodes, in process (no zenoh).
    Eval(cmd::eval::EvalArgs),
    /// Compare two evaluations on the same seeds (`halo eval --per-episode` files), seed by seed, with the sign test.
    Compare(cmd::compare::CompareArgs),
    /// Controllers on the plane of fleet Δv against time to 95 % (per-episode files): the Pareto front per fleet size, and a PNG.
    Pareto(cmd::pareto::ParetoArgs),
    /// Safety Monte Carlo off the nominal model (adversaries, J2, noise, latency, mixed cooperation, thruster failures, then loss of all thrust), judged on the true state.
    Montecarlo(cmd::montecarlo::MonteCarloArgs),
    /// Write plant-bus credentials (mission secret, one key per deputy) for a mission run over several hosts.
    Keys(cmd::keys::KeysArgs),
    /// List the policy sets found under models/ (see `halo policies --help` for where it looks) with their metrics.
    Policies(cmd::policies::PoliciesArgs),
}

//! `halo ground`: the ground station (`serve`) and the operator's console
//! to a running one: `status`, `timeline`, `history` (questions the
//! station answers from what it knows) and `rta` (commands to a deputy).

use super::console::{self, Ask, RtaAction, ToDeputy};
use anyhow::Context;
use clap::{Args, Subcommand};
use halo_link::NetArgs;
use halo_proto::command::{CommandBody, OverrideCommand};
use halo_proto::operator::StationQuery;
use halo_proto::DeputyId;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct GroundArgs {
    #[command(subcommand)]
    pub command: GroundCommand,
}

#[derive(Debug, Subcommand)]
pub enum GroundCommand {
    /// The fleet at a glance: one row per deputy (mode, policy, range and
    /// speed, Δv used and budget, points and fleet coverage, RTA
    /// interventions in the last minute and in all with the binding
    /// constraints, link states).
    #[command(
        after_help = "Examples:\n  halo ground status                    the newest running mission under runs/\n  \
        halo ground status --run runs/20261218T101500Z-4242 --json\n  \
        halo ground status --run DIR --radio-login DIR/auth/radio-observer   (a read-only login)\n  \
        halo ground status --mission M --radio tcp/127.0.0.1:PORT --radio-login keys/radio-operator\n\n\
        Exit status: 0 answered, 2 no station answered (the mission is not running? a login it refuses?) or bad input."
    )]
    Status {
        #[command(flatten)]
        ask: Ask,
    },
    /// A live dashboard of the fleet: the status rows, every link, the RTA timeline; refreshing in place.
    Watch(super::watch::WatchArgs),
    /// When and why the RTA intervened: time, deputy, the binding
    /// constraints with their barrier value h, the size of the correction,
    /// the fallback.
    #[command(
        after_help = "Examples:\n  halo ground timeline\n  halo ground timeline --deputy 2 --since 1200\n  \
        halo ground timeline --json"
    )]
    Timeline {
        #[command(flatten)]
        ask: Ask,
        /// Only this deputy.
        #[arg(long)]
        deputy: Option<u32>,
        /// Only entries at or after this mission time, s.
        #[arg(long, value_name = "T")]
        since: Option<f64>,
    },
    /// Every command the station sent: operator, sequence number, time,
    /// outcome and reason, sends (1 + resends).
    #[command(after_help = "Examples:\n  halo ground history\n  halo ground history --json")]
    History {
        #[command(flatten)]
        ask: Ask,
    },
    /// Serve as the radio router and telemetry sink until stopped.
    #[command(
        after_help = "Examples:\n  halo keys --out keys --agents 3          (logins for a mission by hand)\n  \
        halo ground serve --radio-users keys/radio-users --mission demo --radio tcp/0.0.0.0:7451\n  \
        halo ground serve --insecure ...         (no logins: anyone reaching the endpoint commands the fleet)\n\n\
        With --radio-users the station admits only those logins, each limited to its role by the name: \
        deputy-<k> (its own records and commands), operator[-name] (commands and questions), \
        observer[-name] (questions only). `halo up` makes fresh logins per run in its run folder's auth/."
    )]
    Serve {
        #[command(flatten)]
        net: NetArgs,
        /// The radio's logins, a `user:password` file (zenoh's dictionary
        /// format; `halo keys` writes `radio-users`). Every client must log
        /// in, and may do only what its login's role allows.
        #[arg(long, value_name = "FILE", conflicts_with = "insecure")]
        radio_users: Option<PathBuf>,
        /// Serve the radio without logins or access control: anyone who can
        /// reach the endpoint may command every deputy. Logged as a warning.
        #[arg(long)]
        insecure: bool,
        /// Write telemetry.jsonl and ground.json here.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// The mission's scenario file: the station takes its `[links]`
        /// settings (heartbeat period, degraded and lost thresholds).
        /// Default: the built-in scenario's.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
    },
    /// Operator: show, explain or retune a flying deputy's RTA through the running ground station.
    #[command(
        after_help = "Examples (the newest running mission under runs/; or --run DIR; or --mission M --radio R):\n  \
        halo ground rta --deputy 2 show\n  \
        halo ground rta --deputy 2 explain keep_in_zone\n  \
        halo ground rta --run runs/20261218T101500Z-4242 --deputy 2 set speed_limit v0_mps 0.3\n  \
        halo ground rta --deputy 2 disable sun_keep_out\n  \
        halo ground rta --deputy 2 priority passively_safe keep_in_zone ...\n\n\
        Exit status: 0 applied, 1 refused by the deputy (the reason is printed; nothing changed), \
        2 no answer or bad input.\n\
        `halo rta constraints` lists every constraint and parameter with units and ranges."
    )]
    Rta {
        #[command(flatten)]
        to: ToDeputy,
        #[command(subcommand)]
        action: RtaAction,
    },
    /// Operator: the policy sets and controllers a deputy can fly, and switching one in flight.
    #[command(
        after_help = "Examples:\n  halo ground policy list\n  halo ground policy set --deputy 2 fuel-saver\n  \
        halo ground policy set --deputy 3 baseline\n\n\
        The deputy loads and checks the policy set (its networks' shapes and hashes) itself and refuses, \
        keeping what it flies, if it is missing or not a flight policy of this build."
    )]
    Policy {
        #[command(subcommand)]
        action: PolicyAction,
    },
    /// Operator: fly an override instead of the deputy's own primary, through its RTA, until `release`.
    #[command(after_help = "Examples:\n  halo ground override --deputy 2 hold\n  \
        halo ground override --deputy 2 goto 0 120 30      (Hill's frame, m)\n  \
        halo ground override --deputy 2 burn 0.05 0 0      (Δv, Hill's frame, m/s)\n  \
        halo ground override --deputy 2 park\n  halo ground release --deputy 2\n\n\
        The RTA filters an override like any primary. The answer comes after the override's first tick and says \
        whether the RTA modified it then (by how much, which constraints bound); `halo ground timeline --deputy N` \
        shows every later change.")]
    Override {
        #[command(flatten)]
        to: ToDeputy,
        #[command(subcommand)]
        what: OverrideAction,
    },
    /// Operator: end a deputy's override; its own primary flies again, planning afresh.
    Release {
        #[command(flatten)]
        to: ToDeputy,
    },
    /// Operator: courses of action for a deputy, each flown ahead from the fleet's state with the
    /// same world, flight software and RTA; select one; check a prediction against the flight.
    #[command(
        after_help = "Examples:\n  halo ground coa --deputy 2                       every course, 300 s ahead, least Δv first\n  \
        halo ground coa --deputy 2 --prefer time --horizon 600 --plan low-pass.toml\n  \
        halo ground coa --deputy 2 --json                (every predicted point)\n  \
        halo ground coa --deputy 2 select 5              fly course 5; its prediction is saved in RUN/coa/\n  \
        halo ground coa check runs/RUN/coa/deputy-2-tick-412.json\n\n\
        Courses: each policy set installed here, the classical controllers (baseline, nmt, none), park, abort, \
        and --plan FILE, a manual plan:\n\n  \
        name = \"low pass\"\n  arrive_m = 2.0                 # within this of a waypoint (and nearly stopped): the next\n  \
        [[waypoint]]\n  r_hill_m = [0.0, 120.0, 30.0]  # Hill's frame, m\n  [[waypoint]]\n  r_hill_m = [-80.0, 0.0, 0.0]\n\n\
        The seed is each deputy's flight-software journal (its inputs since it started: replayed, the very state it \
        has) and the dynamics server's world journal (RUN/world.journal: this needs the run folder). The prediction \
        does not know the sensor noise to come. In lockstep without noise the selected course's prediction is the \
        flight to the bit; `coa check` says how far it is otherwise.\n\n\
        Exit status: 0 done; 1 the deputy refused the course; 2 no answer, no run folder, or bad input."
    )]
    Coa(super::coa::CoaArgs),
    /// Operator: run a list of commands to one deputy (TOML), each after the previous one's outcome.
    #[command(
        after_help = "A script (every line is checked before anything is sent; a bad one is named by its line):\n\n  \
        [[step]]\n  command = \"override goto 0 120 30\"   # the words of `halo ground`\n  \
        wait = \"applied\"     # applied (default) | answered (a refusal goes on) | sent\n  \
        timeout_s = 5.0       # its wait for an outcome\n\n  \
        [[step]]\n  command = \"release\"\n  delay_s = 30.0        # seconds before sending it\n\n\
        Commands: rta show | rta enable C | rta disable C | rta set C PARAM VALUE | rta priority C… | \
        controller NAME | policy set NAME | override hold|park|abort | override goto X Y Z | \
        override burn DX DY DZ | release.\n\n\
        Exit status: 0 every step done; 1 stopped at a refusal; 2 stopped at no answer, or a bad script (nothing sent)."
    )]
    Script {
        #[command(flatten)]
        to: ToDeputy,
        file: PathBuf,
    },
}

#[derive(Debug, Clone, Subcommand)]
pub enum PolicyAction {
    /// The policy sets installed here (models/, $HALO_MODELS) and the classical controllers.
    List {
        #[arg(long)]
        json: bool,
    },
    /// Switch what flies a deputy: a policy set by name, or a controller (baseline, nmt, none, adversarial).
    Set {
        #[command(flatten)]
        to: ToDeputy,
        name: String,
    },
}

#[derive(Debug, Clone, Subcommand)]
pub enum OverrideAction {
    /// Keep the position the deputy is at.
    Hold,
    /// The RTA's passively safe parking orbit.
    Park,
    /// Retreat radially from the chief to 200 m (or stay, if farther) and hold.
    Abort,
    /// Fly to a point of Hill's frame, m, and hold it.
    Goto {
        #[arg(allow_negative_numbers = true)]
        x: f64,
        #[arg(allow_negative_numbers = true)]
        y: f64,
        #[arg(allow_negative_numbers = true)]
        z: f64,
    },
    /// Deliver a Δv, Hill's frame, m/s (at most 5), then coast.
    Burn {
        #[arg(allow_negative_numbers = true)]
        dx: f64,
        #[arg(allow_negative_numbers = true)]
        dy: f64,
        #[arg(allow_negative_numbers = true)]
        dz: f64,
    },
}

pub fn run(args: GroundArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        GroundCommand::Serve {
            net,
            radio_users,
            insecure,
            out,
            scenario,
        } => {
            let gate = match (radio_users, insecure) {
                (Some(f), _) => halo_link::auth::RadioGate::Secured(f),
                (None, true) => halo_link::auth::RadioGate::Insecure,
                (None, false) => anyhow::bail!(
                    "the radio would be open to anyone: give --radio-users FILE (`halo keys --out DIR` writes DIR/radio-users) or, knowingly, --insecure"
                ),
            };
            if let Some(dir) = &out {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            let links = halo_world::scenario::Scenario::load_with(scenario.as_deref(), &[])?.links;
            let report = super::runtime()?.block_on(halo_ground::station::run(
                &net,
                &gate,
                out.as_deref(),
                links,
                halo_link::shutdown_signal(),
            ))?;
            tracing::info!(
                deputies = report.deputies.len(),
                malformed = report.malformed_messages,
                "ground station stopped"
            );
            Ok(ExitCode::SUCCESS)
        }
        GroundCommand::Rta { to, action } => console::rta(to, action),
        GroundCommand::Policy { action } => match action {
            PolicyAction::List { json } => console::policy_list(json),
            PolicyAction::Set { to, name } => {
                let body = match name.parse::<halo_proto::ControllerKind>() {
                    Ok(k) if k != halo_proto::ControllerKind::Nncs => CommandBody::SetController(k),
                    _ => CommandBody::SetPolicy { name },
                };
                console::send(to, body)
            }
        },
        GroundCommand::Override { to, what } => {
            let o = match what {
                OverrideAction::Hold => OverrideCommand::Hold,
                OverrideAction::Park => OverrideCommand::Park,
                OverrideAction::Abort => OverrideCommand::Abort,
                OverrideAction::Goto { x, y, z } => OverrideCommand::Goto {
                    r_hill_m: [x, y, z],
                },
                OverrideAction::Burn { dx, dy, dz } => OverrideCommand::Burn {
                    dv_hill_mps: [dx, dy, dz],
                },
            };
            console::send(to, CommandBody::Override(o))
        }
        GroundCommand::Release { to } => console::send(to, CommandBody::Release),
        GroundCommand::Script { to, file } => super::script::run(to, &file),
        GroundCommand::Coa(a) => super::coa::run(a),
        GroundCommand::Status { ask } => console::question(&ask, StationQuery::Status),
        GroundCommand::Watch(w) => super::watch::run(w),
        GroundCommand::Timeline { ask, deputy, since } => {
            if since.is_some_and(|s| !s.is_finite()) {
                return console::refuse(anyhow::anyhow!(
                    "--since must be a finite mission time, s"
                ));
            }
            let q = StationQuery::Timeline {
                deputy: deputy.map(DeputyId),
                since_t_s: since,
            };
            console::question(&ask, q)
        }
        GroundCommand::History { ask } => console::question(&ask, StationQuery::History),
    }
}

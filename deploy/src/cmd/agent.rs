//! `halo agent`: one deputy's flight software on the plant bus and the radio.

use crate::args::ScenarioArgs;
use clap::Args;
use halo_link::NetArgs;
use halo_proto::DeputyId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct AgentArgs {
    /// Deputy id (≥ 1), unique in the mission.
    #[arg(long)]
    pub id: u32,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub net: NetArgs,
    #[command(flatten)]
    pub crosslink: halo_link::CrosslinkArgs,
    /// Seconds to keep trying to reach the plant bus at start.
    #[arg(long, default_value_t = 30.0)]
    pub plant_patience_s: f64,
    /// Write agent-<id>.json (RTA statistics and link records) here at exit.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// This deputy's plant key (`plant-key-<id>` from `halo keys`), which tags its actuator commands so the dynamics server accepts them. Or set HALO_PLANT_KEY.
    #[arg(long, value_name = "FILE")]
    pub plant_key_file: Option<PathBuf>,
}

pub fn run(args: AgentArgs) -> anyhow::Result<ExitCode> {
    let sc = args.scenario.resolve()?;
    anyhow::ensure!(args.id >= 1, "--id must be ≥ 1");
    anyhow::ensure!(
        args.plant_patience_s.is_finite() && args.plant_patience_s >= 0.0,
        "--plant-patience-s must be a number ≥ 0"
    );
    let opts = halo_agent::AgentOptions {
        id: DeputyId(args.id),
        controller: sc.agents.controller,
        plant_patience: Duration::from_secs_f64(args.plant_patience_s),
        out: args.out.clone(),
        plant_key: super::keys::load_key(args.plant_key_file.as_deref())?,
        crosslink: args.crosslink.clone(),
    };
    let s = super::runtime()?.block_on(halo_agent::run(
        opts,
        sc,
        &args.net,
        halo_link::shutdown_signal(),
    ))?;
    tracing::info!(
        deputy = %s.id,
        ticks = s.ticks,
        end = ?s.end.map(|e| e.reason),
        malformed = s.malformed_messages,
        late_fleet = s.late_fleet_messages,
        radio_dropped = s.radio_dropped,
        radio_unsent = s.radio_unsent,
        records = s.records.numbered,
        records_unacknowledged = s.records.unacknowledged,
        records_dropped = s.records.dropped,
        records_resent = s.records.resent,
        spoofed_fleet_messages = s.spoofed_fleet_messages,
        rta_interventions = s.rta.interventions,
        rta_fallbacks = s.rta.fallbacks,
        "deputy stopped"
    );
    if s.records.unacknowledged > 0 || s.records.dropped > 0 {
        tracing::warn!(
            deputy = %s.id,
            "{} of {} telemetry/RTA records never acknowledged by the ground ({} dropped on board: buffer full)",
            s.records.unacknowledged + s.records.dropped,
            s.records.numbered,
            s.records.dropped
        );
    }
    if let Some(silent_s) = s.plant_lost_after_s {
        eprintln!(
            "error: deputy {}: no sensor data for {silent_s:.1} s (agents.plant_lost_exit_s): {}",
            s.id,
            if s.ticks == 0 {
                format!(
                    "never heard mission `{}` on {}; is --mission right?",
                    args.net.mission, args.net.plant
                )
            } else {
                "the dynamics server is gone, hung or cut off".to_string()
            }
        );
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

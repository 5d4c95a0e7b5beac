//! The operator's side of a ground command: ask the running ground station
//! (a zenoh query on `ground/command`) to send a command to one deputy, and
//! return the deputy's answer.

use crate::station::GroundError;
use halo_link::{self as link, LinkError, NetArgs, Role};
use halo_proto::command::{CommandBody, CommandOutcome};
use halo_proto::operator::OperatorRequest;
use halo_proto::{decode, encode, DeputyId, Keys};
use std::time::Duration;

/// Send `body` to `deputy` through the ground station on `net.radio` and
/// wait up to `timeout` for its outcome (the station's own outcome if the
/// deputy does not answer in time).
pub async fn send(
    net: &NetArgs,
    deputy: DeputyId,
    body: CommandBody,
    timeout: Duration,
) -> Result<CommandOutcome, GroundError> {
    let keys = Keys::new(&net.mission)?;
    let session = link::open(
        "radio",
        Role::Client,
        &net.radio,
        net,
        Duration::from_secs(5),
    )
    .await
    .map_err(|e| GroundError::Unreachable {
        radio: net.radio.clone(),
        reason: e.to_string(),
    })?;
    let timeout_ms = timeout.as_millis().clamp(1, u32::MAX as u128) as u32;
    let req = OperatorRequest {
        deputy,
        body,
        timeout_ms,
    };
    let bytes = encode(&req).map_err(|e| GroundError::Operator(e.to_string()))?;
    // The station answers after the deputy does or after `timeout`: allow it that plus a margin.
    let replies = session
        .get(keys.ground_command())
        .payload(bytes)
        .timeout(timeout + Duration::from_secs(2))
        .await
        .map_err(|e| LinkError::zenoh("query the ground station", e))?;
    let outcome = match replies.recv_async().await {
        Ok(reply) => match reply.result() {
            Ok(sample) => decode::<CommandOutcome>(&sample.payload().to_bytes())
                .map_err(|e| GroundError::Operator(format!("malformed answer from the ground station: {e}"))),
            Err(e) => Err(GroundError::Operator(format!(
                "the ground station refused the request: {}",
                e.payload().try_to_string().unwrap_or_default()
            ))),
        },
        Err(_) => Err(GroundError::Operator(format!(
            "no ground station answered on {} for mission `{}` (is `halo up` or `halo ground serve` running with these settings?)",
            net.radio, net.mission
        ))),
    };
    let _ = session.close().await;
    outcome
}

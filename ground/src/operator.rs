//! The operator's side: ask the running ground station to send a command
//! to one deputy (a zenoh query on `ground/command`) and return the
//! deputy's answer ([`send`]), or ask it about the fleet
//! (`ground/query`: [`ask`]).

use crate::station::GroundError;
use halo_link::auth::Login;
use halo_link::{self as link, LinkError, NetArgs};
use halo_proto::command::{CommandBody, CommandOutcome};
use halo_proto::keys::UserName;
use halo_proto::operator::{
    new_request_id, operator_name, OperatorRequest, StationAnswer, StationQuery,
};
use halo_proto::{decode, encode, DeputyId, Keys};
use std::time::Duration;

/// Send `body` to `deputy` through the ground station on `net.radio` and
/// wait up to `timeout` for its outcome (the station's own outcome if the
/// deputy does not answer in time). While no station answers (one
/// restarting), ask again with the same request id: the deputy applies the
/// command once however often it is forwarded.
pub async fn send(
    net: &NetArgs,
    deputy: DeputyId,
    body: CommandBody,
    timeout: Duration,
) -> Result<CommandOutcome, GroundError> {
    send_request(net, new_request_id(), deputy, body, timeout).await
}

/// [`send`] with the caller's request id ([`new_request_id`]), the same for
/// every attempt: if a station forwarded it before it went away, the deputy
/// answers the retry with its first outcome.
pub async fn send_request(
    net: &NetArgs,
    request: u64,
    deputy: DeputyId,
    body: CommandBody,
    timeout: Duration,
) -> Result<CommandOutcome, GroundError> {
    let keys = Keys::new(&net.mission)?;
    let user = operator_login(net)?;
    let deadline = tokio::time::Instant::now() + timeout;
    let mut attempts = 0u32;
    let outcome = loop {
        attempts += 1;
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        // A session per attempt: a restarted station is a new router.
        let session =
            match link::open_radio(net, CONNECT_WAIT.min(left.max(Duration::from_millis(100))))
                .await
            {
                Ok(s) => s,
                Err(_) if tokio::time::Instant::now() + RETRY_PAUSE < deadline => {
                    tokio::time::sleep(RETRY_PAUSE).await;
                    continue;
                }
                Err(e) => {
                    break Err(GroundError::Unreachable {
                        radio: net.radio.clone(),
                        reason: e.to_string(),
                    })
                }
            };
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        let timeout_ms = left.as_millis().clamp(1, u32::MAX as u128) as u32;
        let req = OperatorRequest {
            request,
            deputy,
            body: body.clone(),
            timeout_ms,
        };
        let bytes = encode(&req).map_err(|e| GroundError::Operator(e.to_string()))?;
        // The station answers after the deputy does or after `left`: allow it that plus a margin.
        let replies = match session
            .get(keys.ground_command(&user))
            .payload(bytes)
            // The reply blocks rather than drops when congested (replies
            // take the query's): a journal (`coa`) is large.
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .timeout(left + Duration::from_secs(2))
            .await
        {
            Ok(r) => r,
            Err(e) => break Err(LinkError::zenoh("query the ground station", e).into()),
        };
        let reply = replies.recv_async().await;
        let _ = session.close().await;
        match reply {
            Ok(reply) => break read_reply::<CommandOutcome>(&reply, "request"),
            // No station answered (none up, or it went away with the query):
            // ask again, with the same request id, until the time is up.
            Err(_) if tokio::time::Instant::now() + RETRY_PAUSE < deadline => {
                tracing::debug!(attempts, request, "no ground station answered; asking again");
                tokio::time::sleep(RETRY_PAUSE).await;
            }
            Err(_) => {
                break Err(GroundError::Operator(format!(
                    "no ground station answered on {} for mission `{}` ({attempts} attempt(s) in {:.1} s; is `halo up` or `halo ground serve` running with these settings?{})",
                    net.radio,
                    net.mission,
                    timeout.as_secs_f64(),
                    not_allowed(net, &user, "send commands")
                )))
            }
        }
    };
    outcome
}

/// Who the operator is to the station: its radio login's user, or (no
/// login: an insecure radio) the account's login name.
fn operator_login(net: &NetArgs) -> Result<UserName, GroundError> {
    match &net.radio_login {
        Some(f) => Ok(Login::load(f)?.user),
        None => Ok(operator_name()),
    }
}

/// What a secured radio's access control may have silently dropped: a
/// query the login's role may not make is never delivered.
fn not_allowed(net: &NetArgs, user: &UserName, what: &str) -> String {
    if net.radio_login.is_none() {
        return String::new();
    }
    match halo_link::auth::RadioRole::of(user) {
        Some(halo_link::auth::RadioRole::Operator) => String::new(),
        Some(halo_link::auth::RadioRole::Observer) if what == "ask the station" => String::new(),
        _ => format!(" The secured radio drops, without an answer, what the login `{user}` may not do: only operator logins {what}."),
    }
}

/// The station's reply: its message, or why it refused the `what`.
fn read_reply<M: halo_proto::Message>(
    reply: &zenoh::query::Reply,
    what: &str,
) -> Result<M, GroundError> {
    match reply.result() {
        Ok(sample) => decode::<M>(&sample.payload().to_bytes()).map_err(|e| {
            GroundError::Operator(format!("malformed answer from the ground station: {e}"))
        }),
        Err(e) => Err(GroundError::Operator(format!(
            "the ground station refused the {what}: {}",
            e.payload().try_to_string().unwrap_or_default()
        ))),
    }
}

/// Pause between attempts while no station answers.
const RETRY_PAUSE: Duration = Duration::from_millis(250);
/// Longest wait for a connection to the station, per attempt.
const CONNECT_WAIT: Duration = Duration::from_secs(5);

/// Ask the ground station on `net.radio` a question about the fleet and
/// wait up to `timeout` for its answer.
pub async fn ask(
    net: &NetArgs,
    question: StationQuery,
    timeout: Duration,
) -> Result<StationAnswer, GroundError> {
    let keys = Keys::new(&net.mission)?;
    let session = link::open_radio(net, timeout.min(CONNECT_WAIT))
        .await
        .map_err(|e| match e {
            LinkError::Refused { .. } => e.into(),
            e => GroundError::Unreachable {
                radio: net.radio.clone(),
                reason: e.to_string(),
            },
        })?;
    let bytes = encode(&question).map_err(|e| GroundError::Operator(e.to_string()))?;
    let replies = session
        .get(keys.ground_query())
        .payload(bytes)
        .timeout(timeout)
        .await
        .map_err(|e| LinkError::zenoh("query the ground station", e));
    let answer = match replies {
        Err(e) => Err(e.into()),
        Ok(r) => match r.recv_async().await {
            Ok(reply) => read_reply::<StationAnswer>(&reply, "question"),
            Err(_) => Err(GroundError::Operator(format!(
                "no ground station answered on {} for mission `{}` within {:.1} s (is the mission still running?{})",
                net.radio,
                net.mission,
                timeout.as_secs_f64(),
                operator_login(net).map(|u| not_allowed(net, &u, "ask the station")).unwrap_or_default()
            ))),
        },
    };
    let _ = session.close().await;
    answer
}

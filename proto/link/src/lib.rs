//! # halo links: the zenoh sessions of the process crates
//!
//! The connection flags shared by every role, the zenoh configurations
//! they produce, opening a session, counting malformed messages, and the
//! shutdown signal every process waits on. The wire types themselves are
//! `halo-proto`'s; nothing below the process crates depends on this crate.
//!
//! Two networks, never mixed:
//! * the **plant bus** (`--plant`): the dynamics server is its router and
//!   each deputy connects to it as a client. It stands for the wiring
//!   inside each satellite.
//! * the **radio network**, which may fail and on which nothing
//!   safety-relevant depends. Each of its links is its own TCP connection
//!   and fails on its own:
//!   * **ground links** (`--radio`): the ground station is a router; each
//!     deputy connects to it as a client, one connection per deputy;
//!   * **crosslinks** (`--crosslink`, `--peer`): each deputy is a zenoh
//!     *peer* on a network of its own, listening on its crosslink endpoint
//!     and connecting to its neighbours'. One connection per pair; peers do
//!     not relay (zenoh ≥ 1.9), so a cut crosslink silences that pair only,
//!     and a ground outage touches no crosslink. Nothing is relayed through
//!     a third node: a message crosses only the link it was sent on.
//!
//! Settings and why:
//! * multicast scouting is always off: it fails in containers and CI
//!   ("Unable to find active, non-loopback multicast interface") and would
//!   let parallel test runs discover each other;
//! * every node gets explicit endpoints: zenoh ≥ 1.9 peers do not relay for
//!   one another nor gossip loopback addresses, so a router per network and
//!   clients around it is the pattern that works (as in rmw_zenoh);
//! * `scouting/delay` is 0: otherwise about one open in twenty (and every
//!   router open) waits the full 500 ms;
//! * the lease is a flag: the default 10 s makes a hung peer take ~8.5 s to
//!   notice; it must be set on every node to take effect.

pub mod auth;
pub mod proxy;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

pub use halo_proto::wire::DecodeError;

/// How a process joins one network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Route for the network and listen on the endpoint.
    Router,
    /// Connect to the network's router at the endpoint.
    Client,
}

/// Connection flags common to `halo dynamics`, `halo agent`, `halo ground`
/// and `halo up`.
#[derive(Debug, Clone, clap::Args)]
pub struct NetArgs {
    /// Mission namespace: all keys live under halo/<MISSION>/. Runs with
    /// different missions never hear each other.
    #[arg(long, env = "HALO_MISSION", default_value = "default")]
    pub mission: String,
    /// Plant-bus endpoint (dynamics server listens, deputies connect).
    #[arg(long, env = "HALO_PLANT", default_value = "tcp/127.0.0.1:7450")]
    pub plant: String,
    /// Radio-network endpoint (ground station listens, deputies connect).
    #[arg(long, env = "HALO_RADIO", default_value = "tcp/127.0.0.1:7451")]
    pub radio: String,
    /// Zenoh link lease in milliseconds: how long a silent peer is trusted.
    /// Must be the same on every node.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(100..=600_000))]
    pub lease_ms: u64,
    /// This process's radio login, a `user:password` file (`halo up` writes
    /// one per process into the run folder's `auth/`; `halo keys` for runs
    /// by hand). A secured ground station refuses a client without one.
    #[arg(long, env = "HALO_RADIO_LOGIN", value_name = "FILE", global = true)]
    pub radio_login: Option<std::path::PathBuf>,
    /// Extra zenoh setting KEY=JSON5, applied last, e.g.
    /// --zenoh-cfg 'transport/link/tx/queue/congestion_control/drop/wait_before_drop=1000'.
    #[arg(long = "zenoh-cfg", value_name = "KEY=JSON5")]
    pub zenoh_cfg: Vec<String>,
}

impl NetArgs {
    /// Flags to hand to a child process so it joins the same networks.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = vec![
            "--mission".to_string(),
            self.mission.clone(),
            "--plant".to_string(),
            self.plant.clone(),
            "--radio".to_string(),
            self.radio.clone(),
            "--lease-ms".to_string(),
            self.lease_ms.to_string(),
        ];
        if let Some(l) = &self.radio_login {
            v.push("--radio-login".to_string());
            v.push(l.display().to_string());
        }
        for c in &self.zenoh_cfg {
            v.push("--zenoh-cfg".to_string());
            v.push(c.clone());
        }
        v
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("invalid zenoh setting {setting:?}: {reason}")]
    BadSetting { setting: String, reason: String },
    #[error("cannot open zenoh session ({what}) at {endpoint}: {reason}")]
    Open {
        what: &'static str,
        endpoint: String,
        reason: String,
    },
    #[error("the ground station at {endpoint} refused this client: {reason}")]
    Refused { endpoint: String, reason: String },
    #[error("zenoh {what} failed: {reason}")]
    Zenoh { what: &'static str, reason: String },
}

impl LinkError {
    /// Wrap a zenoh error from a declaration or put.
    pub fn zenoh(what: &'static str, e: impl std::fmt::Display) -> Self {
        LinkError::Zenoh {
            what,
            reason: e.to_string(),
        }
    }
}

fn set(cfg: &mut zenoh::Config, key: &str, value: &str) -> Result<(), LinkError> {
    cfg.insert_json5(key, value)
        .map_err(|e| LinkError::BadSetting {
            setting: format!("{key}={value}"),
            reason: e.to_string(),
        })
}

/// A deputy's crosslinks: where it listens for its neighbours, and whom
/// it connects to (each pair needs only one side to connect; `halo up`
/// has deputy *k* connect to deputies 1…k−1).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CrosslinkArgs {
    /// This deputy's crosslink endpoint (zenoh peer, listening), e.g.
    /// tcp/127.0.0.1:7460. Without it the deputy shares nothing with its
    /// peers: each of them is non-cooperative (full barrier) to it.
    #[arg(long, value_name = "ENDPOINT")]
    pub crosslink: Option<String>,
    /// A neighbour's crosslink endpoint to connect to (repeat per neighbour).
    /// Reconnected on its own after a cut.
    #[arg(long = "peer", value_name = "ENDPOINT", requires = "crosslink")]
    pub peers: Vec<String>,
    /// The fleet's crosslink login, a `user:password` file: this deputy logs
    /// in with it to its neighbours, and its listener refuses a neighbour
    /// without it (`halo up` writes `auth/fleet`).
    #[arg(long, value_name = "FILE", requires = "crosslink")]
    pub fleet_login: Option<std::path::PathBuf>,
}

/// How soon a cut link is retried, then how often at most: a crosslink or
/// ground link heals within this of the cause going away.
const RECONNECT_MS: (u32, u32) = (100, 1000);

/// The zenoh configuration of a deputy's crosslink session: a peer,
/// listening on `listen`, connecting to `peers`, retrying each in the
/// background (never blocking the open on an absent neighbour). With a
/// fleet login, it logs in with it and admits only neighbours that do.
pub fn crosslink_config(
    listen: &str,
    peers: &[String],
    fleet_login: Option<&std::path::Path>,
    args: &NetArgs,
) -> Result<zenoh::Config, LinkError> {
    let mut cfg = config(Role::Client, listen, args)?;
    if let Some(file) = fleet_login {
        auth::log_in(&mut cfg, &auth::Login::load(file)?)?;
        auth::require_login(&mut cfg, file)?;
    }
    let json = |v: &[&str]| {
        serde_json::to_string(v).map_err(|e| LinkError::BadSetting {
            setting: v.join(","),
            reason: e.to_string(),
        })
    };
    set(&mut cfg, "mode", "\"peer\"")?;
    set(&mut cfg, "listen/endpoints", &json(&[listen])?)?;
    let peers: Vec<&str> = peers.iter().map(String::as_str).collect();
    set(&mut cfg, "connect/endpoints", &json(&peers)?)?;
    // The deputy waits for its neighbours itself (bounded, then flies on);
    // zenoh's own wait would only warn after `scouting/delay`.
    set(&mut cfg, "open/return_conditions/connect_scouted", "false")?;
    // Re-apply the user's settings: they come last, over ours.
    apply_user_settings(&mut cfg, args)?;
    Ok(cfg)
}

fn apply_user_settings(cfg: &mut zenoh::Config, args: &NetArgs) -> Result<(), LinkError> {
    for kv in &args.zenoh_cfg {
        let (k, v) = kv.split_once('=').ok_or_else(|| LinkError::BadSetting {
            setting: kv.clone(),
            reason: "expected KEY=JSON5".to_string(),
        })?;
        set(cfg, k.trim(), v.trim())?;
    }
    Ok(())
}

/// Build the zenoh configuration for one network.
pub fn config(role: Role, endpoint: &str, args: &NetArgs) -> Result<zenoh::Config, LinkError> {
    let mut cfg = zenoh::Config::default();
    let ep = serde_json::to_string(&[endpoint]).map_err(|e| LinkError::BadSetting {
        setting: endpoint.to_string(),
        reason: e.to_string(),
    })?;
    match role {
        Role::Router => {
            set(&mut cfg, "mode", "\"router\"")?;
            set(&mut cfg, "listen/endpoints", &ep)?;
            set(&mut cfg, "connect/endpoints", "[]")?;
        }
        Role::Client => {
            set(&mut cfg, "mode", "\"client\"")?;
            set(&mut cfg, "connect/endpoints", &ep)?;
            set(&mut cfg, "listen/endpoints", "[]")?;
        }
    }
    set(&mut cfg, "scouting/multicast/enabled", "false")?;
    set(&mut cfg, "scouting/gossip/enabled", "false")?;
    set(&mut cfg, "scouting/delay", "0")?;
    set(
        &mut cfg,
        "transport/link/tx/lease",
        &args.lease_ms.to_string(),
    )?;
    // A client (or peer) whose link was cut reconnects on its own: soon.
    set(
        &mut cfg,
        "connect/retry",
        &format!(
            "{{ period_init_ms: {}, period_max_ms: {}, period_increase_factor: 2 }}",
            RECONNECT_MS.0, RECONNECT_MS.1
        ),
    )?;
    // No admin space or plugins: halo nodes are libraries, not zenohd.
    set(&mut cfg, "adminspace/enabled", "false")?;
    apply_user_settings(&mut cfg, args)?;
    Ok(cfg)
}

/// Open a session on one network. A client retries until `patience` runs
/// out, so processes may start in any order.
pub async fn open(
    what: &'static str,
    role: Role,
    endpoint: &str,
    args: &NetArgs,
    patience: Duration,
) -> Result<zenoh::Session, LinkError> {
    let deadline = tokio::time::Instant::now() + patience;
    loop {
        match zenoh::open(config(role, endpoint, args)?).await {
            Ok(s) => return Ok(s),
            Err(e) => {
                if role == Role::Router || tokio::time::Instant::now() >= deadline {
                    return Err(LinkError::Open {
                        what,
                        endpoint: endpoint.to_string(),
                        reason: e.to_string(),
                    });
                }
                tracing::debug!(what, endpoint, error = %e, "router not reachable yet; retrying");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    }
}

/// The configuration of a radio client: [`config`] plus its login
/// (`--radio-login`), if it has one.
pub fn radio_client_config(args: &NetArgs) -> Result<zenoh::Config, LinkError> {
    let mut cfg = config(Role::Client, &args.radio, args)?;
    if let Some(file) = &args.radio_login {
        auth::log_in(&mut cfg, &auth::Login::load(file)?)?;
    }
    Ok(cfg)
}

/// Open a radio client session (logged in with `--radio-login` if given),
/// retrying until `patience` runs out. If the endpoint still accepts TCP
/// connections then, the session was refused ([`LinkError::Refused`]): a
/// secured station closes the handshake of a missing or unknown login.
/// zenoh does not say why, so a relay with no station behind it looks the
/// same; the error says both.
pub async fn open_radio(args: &NetArgs, patience: Duration) -> Result<zenoh::Session, LinkError> {
    let cfg = radio_client_config(args)?;
    let deadline = tokio::time::Instant::now() + patience;
    loop {
        let e = match zenoh::open(cfg.clone()).await {
            Ok(s) => return Ok(s),
            Err(e) => e,
        };
        if tokio::time::Instant::now() < deadline {
            tracing::debug!(endpoint = %args.radio, error = %e, "ground station not reachable yet; retrying");
            tokio::time::sleep(Duration::from_millis(50)).await;
            continue;
        }
        if !listens(&args.radio).await {
            return Err(LinkError::Open {
                what: "radio",
                endpoint: args.radio.clone(),
                reason: e.to_string(),
            });
        }
        let why = match &args.radio_login {
            None => {
                "no --radio-login given, and a secured ground station refuses a client without one"
                    .to_string()
            }
            Some(f) => format!(
                "the login in {} is not one this secured ground station knows",
                f.display()
            ),
        };
        return Err(LinkError::Refused {
            endpoint: args.radio.clone(),
            reason: format!("{e}; {why} (or a relay there has no station behind it)"),
        });
    }
}

/// Whether a TCP endpoint (`tcp/HOST:PORT`) accepts connections.
async fn listens(endpoint: &str) -> bool {
    let Some(addr) = endpoint.strip_prefix("tcp/") else {
        return false;
    };
    let addr = addr.split('#').next().unwrap_or(addr);
    matches!(
        tokio::time::timeout(
            Duration::from_millis(300),
            tokio::net::TcpStream::connect(addr)
        )
        .await,
        Ok(Ok(_))
    )
}

/// Counts malformed messages on one receiver and logs them without
/// flooding: the first ten, then every hundredth.
#[derive(Debug, Default)]
pub struct MalformedCounter {
    count: AtomicU64,
}

impl MalformedCounter {
    pub const fn new() -> Self {
        Self {
            count: AtomicU64::new(0),
        }
    }

    /// Record one bad message received on `key`.
    pub fn record(&self, key: &str, err: &DecodeError) {
        let n = self.count.fetch_add(1, Ordering::Relaxed) + 1;
        if n <= 10 || n.is_multiple_of(100) {
            tracing::warn!(key, count = n, error = %err, "dropped malformed message");
        }
    }

    pub fn count(&self) -> u64 {
        self.count.load(Ordering::Relaxed)
    }
}

/// Resolves on Ctrl-C or SIGTERM: every process role stops cleanly on either.
pub async fn shutdown_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}

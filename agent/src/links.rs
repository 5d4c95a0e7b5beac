//! A deputy's radio links: its crosslinks (a zenoh peer session of its
//! own, carrying fleet messages and heartbeats to and from its neighbours)
//! and what it knows of the health of each of its links ([`LinkTable`]).

use crate::radio::{drain, Io, Outgoing, RadioIn};
use halo_link::{self as link, LinkError, NetArgs};
use halo_proto::fleet::FleetMessage;
use halo_proto::health::{
    Heartbeat, LinkHealth, LinkRecord, LinkSettings, LinkView, Node, Transition,
};
use halo_proto::keys::Topic;
use halo_proto::{decode, encode, DeputyId, Keys};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::Ordering;
use std::time::Duration;
use zenoh::sample::SampleKind;

/// What the flight loop sends on the crosslinks.
pub(crate) enum CrossOut {
    Fleet(FleetMessage),
    /// The crosslink task numbers it.
    Heartbeat {
        t_s: f64,
        hears: Vec<Node>,
        safe_mode: bool,
    },
}

impl Outgoing for CrossOut {
    fn is_data(&self) -> bool {
        matches!(self, CrossOut::Fleet(_))
    }
}

/// How long a deputy waits at start for its `--peer` neighbours before it
/// joins the mission without them (they are connected when they come).
const CROSSLINK_PATIENCE: Duration = Duration::from_secs(10);

/// An open crosslink session and its declarations.
pub(crate) struct Crosslinks {
    session: zenoh::Session,
    fleet: zenoh::pubsub::Publisher<'static>,
    heartbeat: zenoh::pubsub::Publisher<'static>,
    fleet_sub:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    heartbeat_sub:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    alive_sub:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    _token: zenoh::liveliness::LivelinessToken,
    /// Number of the next heartbeat.
    seq: u64,
}

/// Open this deputy's crosslinks and wait (bounded) until every `--peer`
/// neighbour both hears it and is heard: each has sent a heartbeat that
/// lists this deputy. In lockstep, tick 0 comes once every deputy has
/// joined, so the first fleet messages reach every neighbour and a run
/// stays deterministic. A listen endpoint that cannot be used is an error:
/// the deputy would silently fly without crosslinks.
pub(crate) async fn open(
    id: DeputyId,
    keys: &Keys,
    listen: &str,
    args: &link::CrosslinkArgs,
    net: &NetArgs,
) -> Result<Crosslinks, LinkError> {
    let peers = &args.peers;
    let cfg = link::crosslink_config(listen, peers, args.fleet_login.as_deref(), net)?;
    let open_err = |e: zenoh::Error| LinkError::Open {
        what: "crosslinks",
        endpoint: listen.to_string(),
        reason: e.to_string(),
    };
    let session = zenoh::open(cfg).await.map_err(open_err)?;
    let z = |what| move |e: zenoh::Error| LinkError::zenoh(what, e);
    let fleet = session
        .declare_publisher(keys.fleet(id))
        .await
        .map_err(z("declare fleet publisher"))?;
    let heartbeat = session
        .declare_publisher(keys.fleet_heartbeat(id))
        .await
        .map_err(z("declare crosslink heartbeat publisher"))?;
    let fleet_sub = session
        .declare_subscriber(keys.fleet_all())
        .await
        .map_err(z("declare fleet subscriber"))?;
    let heartbeat_sub = session
        .declare_subscriber(keys.fleet_heartbeat_all())
        .await
        .map_err(z("declare crosslink heartbeat subscriber"))?;
    let alive_sub = session
        .liveliness()
        .declare_subscriber(keys.fleet_alive_all())
        .history(true)
        .await
        .map_err(z("declare crosslink liveliness subscriber"))?;
    let token = session
        .liveliness()
        .declare_token(keys.fleet_alive(id))
        .await
        .map_err(z("declare crosslink liveliness token"))?;
    let mut x = Crosslinks {
        session,
        fleet,
        heartbeat,
        fleet_sub,
        heartbeat_sub,
        alive_sub,
        _token: token,
        seq: 0,
    };
    // Hello: heartbeats every 50 ms, listing whom this deputy hears, until
    // as many neighbours as it has `--peer`s list it back.
    let me = Node::Deputy(id);
    let mut heard: BTreeSet<Node> = BTreeSet::new();
    let mut answered: BTreeSet<Node> = BTreeSet::new();
    let deadline = tokio::time::Instant::now() + CROSSLINK_PATIENCE;
    let mut every = tokio::time::interval(Duration::from_millis(50));
    while answered.len() < peers.len() {
        tokio::select! {
            _ = every.tick() => {
                if tokio::time::Instant::now() >= deadline {
                    tracing::warn!(deputy = %id, crosslink = listen, answered = answered.len(), expected = peers.len(), "not every --peer neighbour answered; joining without them (they are connected when they come)");
                    break;
                }
                x.send_heartbeat(me, 0.0, heard.iter().copied().collect(), false).await;
            }
            s = x.heartbeat_sub.recv_async() => {
                let Ok(s) = s else { break };
                if let Ok(hb) = peer_heartbeat(keys, &s) {
                    heard.insert(hb.from);
                    if hb.hears.contains(&me) {
                        answered.insert(hb.from);
                    }
                }
            }
        }
    }
    tracing::info!(deputy = %id, crosslink = listen, neighbours = answered.len(), "crosslinks up");
    Ok(x)
}

/// A neighbour's heartbeat, if it is well-formed and its `from` is the
/// deputy its key names (anything else is dropped: see the crosslink task).
fn peer_heartbeat(keys: &Keys, s: &zenoh::sample::Sample) -> Result<Heartbeat, Rejected> {
    let hb = decode::<Heartbeat>(&s.payload().to_bytes()).map_err(Rejected::Malformed)?;
    match (keys.parse(s.key_expr().as_str()), hb.from) {
        (Ok(Topic::FleetHeartbeat(k)), Node::Deputy(d)) if k == d => Ok(hb),
        _ => Err(Rejected::Spoofed(hb.from)),
    }
}

/// Why a neighbour's heartbeat was dropped.
enum Rejected {
    Malformed(halo_proto::DecodeError),
    /// Its `from` is not the deputy its key names.
    Spoofed(Node),
}

/// Count one message whose sender is not its key's; the count, when it is
/// one to log (the first ten, then every hundredth).
fn count_spoofed(counters: &crate::radio::RadioCounters) -> Option<u64> {
    let n = counters.spoofed.fetch_add(1, Ordering::Relaxed) + 1;
    (n <= 10 || n.is_multiple_of(100)).then_some(n)
}

impl Crosslinks {
    async fn send_heartbeat(&mut self, me: Node, t_s: f64, hears: Vec<Node>, safe_mode: bool) {
        let hb = Heartbeat {
            from: me,
            seq: self.seq,
            t_s,
            hears,
            acks: Vec::new(),
            safe_mode,
        };
        self.seq += 1;
        match encode(&hb) {
            Ok(b) => {
                if let Err(e) = self.heartbeat.put(b).await {
                    tracing::debug!(error = %e, "crosslink heartbeat put failed");
                }
            }
            Err(e) => tracing::warn!("{e}"),
        }
    }

    /// Carry fleet messages and heartbeats until `stop`. zenoh reconnects
    /// a cut crosslink in the background; meanwhile what is sent reaches
    /// nobody, which the receivers' link health and cooperation window see
    /// as silence.
    pub(crate) async fn run(mut self, id: DeputyId, keys: Keys, io: Io<CrossOut>) {
        let Io {
            mut out_rx,
            in_tx,
            mut stop,
            counters,
        } = io;
        let me = Node::Deputy(id);
        loop {
            tokio::select! {
                _ = stop.changed() => break,
                m = out_rx.recv() => match m {
                    None => break,
                    Some(CrossOut::Heartbeat { t_s, hears, safe_mode }) => self.send_heartbeat(me, t_s, hears, safe_mode).await,
                    Some(CrossOut::Fleet(m)) => match encode(&m) {
                        Ok(b) => if let Err(e) = self.fleet.put(b).await {
                            counters.unsent.fetch_add(1, Ordering::Relaxed);
                            tracing::debug!(deputy = %id, error = %e, "crosslink put failed");
                        },
                        Err(e) => tracing::warn!("{e}"),
                    },
                },
                s = self.fleet_sub.recv_async() => {
                    let Ok(s) = s else { break };
                    let key = s.key_expr().as_str();
                    match decode::<FleetMessage>(&s.payload().to_bytes()) {
                        Ok(f) if f.from == id => {}
                        Ok(f) if !crate::radio::sender_matches_key(&keys, key, &f) => {
                            if let Some(n) = count_spoofed(&counters) {
                                tracing::warn!(deputy = %id, key, from = %f.from, count = n, "fleet message claims another sender than its key; dropped");
                            }
                        }
                        Ok(f) => { let _ = in_tx.try_send(RadioIn::Fleet(f)); }
                        Err(e) => counters.malformed.record(key, &e),
                    }
                }
                s = self.heartbeat_sub.recv_async() => {
                    let Ok(s) = s else { break };
                    match peer_heartbeat(&keys, &s) {
                        Ok(hb) if hb.from == me => {}
                        Ok(hb) => { let _ = in_tx.try_send(RadioIn::PeerHeartbeat(hb)); }
                        Err(Rejected::Malformed(e)) => counters.malformed.record(s.key_expr().as_str(), &e),
                        Err(Rejected::Spoofed(from)) => {
                            if let Some(n) = count_spoofed(&counters) {
                                tracing::warn!(deputy = %id, key = s.key_expr().as_str(), from = %from, count = n, "crosslink heartbeat claims another sender than its key; dropped");
                            }
                        }
                    }
                }
                s = self.alive_sub.recv_async() => {
                    let Ok(s) = s else { break };
                    if let Ok(Topic::FleetAlive(peer)) = keys.parse(s.key_expr().as_str()) {
                        if peer != id {
                            let up = s.kind() == SampleKind::Put;
                            let _ = in_tx.try_send(RadioIn::PeerConnection(peer, up));
                        }
                    }
                }
            }
        }
        counters
            .unsent
            .fetch_add(drain(&mut out_rx), Ordering::Relaxed);
        let _ = self.session.close().await;
    }
}

/// What the deputy knows of each of its links: the ground link and one
/// crosslink per neighbour heard, on its own monotonic clock.
pub(crate) struct LinkTable {
    start: tokio::time::Instant,
    pub settings: LinkSettings,
    pub ground: LinkHealth,
    pub peers: BTreeMap<DeputyId, LinkHealth>,
}

impl LinkTable {
    pub fn new(settings: LinkSettings) -> Self {
        Self {
            start: tokio::time::Instant::now(),
            settings,
            ground: LinkHealth::new(),
            peers: BTreeMap::new(),
        }
    }

    pub fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    pub fn ground_heartbeat(&mut self, hb: &Heartbeat) {
        let now = self.now_s();
        self.ground.heard(hb.seq, now);
    }

    pub fn peer_heartbeat(&mut self, peer: DeputyId, hb: &Heartbeat) {
        let now = self.now_s();
        self.peers.entry(peer).or_default().heard(hb.seq, now);
    }

    pub fn peer_connection(&mut self, peer: DeputyId, up: bool) {
        self.peers.entry(peer).or_default().connection(up);
    }

    /// Re-evaluate every link at mission time `t_s`: the transitions.
    pub fn update(&mut self, t_s: Option<f64>) -> Vec<(Node, Transition)> {
        let now = self.now_s();
        let unix = halo_proto::health::unix_now_s();
        let s = self.settings;
        let mut out = Vec::new();
        if let Some(t) = self.ground.update(now, unix, t_s, &s) {
            out.push((Node::Ground, t.clone()));
        }
        for (p, h) in self.peers.iter_mut() {
            if let Some(t) = h.update(now, unix, t_s, &s) {
                out.push((Node::Deputy(*p), t.clone()));
            }
        }
        out
    }

    /// The nodes heard now (link not lost), for the heartbeats' `hears`.
    pub fn hears(&self) -> Vec<Node> {
        let ground =
            (self.ground.state != halo_proto::health::LinkState::Lost).then_some(Node::Ground);
        ground
            .into_iter()
            .chain(
                self.peers
                    .iter()
                    .filter(|(_, h)| h.state != halo_proto::health::LinkState::Lost)
                    .map(|(p, _)| Node::Deputy(*p)),
            )
            .collect()
    }

    /// Every link's state now, for telemetry.
    pub fn views(&self) -> Vec<LinkView> {
        let now = self.now_s();
        std::iter::once(LinkView::of(Node::Ground, &self.ground, now))
            .chain(
                self.peers
                    .iter()
                    .map(|(p, h)| LinkView::of(Node::Deputy(*p), h, now)),
            )
            .collect()
    }

    /// The run's record of every link, as this deputy saw it.
    pub fn records(&self, me: DeputyId) -> Vec<LinkRecord> {
        let me = Node::Deputy(me);
        std::iter::once(LinkRecord::of(me, Node::Ground, "ground", &self.ground))
            .chain(
                self.peers
                    .iter()
                    .map(|(p, h)| LinkRecord::of(me, Node::Deputy(*p), "crosslink", h)),
            )
            .collect()
    }
}

//! A fault-injecting TCP relay: one radio link, routed through a process
//! that can cut, stall or slow it on command.
//!
//! The kernel on halo's machines has no `netem`, so delay and jitter cannot
//! be added by `tc`; and dropping bytes inside a TCP stream would corrupt
//! zenoh's framing. This relay only ever delays, pauses or tears down whole
//! streams, never drops bytes inside one:
//!
//! * [`LinkFault::None`]: bytes pass as they come;
//! * [`LinkFault::BlackHole`]: nothing passes either way, connections stay
//!   open (like an iptables DROP: only a lease or a heartbeat notices); what
//!   was held is delivered if the link heals before the peers give up;
//! * [`LinkFault::Reset`]: every connection is closed and new ones are
//!   refused (like `REJECT --reject-with tcp-reset`, or a peer's host gone);
//! * [`LinkFault::Delay`]: every chunk is held `delay` plus a uniform jitter
//!   in `[0, jitter]`, order kept;
//! * [`LinkFault::Throttle`]: at most `bytes_per_s` each way, the bytes
//!   paced (a thin radio link: a backlog builds, TCP pushes back).
//!
//! It needs no privileges, so tests and `halo chaos` can put one on any link
//! by pointing the connecting side at [`FaultProxy::endpoint`].

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};

/// What the relay does to its link now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkFault {
    None,
    BlackHole,
    Reset,
    Delay { delay: Duration, jitter: Duration },
    Throttle { bytes_per_s: f64 },
}

/// A throttled link writes in pieces of at most this long a transmission.
const THROTTLE_SLICE_S: f64 = 0.02;

/// State shared by the accept loop and every connection's pumps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    fault: LinkFault,
    /// Bumped by each reset: pumps of older connections stop.
    generation: u64,
}

/// A running relay from [`FaultProxy::endpoint`] to one upstream address.
/// Dropping it stops the relay and closes every connection through it.
pub struct FaultProxy {
    local: SocketAddr,
    state: watch::Sender<State>,
    accepted: Arc<AtomicU64>,
    task: tokio::task::JoinHandle<()>,
}

impl FaultProxy {
    /// Listen on `listen` (use port 0 for any free port) and relay each
    /// connection to `upstream`.
    pub async fn start(listen: SocketAddr, upstream: SocketAddr) -> std::io::Result<Self> {
        let listener = TcpListener::bind(listen).await?;
        let local = listener.local_addr()?;
        let (state, rx) = watch::channel(State {
            fault: LinkFault::None,
            generation: 0,
        });
        let accepted = Arc::new(AtomicU64::new(0));
        let task = tokio::spawn(accept_loop(listener, upstream, rx, accepted.clone()));
        Ok(Self {
            local,
            state,
            accepted,
            task,
        })
    }

    /// The zenoh endpoint the connecting side should use instead of the
    /// upstream's.
    pub fn endpoint(&self) -> String {
        format!("tcp/{}", self.local)
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Connections accepted and relayed so far (refused ones not counted).
    pub fn connections(&self) -> u64 {
        self.accepted.load(Ordering::Relaxed)
    }

    /// Apply a fault (or [`LinkFault::None`] to heal). A reset closes what is
    /// open now and refuses new connections until the fault changes.
    pub fn set(&self, fault: LinkFault) {
        self.state.send_modify(|s| {
            if fault == LinkFault::Reset {
                s.generation += 1;
            }
            s.fault = fault;
        });
    }

    pub fn fault(&self) -> LinkFault {
        self.state.borrow().fault
    }
}

impl Drop for FaultProxy {
    fn drop(&mut self) {
        // Ends every pump too: they stop when the state sender is gone.
        self.task.abort();
    }
}

async fn accept_loop(
    listener: TcpListener,
    upstream: SocketAddr,
    state: watch::Receiver<State>,
    accepted: Arc<AtomicU64>,
) {
    loop {
        let Ok((down, _)) = listener.accept().await else {
            continue;
        };
        let now = *state.borrow();
        if now.fault == LinkFault::Reset {
            drop(down);
            continue;
        }
        let Ok(up) = TcpStream::connect(upstream).await else {
            drop(down);
            continue;
        };
        let _ = down.set_nodelay(true);
        let _ = up.set_nodelay(true);
        accepted.fetch_add(1, Ordering::Relaxed);
        let (dr, dw) = down.into_split();
        let (ur, uw) = up.into_split();
        tokio::spawn(pump(dr, uw, state.clone(), now.generation));
        tokio::spawn(pump(ur, dw, state.clone(), now.generation));
    }
}

/// One direction of one connection: read chunks, hold each as the fault
/// says, write them in order. Ends (closing both halves) on EOF, an error,
/// a reset, or the relay's drop.
async fn pump(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    state: watch::Receiver<State>,
    generation: u64,
) {
    // Chunks read but not yet written, with the instant they were read.
    let (tx, mut rx) = mpsc::channel::<(tokio::time::Instant, Vec<u8>)>(256);
    let mut rstate = state.clone();
    let reader = async move {
        let mut buf = vec![0u8; 16 * 1024];
        loop {
            tokio::select! {
                n = from.read(&mut buf) => match n {
                    Ok(0) | Err(_) => return,
                    Ok(n) => {
                        if tx.send((tokio::time::Instant::now(), buf[..n].to_vec())).await.is_err() {
                            return;
                        }
                    }
                },
                c = rstate.changed() => {
                    if c.is_err() || rstate.borrow().generation != generation {
                        return;
                    }
                }
            }
        }
    };
    let mut wstate = state;
    let writer = async move {
        // Jitter from a small xorshift: reproducible per connection, no RNG crate.
        let mut seed = 0x9E37_79B9_7F4A_7C15u64 ^ generation;
        let mut not_before = tokio::time::Instant::now();
        while let Some((read_at, mut chunk)) = rx.recv().await {
            loop {
                let s = *wstate.borrow();
                if s.generation != generation {
                    return;
                }
                match s.fault {
                    LinkFault::BlackHole => {
                        if wstate.changed().await.is_err() {
                            return;
                        }
                        continue;
                    }
                    LinkFault::Delay { delay, jitter } => {
                        seed ^= seed << 13;
                        seed ^= seed >> 7;
                        seed ^= seed << 17;
                        let j = jitter.mul_f64((seed >> 11) as f64 / (1u64 << 53) as f64);
                        // Never before an earlier chunk: order is kept.
                        let due = (read_at + delay + j).max(not_before);
                        tokio::select! {
                            _ = tokio::time::sleep_until(due) => { not_before = due; break; }
                            c = wstate.changed() => if c.is_err() { return; },
                        }
                    }
                    LinkFault::Throttle { bytes_per_s } => {
                        // Send what the rate allows now; the rest after its time on the air.
                        let now = tokio::time::Instant::now();
                        if not_before > now {
                            tokio::select! {
                                _ = tokio::time::sleep_until(not_before) => {}
                                c = wstate.changed() => if c.is_err() { return; },
                            }
                            continue;
                        }
                        let rate = bytes_per_s.max(1.0);
                        let n = ((rate * THROTTLE_SLICE_S) as usize).clamp(1, chunk.len());
                        if to.write_all(&chunk[..n]).await.is_err() {
                            return;
                        }
                        not_before = now.max(not_before) + Duration::from_secs_f64(n as f64 / rate);
                        chunk.drain(..n);
                        if chunk.is_empty() {
                            break;
                        }
                    }
                    LinkFault::None | LinkFault::Reset => break,
                }
            }
            if !chunk.is_empty() && to.write_all(&chunk).await.is_err() {
                return;
            }
        }
    };
    // Either side ending ends the connection direction; the other pump sees
    // the closed socket and ends too.
    tokio::select! {
        _ = reader => {}
        _ = writer => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn echo_server() -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        tokio::spawn(async move {
            while let Ok((mut s, _)) = l.accept().await {
                tokio::spawn(async move {
                    let mut buf = [0u8; 1024];
                    while let Ok(n) = s.read(&mut buf).await {
                        if n == 0 || s.write_all(&buf[..n]).await.is_err() {
                            break;
                        }
                    }
                });
            }
        });
        addr
    }

    async fn round_trip(s: &mut TcpStream, msg: &[u8], within: Duration) -> Option<Vec<u8>> {
        s.write_all(msg).await.ok()?;
        let mut got = vec![0u8; msg.len()];
        tokio::time::timeout(within, s.read_exact(&mut got))
            .await
            .ok()?
            .ok()?;
        Some(got)
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_relay_passes_stalls_delays_throttles_and_resets_whole_streams() {
        let up = echo_server().await;
        let p = FaultProxy::start("127.0.0.1:0".parse().unwrap(), up)
            .await
            .unwrap();
        let mut c = TcpStream::connect(p.local_addr()).await.unwrap();
        let w = Duration::from_secs(2);
        assert_eq!(round_trip(&mut c, b"hello", w).await.unwrap(), b"hello");

        // Black hole: nothing comes back, the connection stays open, and
        // what was held arrives, in order and whole, once the link heals.
        p.set(LinkFault::BlackHole);
        assert!(round_trip(&mut c, b"held", Duration::from_millis(300))
            .await
            .is_none());
        p.set(LinkFault::None);
        let mut got = [0u8; 4];
        tokio::time::timeout(w, c.read_exact(&mut got))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(&got, b"held");

        // Delay: at least the delay, at most delay + jitter (+ slack).
        p.set(LinkFault::Delay {
            delay: Duration::from_millis(200),
            jitter: Duration::from_millis(50),
        });
        let t = tokio::time::Instant::now();
        assert_eq!(round_trip(&mut c, b"slow", w).await.unwrap(), b"slow");
        let took = t.elapsed();
        // Both directions are delayed.
        assert!(took >= Duration::from_millis(400), "{took:?}");
        assert!(took < Duration::from_millis(1500), "{took:?}");

        // Throttle: 4000 bytes at 10 kB/s take 0.4 s on the air each way (the
        // two directions overlap), and arrive whole.
        p.set(LinkFault::Throttle {
            bytes_per_s: 10_000.0,
        });
        let big: Vec<u8> = (0..4000u32).map(|i| (i % 251) as u8).collect();
        let t = tokio::time::Instant::now();
        assert_eq!(
            round_trip(&mut c, &big, Duration::from_secs(5))
                .await
                .unwrap(),
            big
        );
        let took = t.elapsed();
        assert!(took >= Duration::from_millis(380), "{took:?}");
        assert!(took < Duration::from_millis(2500), "{took:?}");
        p.set(LinkFault::None);
        let t = tokio::time::Instant::now();
        assert_eq!(round_trip(&mut c, &big, w).await.unwrap(), big);
        assert!(
            t.elapsed() < Duration::from_millis(300),
            "{:?}",
            t.elapsed()
        );

        // Reset: the open connection is closed, a new one is refused…
        p.set(LinkFault::Reset);
        let mut buf = [0u8; 8];
        let r = tokio::time::timeout(w, c.read(&mut buf)).await.unwrap();
        assert!(matches!(r, Ok(0) | Err(_)), "{r:?}");
        let mut c2 = TcpStream::connect(p.local_addr()).await.unwrap();
        let r = tokio::time::timeout(w, c2.read(&mut buf)).await.unwrap();
        assert!(matches!(r, Ok(0) | Err(_)), "{r:?}");
        // …until the link heals.
        p.set(LinkFault::None);
        let mut c3 = TcpStream::connect(p.local_addr()).await.unwrap();
        assert_eq!(round_trip(&mut c3, b"back", w).await.unwrap(), b"back");
        assert_eq!(p.connections(), 2);
    }
}

//! Loopback ports for the children's listeners (plant bus, radio,
//! crosslinks), claimed for as long as the launcher runs.
//!
//! The launcher must name a port before the child that listens on it
//! starts: deputies are told their peers' crosslinks on their command line,
//! and a restarted dynamics server must come back on the same plant bus.
//! Binding port 0 and closing it again (the usual trick) races: until the
//! child binds, the kernel may give the same number to another launcher's
//! `bind(0)` or to any outgoing connection. Two launchers on one host (CI
//! runs tests in parallel) then meet on one port, and one mission's
//! deputies log into the other's router.
//!
//! A claim avoids both: the port is taken from just below the kernel's
//! ephemeral range (`/proc/sys/net/ipv4/ip_local_port_range`), which
//! `bind(0)` and `connect` never hand out, and it is held by an exclusive
//! lock on `$TMPDIR/halo-ports/<port>.lock` that every launcher on the host
//! respects (released by the kernel when the launcher exits, however it
//! exits). A port something else already listens on is skipped.

use std::fs::{File, OpenOptions};
use std::path::PathBuf;

/// Ports in the pool below the ephemeral range.
const POOL_SIZE: u16 = 8192;
/// Lowest port the pool may use (below it: well-known and registered services).
const POOL_FLOOR: u16 = 10_000;
/// The kernel's default ephemeral range, when /proc does not say.
const DEFAULT_EPHEMERAL: (u16, u16) = (32_768, 60_999);

/// A loopback port this launcher holds until the claim is dropped.
#[derive(Debug)]
pub struct PortClaim {
    port: u16,
    /// `None` when the lock folder cannot be used (then only the bind
    /// check and the range keep the port free).
    _lock: Option<File>,
}

impl PortClaim {
    pub fn port(&self) -> u16 {
        self.port
    }
}

/// The kernel's ephemeral port range `(low, high)`.
fn ephemeral_range() -> (u16, u16) {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| {
            let mut it = s.split_whitespace().map(str::parse::<u16>);
            match (it.next(), it.next()) {
                (Some(Ok(lo)), Some(Ok(hi))) if lo <= hi => Some((lo, hi)),
                _ => None,
            }
        })
        .unwrap_or(DEFAULT_EPHEMERAL)
}

/// The pool: up to [`POOL_SIZE`] ports just below the ephemeral range, or
/// just above it when there is no room below.
fn pool((lo, hi): (u16, u16)) -> std::ops::Range<u16> {
    if lo > POOL_FLOOR {
        lo.saturating_sub(POOL_SIZE).max(POOL_FLOOR)..lo
    } else {
        let start = hi.saturating_add(1);
        start..start.saturating_add(POOL_SIZE)
    }
}

fn lock_dir() -> PathBuf {
    std::env::temp_dir().join("halo-ports")
}

/// Claim a free loopback port for a child to listen on.
pub fn claim() -> anyhow::Result<PortClaim> {
    let ephemeral = ephemeral_range();
    let range = pool(ephemeral);
    anyhow::ensure!(
        !range.is_empty(),
        "no room for a port pool outside the ephemeral range {ephemeral:?}"
    );
    let dir = lock_dir();
    let locks = match std::fs::create_dir_all(&dir) {
        Ok(()) => true,
        Err(e) => {
            tracing::warn!(folder = %dir.display(), error = %e, "cannot use the port lock folder: ports are only checked free, not claimed against other launchers");
            false
        }
    };
    // Start where this process's id points, so launchers started together
    // do not all try the same ports first.
    let len = u32::from(range.end - range.start);
    let offset = std::process::id().wrapping_mul(2_654_435_761) % len;
    for i in 0..len {
        let port = range.start + ((offset + i) % len) as u16;
        let lock = if locks {
            match try_lock(&dir, port) {
                Some(f) => Some(f),
                None => continue,
            }
        } else {
            None
        };
        // Held by something that is not a halo launcher: skip it. The
        // listener closes at once (no connection, so no TIME_WAIT).
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_err() {
            continue;
        }
        return Ok(PortClaim { port, _lock: lock });
    }
    anyhow::bail!(
        "every loopback port in {}..{} is taken or claimed (locks in {})",
        range.start,
        range.end,
        dir.display()
    )
}

/// The lock of `port`, if no other holder has it.
fn try_lock(dir: &std::path::Path, port: u16) -> Option<File> {
    let path = dir.join(format!("{port}.lock"));
    let f = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| tracing::debug!(path = %path.display(), error = %e, "cannot open a port lock"))
        .ok()?;
    f.try_lock().ok().map(|()| f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// The tests claim from the same starting port (one process): one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

    #[test]
    fn the_pool_sits_outside_the_ephemeral_range() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        assert_eq!(pool((32_768, 60_999)), 24_576..32_768);
        assert_eq!(pool((15_000, 60_999)), 10_000..15_000);
        assert_eq!(pool((1_024, 40_000)), 40_001..48_193);
        assert_eq!(pool((1_024, 65_535)), 65_535..65_535);
        let (lo, hi) = ephemeral_range();
        let p = claim().expect("a port").port();
        assert!(p < lo || p > hi, "{p} in the ephemeral range {lo}..={hi}");
    }

    #[test]
    fn a_claimed_port_is_not_claimed_again_until_released() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let held: Vec<PortClaim> = (0..20).map(|_| claim().expect("a port")).collect();
        let mut ports: Vec<u16> = held.iter().map(PortClaim::port).collect();
        ports.sort_unstable();
        ports.dedup();
        assert_eq!(ports.len(), 20, "a port was claimed twice");
        // Its lock is taken while it is held, and free once it is dropped.
        let p = held[0].port();
        assert!(try_lock(&lock_dir(), p).is_none());
        drop(held);
        assert!(try_lock(&lock_dir(), p).is_some());
    }

    #[test]
    fn a_port_something_listens_on_is_skipped() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let first = claim().expect("a port");
        let p = first.port();
        drop(first);
        // Something else binds it; the next claims never return it.
        let Ok(_squatter) = std::net::TcpListener::bind(("127.0.0.1", p)) else {
            return; // another test took it in between: nothing to check
        };
        let held: Vec<PortClaim> = (0..50).map(|_| claim().expect("a port")).collect();
        assert!(held.iter().all(|c| c.port() != p));
    }
}

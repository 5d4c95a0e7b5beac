//! Framing shared by every message: `b"HL"`, protocol version (u16 LE),
//! message kind (u8), then the bincode body.
//!
//! Decoding never panics on untrusted bytes: every failure is a typed
//! [`DecodeError`], which receivers count (the link crate's `MalformedCounter`).

use serde::{de::DeserializeOwned, Serialize};

/// Bumped whenever any message layout changes.
pub const PROTOCOL_VERSION: u16 = 8;

const MAGIC: [u8; 2] = *b"HL";
/// Magic (2) + version (2) + kind (1).
pub const HEADER_LEN: usize = 5;
/// Upper bound on a body, so a forged length prefix cannot make the decoder
/// allocate gigabytes.
pub const MAX_BODY_BYTES: usize = 1 << 20;
/// The bound for a message that may be large ([`Message::LARGE`]): a
/// command's outcome, which may carry a flight-software journal.
pub const MAX_LARGE_BODY_BYTES: usize = 64 << 20;

/// A message type that can travel on a halo link.
pub trait Message: Serialize + DeserializeOwned {
    /// Unique kind byte, checked on decode so one topic's bytes are never
    /// read as another message.
    const KIND: u8;
    /// Human name used in errors and logs.
    const NAME: &'static str;
    /// Bounded by [`MAX_LARGE_BODY_BYTES`] instead of [`MAX_BODY_BYTES`].
    const LARGE: bool = false;
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error(
        "message too short: {len} bytes, a halo message starts with a {HEADER_LEN}-byte header"
    )]
    Truncated { len: usize },
    #[error("not a halo message: magic bytes {found:02x?}, expected {MAGIC:02x?}")]
    BadMagic { found: [u8; 2] },
    #[error("protocol version mismatch: peer sent v{theirs}, this build speaks v{ours}; run the same halo release on every node")]
    VersionMismatch { ours: u16, theirs: u16 },
    #[error("wrong message kind on this topic: expected {expected} (kind {expected_kind}), got kind {found}")]
    WrongKind {
        expected: &'static str,
        expected_kind: u8,
        found: u8,
    },
    #[error("body of {len} bytes exceeds the {limit}-byte limit")]
    TooLarge { len: usize, limit: usize },
    #[error("malformed {kind} body: {reason}")]
    Body { kind: &'static str, reason: String },
    #[error("{kind} body has {extra} trailing bytes")]
    Trailing { kind: &'static str, extra: usize },
}

#[derive(Debug, thiserror::Error)]
#[error("cannot encode {kind}: {reason}")]
pub struct EncodeError {
    pub kind: &'static str,
    pub reason: String,
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_BODY_BYTES>()
}

fn large_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_LARGE_BODY_BYTES>()
}

/// Frame and encode one message.
pub fn encode<M: Message>(msg: &M) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out.push(M::KIND);
    bincode::serde::encode_into_std_write(msg, &mut out, config()).map_err(|e| EncodeError {
        kind: M::NAME,
        reason: e.to_string(),
    })?;
    Ok(out)
}

/// Check the header and decode one message of type `M`.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    if bytes.len() < HEADER_LEN {
        return Err(DecodeError::Truncated { len: bytes.len() });
    }
    let found = [bytes[0], bytes[1]];
    if found != MAGIC {
        return Err(DecodeError::BadMagic { found });
    }
    let theirs = u16::from_le_bytes([bytes[2], bytes[3]]);
    if theirs != PROTOCOL_VERSION {
        return Err(DecodeError::VersionMismatch {
            ours: PROTOCOL_VERSION,
            theirs,
        });
    }
    if bytes[4] != M::KIND {
        return Err(DecodeError::WrongKind {
            expected: M::NAME,
            expected_kind: M::KIND,
            found: bytes[4],
        });
    }
    let body = &bytes[HEADER_LEN..];
    let limit = if M::LARGE {
        MAX_LARGE_BODY_BYTES
    } else {
        MAX_BODY_BYTES
    };
    if body.len() > limit {
        return Err(DecodeError::TooLarge {
            len: body.len(),
            limit,
        });
    }
    let decoded = if M::LARGE {
        bincode::serde::decode_from_slice(body, large_config())
    } else {
        bincode::serde::decode_from_slice(body, config())
    };
    let (msg, used): (M, usize) = decoded.map_err(|e| DecodeError::Body {
        kind: M::NAME,
        reason: e.to_string(),
    })?;
    if used != body.len() {
        return Err(DecodeError::Trailing {
            kind: M::NAME,
            extra: body.len() - used,
        });
    }
    Ok(msg)
}

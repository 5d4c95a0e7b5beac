//! One deputy → dynamics server, on the plant bus: the actuator command
//! answering one sensor tick. The server saturates it per axis.
//!
//! **Origin.** Only deputy *k*'s own process may command spacecraft *k*.
//! The launcher draws a 256-bit mission secret *S* and hands the dynamics
//! server *S*, and deputy *k* only its key K_k = HMAC-SHA256(S, "halo plant
//! deputy" ‖ k). Each command carries tag = HMAC-SHA256(K_k, deputy ‖ tick ‖
//! thrust ‖ torque) (RFC 2104); the server derives K_k from *S* and drops and
//! counts every command whose tag does not verify. A deputy's key cannot
//! command another spacecraft, and a tag is bound to its tick, so a copy
//! replayed later is stale.

use crate::keys::DeputyId;
use crate::wire::Message;
use hmac::{Hmac, Mac};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorCommand {
    pub deputy: DeputyId,
    /// The sensor tick this command answers.
    pub tick: u64,
    /// Thrust force in Hill's axes, N (held for the tick: zero-order hold).
    pub thrust_hill_n: [f64; 3],
    /// Reaction-wheel torque applied to the body, body axes, N·m.
    pub torque_body_nm: [f64; 3],
    /// Origin tag ([`PlantKey::sign`]); all zero when the plant bus runs
    /// without authentication.
    pub tag: [u8; 32],
}

impl ActuatorCommand {
    /// An untagged command (sign it with [`PlantKey::sign`] before sending
    /// to a server that authenticates).
    pub fn new(
        deputy: DeputyId,
        tick: u64,
        thrust_hill_n: [f64; 3],
        torque_body_nm: [f64; 3],
    ) -> Self {
        Self {
            deputy,
            tick,
            thrust_hill_n,
            torque_body_nm,
            tag: [0; 32],
        }
    }

    /// The bytes the tag covers: deputy (u32 LE), tick (u64 LE), then the
    /// six f64 (LE bit patterns).
    fn signed_bytes(&self) -> [u8; 60] {
        let mut b = [0u8; 60];
        b[..4].copy_from_slice(&self.deputy.0.to_le_bytes());
        b[4..12].copy_from_slice(&self.tick.to_le_bytes());
        for (i, v) in self
            .thrust_hill_n
            .iter()
            .chain(&self.torque_body_nm)
            .enumerate()
        {
            b[12 + 8 * i..20 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }
}

impl Message for ActuatorCommand {
    const KIND: u8 = 2;
    const NAME: &'static str = "ActuatorCommand";
}

type HmacSha256 = Hmac<Sha256>;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyParseError {
    #[error("a plant key or secret is 64 hex digits (32 bytes); got {0} characters")]
    Length(usize),
    #[error("a plant key or secret is hex digits only; found {0:?}")]
    NotHex(char),
}

fn parse_hex32(text: &str) -> Result<[u8; 32], KeyParseError> {
    let t = text.trim();
    if t.len() != 64 {
        return Err(KeyParseError::Length(t.chars().count()));
    }
    let mut out = [0u8; 32];
    let digits: Vec<u8> = t
        .chars()
        .map(|c| {
            c.to_digit(16)
                .map(|d| d as u8)
                .ok_or(KeyParseError::NotHex(c))
        })
        .collect::<Result<_, _>>()?;
    for (o, pair) in out.iter_mut().zip(digits.chunks(2)) {
        *o = pair[0] << 4 | pair[1];
    }
    Ok(out)
}

fn hex(bytes: &[u8; 32]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The mission secret *S*, held by the dynamics server (and the launcher).
#[derive(Clone, PartialEq, Eq)]
pub struct PlantSecret([u8; 32]);

/// Deputy *k*'s key K_k, held by deputy *k*'s process only.
#[derive(Clone, PartialEq, Eq)]
pub struct PlantKey([u8; 32]);

impl std::fmt::Debug for PlantSecret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PlantSecret(..)")
    }
}

impl std::fmt::Debug for PlantKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PlantKey(..)")
    }
}

fn hmac(key: &[u8], data: &[u8]) -> [u8; 32] {
    // HMAC accepts keys of any length (RFC 2104 §2), so new_from_slice cannot fail here.
    let mut m = <HmacSha256 as Mac>::new_from_slice(key).unwrap_or_else(|_| unreachable!());
    m.update(data);
    m.finalize().into_bytes().into()
}

impl PlantSecret {
    pub fn from_bytes(b: [u8; 32]) -> Self {
        Self(b)
    }

    /// 64 hex digits (surrounding whitespace ignored, as in a key file).
    pub fn from_hex(text: &str) -> Result<Self, KeyParseError> {
        parse_hex32(text).map(Self)
    }

    pub fn to_hex(&self) -> String {
        hex(&self.0)
    }

    /// K_k = HMAC-SHA256(S, "halo plant deputy" ‖ k as u32 LE).
    pub fn key_for(&self, deputy: DeputyId) -> PlantKey {
        let mut label = b"halo plant deputy".to_vec();
        label.extend_from_slice(&deputy.0.to_le_bytes());
        PlantKey(hmac(&self.0, &label))
    }

    /// Does `cmd` carry its deputy's tag? Constant-time comparison.
    pub fn verify(&self, cmd: &ActuatorCommand) -> bool {
        self.key_for(cmd.deputy).verify(cmd)
    }
}

impl PlantKey {
    pub fn from_hex(text: &str) -> Result<Self, KeyParseError> {
        parse_hex32(text).map(Self)
    }

    pub fn to_hex(&self) -> String {
        hex(&self.0)
    }

    /// Tag `cmd` (its deputy, tick, thrust and torque) with this key.
    pub fn sign(&self, cmd: &mut ActuatorCommand) {
        cmd.tag = hmac(&self.0, &cmd.signed_bytes());
    }

    /// Constant-time check of `cmd`'s tag against this key.
    pub fn verify(&self, cmd: &ActuatorCommand) -> bool {
        let Ok(mut m) = <HmacSha256 as Mac>::new_from_slice(&self.0) else {
            return false;
        };
        m.update(&cmd.signed_bytes());
        m.verify_slice(&cmd.tag).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn secret() -> PlantSecret {
        PlantSecret::from_bytes([7; 32])
    }

    #[test]
    fn hmac_matches_rfc4231_test_case_2() {
        // RFC 4231 §4.3: key "Jefe", data "what do ya want for nothing?".
        let t = hmac(b"Jefe", b"what do ya want for nothing?");
        assert_eq!(
            hex(&t),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }

    #[test]
    fn only_the_deputys_own_key_verifies_its_commands() {
        let s = secret();
        let mut c = ActuatorCommand::new(DeputyId(2), 41, [0.5, 0.0, -1.0], [0.0; 3]);
        assert!(!s.verify(&c), "an untagged command must not verify");
        s.key_for(DeputyId(2)).sign(&mut c);
        assert!(s.verify(&c));
        // Deputy 1's key cannot command spacecraft 2.
        let mut forged = c.clone();
        s.key_for(DeputyId(1)).sign(&mut forged);
        assert!(!s.verify(&forged));
        // Any change to what was signed breaks the tag: tick, thrust, id.
        for edit in [
            |c: &mut ActuatorCommand| c.tick += 1,
            |c: &mut ActuatorCommand| c.thrust_hill_n[1] = 1.0,
            |c: &mut ActuatorCommand| c.torque_body_nm[2] = -0.0,
            |c: &mut ActuatorCommand| c.deputy = DeputyId(1),
        ] {
            let mut e = c.clone();
            edit(&mut e);
            assert!(!s.verify(&e), "{e:?}");
        }
        // Another mission's secret derives other keys.
        assert!(!PlantSecret::from_bytes([8; 32]).verify(&c));
    }

    #[test]
    fn keys_round_trip_through_hex_and_bad_text_is_named() {
        let s = secret();
        let k = s.key_for(DeputyId(3));
        assert_eq!(PlantKey::from_hex(&format!(" {}\n", k.to_hex())), Ok(k));
        assert_eq!(PlantSecret::from_hex(&s.to_hex()), Ok(s));
        assert_eq!(PlantKey::from_hex("abc"), Err(KeyParseError::Length(3)));
        let bad = format!("{}g", "0".repeat(63));
        assert_eq!(PlantKey::from_hex(&bad), Err(KeyParseError::NotHex('g')));
        assert_eq!(format!("{:?}", secret()), "PlantSecret(..)");
    }
}

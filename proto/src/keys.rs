//! The zenoh key-expression scheme, built and parsed in one place.
//!
//! ```text
//! halo/<mission>/plant/<id>/sensors     dynamics → deputy      (plant bus)
//! halo/<mission>/plant/<id>/actuator    deputy → dynamics      (plant bus)
//! halo/<mission>/plant/<id>/alive       deputy liveliness      (plant bus)
//! halo/<mission>/sim/status             dynamics → observers   (plant bus)
//! halo/<mission>/sim/end                dynamics → everyone    (plant bus)
//! halo/<mission>/sim/join               deputy → dynamics scenario check (plant bus, query)
//! halo/<mission>/deputy/<id>/downlink   deputy → ground telemetry and RTA records (radio)
//! halo/<mission>/deputy/<id>/command    ground → deputy        (radio)
//! halo/<mission>/deputy/<id>/alive      deputy liveliness      (radio)
//! halo/<mission>/deputy/<id>/ack        deputy → ground command outcomes (radio)
//! halo/<mission>/deputy/<id>/heartbeat  deputy → ground        (radio: ground link)
//! halo/<mission>/ground/heartbeat       ground → deputies      (radio: ground links)
//! halo/<mission>/ground/alive           ground liveliness      (radio: ground links)
//! halo/<mission>/ground/command/<user>  operator → ground      (radio, query; <user>: the operator's radio login)
//! halo/<mission>/ground/query           operator → ground: fleet status, timeline, history (radio, query)
//! halo/<mission>/fleet/<id>             deputy → other deputies (radio: crosslinks)
//! halo/<mission>/fleet/<id>/heartbeat   deputy → other deputies (radio: crosslinks)
//! halo/<mission>/fleet/<id>/alive       deputy liveliness      (radio: crosslinks)
//! ```
//!
//! The mission name is a per-run namespace, so parallel runs (and parallel
//! tests) on one machine never hear each other.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A deputy's identifier: a small positive integer, unique in a mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct DeputyId(pub u32);

impl fmt::Display for DeputyId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A radio login (and the last chunk of an operator's command key): 1-64
/// characters from A-Z a-z 0-9 _ -, so it is a plain key chunk.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct UserName(String);

impl UserName {
    pub fn new(s: &str) -> Result<Self, KeyError> {
        if valid_mission(s) {
            Ok(Self(s.to_string()))
        } else {
            Err(KeyError::BadUser(s.to_string()))
        }
    }
    /// `s` with every character a key chunk may not hold replaced by `_`
    /// (a login name such as `j.doe` becomes `j_doe`).
    pub fn sanitized(s: &str) -> Self {
        let mut t: String = s
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .take(64)
            .collect();
        if t.is_empty() {
            t.push_str("operator");
        }
        Self(t)
    }
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for UserName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl TryFrom<String> for UserName {
    type Error = KeyError;
    fn try_from(s: String) -> Result<Self, KeyError> {
        Self::new(&s)
    }
}

impl From<UserName> for String {
    fn from(u: UserName) -> String {
        u.0
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("user name {0:?} is invalid: use 1-64 characters from A-Z a-z 0-9 _ -")]
    BadUser(String),
    #[error("mission name {0:?} is invalid: use 1-64 characters from A-Z a-z 0-9 _ -")]
    BadMission(String),
    #[error("key {0:?} is not a halo key (expected halo/<mission>/...)")]
    NotHalo(String),
    #[error("key {key:?} belongs to mission {found:?}, not {expected:?}")]
    OtherMission {
        key: String,
        found: String,
        expected: String,
    },
    #[error("key {0:?} has an unknown topic layout")]
    UnknownTopic(String),
    #[error("key {key:?} has a bad deputy id {id:?}")]
    BadDeputy { key: String, id: String },
}

/// The topics of the scheme, as parsed from a key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Topic {
    Sensors(DeputyId),
    Actuator(DeputyId),
    PlantAlive(DeputyId),
    SimStatus,
    SimEnd,
    SimJoin,
    Downlink(DeputyId),
    Command(DeputyId),
    RadioAlive(DeputyId),
    Ack(DeputyId),
    /// An operator's command request; the radio's access control lets
    /// only the operator logged in as that user query this key.
    GroundCommand(UserName),
    GroundQuery,
    Fleet(DeputyId),
    Heartbeat(DeputyId),
    GroundHeartbeat,
    GroundAlive,
    FleetHeartbeat(DeputyId),
    FleetAlive(DeputyId),
}

/// Key builder/parser bound to one mission namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    mission: String,
    prefix: String,
}

fn valid_mission(m: &str) -> bool {
    (1..=64).contains(&m.len())
        && m.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl Keys {
    pub fn new(mission: &str) -> Result<Self, KeyError> {
        if !valid_mission(mission) {
            return Err(KeyError::BadMission(mission.to_string()));
        }
        Ok(Self {
            mission: mission.to_string(),
            prefix: format!("halo/{mission}"),
        })
    }

    pub fn mission(&self) -> &str {
        &self.mission
    }

    pub fn sensors(&self, id: DeputyId) -> String {
        format!("{}/plant/{id}/sensors", self.prefix)
    }
    pub fn actuator(&self, id: DeputyId) -> String {
        format!("{}/plant/{id}/actuator", self.prefix)
    }
    pub fn actuator_all(&self) -> String {
        format!("{}/plant/*/actuator", self.prefix)
    }
    pub fn plant_alive(&self, id: DeputyId) -> String {
        format!("{}/plant/{id}/alive", self.prefix)
    }
    pub fn plant_alive_all(&self) -> String {
        format!("{}/plant/*/alive", self.prefix)
    }
    pub fn sim_status(&self) -> String {
        format!("{}/sim/status", self.prefix)
    }
    pub fn sim_end(&self) -> String {
        format!("{}/sim/end", self.prefix)
    }
    /// The dynamics server's join check (queryable).
    pub fn sim_join(&self) -> String {
        format!("{}/sim/join", self.prefix)
    }
    /// A deputy's numbered records (telemetry, RTA events) to the ground.
    pub fn downlink(&self, id: DeputyId) -> String {
        format!("{}/deputy/{id}/downlink", self.prefix)
    }
    pub fn downlink_all(&self) -> String {
        format!("{}/deputy/*/downlink", self.prefix)
    }
    pub fn command(&self, id: DeputyId) -> String {
        format!("{}/deputy/{id}/command", self.prefix)
    }
    pub fn radio_alive(&self, id: DeputyId) -> String {
        format!("{}/deputy/{id}/alive", self.prefix)
    }
    pub fn radio_alive_all(&self) -> String {
        format!("{}/deputy/*/alive", self.prefix)
    }
    pub fn ack(&self, id: DeputyId) -> String {
        format!("{}/deputy/{id}/ack", self.prefix)
    }
    pub fn ack_all(&self) -> String {
        format!("{}/deputy/*/ack", self.prefix)
    }
    /// Where operator `user` asks the ground station to send a command.
    pub fn ground_command(&self, user: &UserName) -> String {
        format!("{}/ground/command/{user}", self.prefix)
    }
    /// The ground station's operator-command queryable (every operator).
    pub fn ground_command_all(&self) -> String {
        format!("{}/ground/command/*", self.prefix)
    }
    /// Every key of this mission (access-control rules that must cover
    /// every declaration).
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }
    /// The ground station's queryable for the operator's questions.
    pub fn ground_query(&self) -> String {
        format!("{}/ground/query", self.prefix)
    }
    pub fn fleet(&self, id: DeputyId) -> String {
        format!("{}/fleet/{id}", self.prefix)
    }
    pub fn fleet_all(&self) -> String {
        format!("{}/fleet/*", self.prefix)
    }
    /// A deputy's heartbeat to the ground (ground link).
    pub fn heartbeat(&self, id: DeputyId) -> String {
        format!("{}/deputy/{id}/heartbeat", self.prefix)
    }
    pub fn heartbeat_all(&self) -> String {
        format!("{}/deputy/*/heartbeat", self.prefix)
    }
    /// The ground station's heartbeat to every deputy (ground links).
    pub fn ground_heartbeat(&self) -> String {
        format!("{}/ground/heartbeat", self.prefix)
    }
    /// The ground station's liveliness on the radio.
    pub fn ground_alive(&self) -> String {
        format!("{}/ground/alive", self.prefix)
    }
    /// A deputy's heartbeat to its neighbours (crosslinks).
    pub fn fleet_heartbeat(&self, id: DeputyId) -> String {
        format!("{}/fleet/{id}/heartbeat", self.prefix)
    }
    pub fn fleet_heartbeat_all(&self) -> String {
        format!("{}/fleet/*/heartbeat", self.prefix)
    }
    /// A deputy's liveliness on the crosslinks.
    pub fn fleet_alive(&self, id: DeputyId) -> String {
        format!("{}/fleet/{id}/alive", self.prefix)
    }
    pub fn fleet_alive_all(&self) -> String {
        format!("{}/fleet/*/alive", self.prefix)
    }

    /// Parse a concrete key of this mission.
    pub fn parse(&self, key: &str) -> Result<Topic, KeyError> {
        let parts: Vec<&str> = key.split('/').collect();
        if parts.len() < 3 || parts[0] != "halo" {
            return Err(KeyError::NotHalo(key.to_string()));
        }
        if parts[1] != self.mission {
            return Err(KeyError::OtherMission {
                key: key.to_string(),
                found: parts[1].to_string(),
                expected: self.mission.clone(),
            });
        }
        let id = |s: &str| -> Result<DeputyId, KeyError> {
            s.parse::<u32>()
                .map(DeputyId)
                .map_err(|_| KeyError::BadDeputy {
                    key: key.to_string(),
                    id: s.to_string(),
                })
        };
        match &parts[2..] {
            ["plant", d, "sensors"] => Ok(Topic::Sensors(id(d)?)),
            ["plant", d, "actuator"] => Ok(Topic::Actuator(id(d)?)),
            ["plant", d, "alive"] => Ok(Topic::PlantAlive(id(d)?)),
            ["sim", "status"] => Ok(Topic::SimStatus),
            ["sim", "end"] => Ok(Topic::SimEnd),
            ["sim", "join"] => Ok(Topic::SimJoin),
            ["deputy", d, "downlink"] => Ok(Topic::Downlink(id(d)?)),
            ["deputy", d, "command"] => Ok(Topic::Command(id(d)?)),
            ["deputy", d, "alive"] => Ok(Topic::RadioAlive(id(d)?)),
            ["deputy", d, "ack"] => Ok(Topic::Ack(id(d)?)),
            ["ground", "command", u] => UserName::new(u)
                .map(Topic::GroundCommand)
                .map_err(|_| KeyError::UnknownTopic(key.to_string())),
            ["ground", "query"] => Ok(Topic::GroundQuery),
            ["fleet", d] => Ok(Topic::Fleet(id(d)?)),
            ["deputy", d, "heartbeat"] => Ok(Topic::Heartbeat(id(d)?)),
            ["ground", "heartbeat"] => Ok(Topic::GroundHeartbeat),
            ["ground", "alive"] => Ok(Topic::GroundAlive),
            ["fleet", d, "heartbeat"] => Ok(Topic::FleetHeartbeat(id(d)?)),
            ["fleet", d, "alive"] => Ok(Topic::FleetAlive(id(d)?)),
            _ => Err(KeyError::UnknownTopic(key.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_key_parses_back() {
        let k = Keys::new("test-1").unwrap();
        let d = DeputyId(7);
        assert_eq!(k.parse(&k.sensors(d)), Ok(Topic::Sensors(d)));
        assert_eq!(k.parse(&k.actuator(d)), Ok(Topic::Actuator(d)));
        assert_eq!(k.parse(&k.plant_alive(d)), Ok(Topic::PlantAlive(d)));
        assert_eq!(k.parse(&k.sim_status()), Ok(Topic::SimStatus));
        assert_eq!(k.parse(&k.sim_end()), Ok(Topic::SimEnd));
        assert_eq!(k.parse(&k.sim_join()), Ok(Topic::SimJoin));
        assert_eq!(k.parse(&k.downlink(d)), Ok(Topic::Downlink(d)));
        assert_eq!(k.parse(&k.command(d)), Ok(Topic::Command(d)));
        assert_eq!(k.parse(&k.radio_alive(d)), Ok(Topic::RadioAlive(d)));
        assert_eq!(k.parse(&k.fleet(d)), Ok(Topic::Fleet(d)));
        assert_eq!(k.parse(&k.ack(d)), Ok(Topic::Ack(d)));
        let alice = UserName::new("operator-alice").unwrap();
        assert_eq!(
            k.parse(&k.ground_command(&alice)),
            Ok(Topic::GroundCommand(alice.clone()))
        );
        assert!(k.parse("halo/m/ground/command/a$b").is_err());
        assert_eq!(k.parse(&k.ground_query()), Ok(Topic::GroundQuery));
        assert_eq!(k.parse(&k.heartbeat(d)), Ok(Topic::Heartbeat(d)));
        assert_eq!(k.parse(&k.ground_heartbeat()), Ok(Topic::GroundHeartbeat));
        assert_eq!(k.parse(&k.ground_alive()), Ok(Topic::GroundAlive));
        assert_eq!(k.parse(&k.fleet_heartbeat(d)), Ok(Topic::FleetHeartbeat(d)));
        assert_eq!(k.parse(&k.fleet_alive(d)), Ok(Topic::FleetAlive(d)));
    }

    #[test]
    fn bad_keys_and_missions_are_rejected() {
        assert!(Keys::new("").is_err());
        assert!(Keys::new("a/b").is_err());
        assert!(Keys::new("a*").is_err());
        let k = Keys::new("m").unwrap();
        assert!(matches!(
            k.parse("foo/m/sim/end"),
            Err(KeyError::NotHalo(_))
        ));
        assert!(matches!(
            k.parse("halo/other/sim/end"),
            Err(KeyError::OtherMission { .. })
        ));
        assert!(matches!(
            k.parse("halo/m/plant/x/sensors"),
            Err(KeyError::BadDeputy { .. })
        ));
        assert!(matches!(
            k.parse("halo/m/plant/1/nothing"),
            Err(KeyError::UnknownTopic(_))
        ));
    }
}

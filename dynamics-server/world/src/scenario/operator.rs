//! The operator's plan (`[[commands]]`): commands `halo up` sends to the
//! ground station on mission time, as `halo ground …` would, so a scripted
//! run (a chaos row: "the ground station restarted with commands in
//! flight") exercises the whole command path. Each outcome is in
//! `summary.json` → `commands`.
//!
//! ```toml
//! [[commands]]
//! at_s = 550.0                 # mission time it is sent, s
//! deputy = 2
//! command = { rta-set-enabled = { constraint = "sun_keep_out", enabled = false } }
//! timeout_s = 8.0              # the operator's wait for an outcome (wall s)
//! ```
//!
//! `command` is one of: `{ set-controller = "baseline" }`,
//! `{ rta-set-enabled = { constraint, enabled } }`,
//! `{ rta-set-param = { constraint, param, value } }`,
//! `{ rta-set-priority = { order = [...] } }`, `"rta-show"`, `"snapshot"`.

use halo_proto::command::CommandBody;
use serde::{Deserialize, Serialize};

/// One planned operator command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedCommand {
    /// Mission time it is sent, s (at the first progress report at or
    /// after it: every `mission.status_period_s`).
    pub at_s: f64,
    pub deputy: u32,
    pub command: CommandBody,
    /// How long the operator waits for its outcome, wall-clock s (through
    /// resends and a restarting station), (0, 60].
    #[serde(default = "default_timeout_s")]
    pub timeout_s: f64,
}

fn default_timeout_s() -> f64 {
    10.0
}

impl PlannedCommand {
    /// Is it well-formed for a fleet of `n` deputies?
    pub fn check(&self, n: u32) -> Result<(), String> {
        if !(self.at_s.is_finite() && (0.0..=1e9).contains(&self.at_s)) {
            return Err(format!("at_s = {} must be in [0, 1e9]", self.at_s));
        }
        if !(1..=n).contains(&self.deputy) {
            return Err(format!(
                "deputy = {}: there is no such deputy in a fleet of {n}",
                self.deputy
            ));
        }
        if !(self.timeout_s > 0.0 && self.timeout_s <= 60.0) {
            return Err(format!("timeout_s = {} must be in (0, 60]", self.timeout_s));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planned_command_reads_from_toml_and_is_checked() {
        let c: PlannedCommand = toml::from_str(
            "at_s = 5.0\ndeputy = 2\ncommand = { rta-set-param = { constraint = \"keep_in\", param = \"radius_m\", value = 900.0 } }\n",
        )
        .unwrap();
        assert_eq!(
            c.command,
            CommandBody::RtaSetParam {
                constraint: "keep_in".into(),
                param: "radius_m".into(),
                value: 900.0
            }
        );
        assert_eq!(c.timeout_s, 10.0);
        assert!(c.check(2).is_ok());
        assert!(c.check(1).unwrap_err().contains("no such deputy"));
        let q: PlannedCommand =
            toml::from_str("at_s = 1.0\ndeputy = 1\ncommand = \"snapshot\"\ntimeout_s = 0\n")
                .unwrap();
        assert_eq!(q.command, CommandBody::Snapshot);
        assert!(q.check(1).unwrap_err().contains("timeout_s"));
    }
}

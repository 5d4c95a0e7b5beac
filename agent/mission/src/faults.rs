//! A schedule of the common faults, as a [`Hook`]: radio links cut or
//! slowed, sensor readings delayed, thrusters stuck or failed off, processes killed and
//! restarted, each over a window of ticks.

use crate::{Fate, Hook, Roster};
use halo_proto::actuator::ActuatorCommand;
use halo_proto::fleet::FleetMessage;
use halo_proto::sensors::Sensors;
use halo_proto::DeputyId;
use halo_rta::FailedThrust;
use std::ops::Range;

#[derive(Debug, Clone)]
enum Rule {
    /// Fleet messages from `from` to `to` (any, if `None`) are lost.
    CutFleet {
        from: Option<DeputyId>,
        to: Option<DeputyId>,
        ticks: Range<u64>,
    },
    /// Fleet messages from `from` to `to` arrive `by` ticks late.
    DelayFleet {
        from: Option<DeputyId>,
        to: Option<DeputyId>,
        ticks: Range<u64>,
        by: u64,
    },
    /// A deputy's sensor readings arrive `by` ticks late.
    DelaySensors {
        deputy: DeputyId,
        ticks: Range<u64>,
        by: u64,
    },
    /// A deputy's thrusters fire `thrust_hill_n` whatever they are commanded.
    StuckThrust {
        deputy: DeputyId,
        ticks: Range<u64>,
        thrust_hill_n: [f64; 3],
    },
    /// One of a deputy's thrust directions (`axis`, the positive or the
    /// negative side) fires nothing over `ticks`.
    DeadThrust {
        deputy: DeputyId,
        sides: FailedThrust,
        ticks: Range<u64>,
    },
    /// A deputy's process dies at `at`.
    Kill { deputy: DeputyId, at: u64 },
    /// A deputy's process starts (again) at `at`.
    Start { deputy: DeputyId, at: u64 },
}

/// A fault schedule; build it with the methods, fly it with
/// [`crate::Mission::with_hook`].
#[derive(Debug, Clone, Default)]
pub struct Faults {
    rules: Vec<Rule>,
    /// Messages the schedule dropped, and held back.
    pub dropped: u64,
    pub delayed: u64,
}

fn matches(from: Option<DeputyId>, to: Option<DeputyId>, m: &FleetMessage, t: DeputyId) -> bool {
    from.is_none_or(|f| f == m.from) && to.is_none_or(|x| x == t)
}

impl Faults {
    pub fn new() -> Self {
        Self::default()
    }

    /// Cut the radio from `from` to `to` (every deputy for `None`) over `ticks`.
    pub fn cut_fleet(
        mut self,
        from: Option<DeputyId>,
        to: Option<DeputyId>,
        ticks: Range<u64>,
    ) -> Self {
        self.rules.push(Rule::CutFleet { from, to, ticks });
        self
    }

    /// Delay the radio from `from` to `to` by `by` ticks over `ticks`.
    pub fn delay_fleet(
        mut self,
        from: Option<DeputyId>,
        to: Option<DeputyId>,
        ticks: Range<u64>,
        by: u64,
    ) -> Self {
        self.rules.push(Rule::DelayFleet {
            from,
            to,
            ticks,
            by,
        });
        self
    }

    /// Delay a deputy's sensor readings by `by` ticks over `ticks`.
    pub fn delay_sensors(mut self, deputy: DeputyId, ticks: Range<u64>, by: u64) -> Self {
        self.rules.push(Rule::DelaySensors { deputy, ticks, by });
        self
    }

    /// Make a deputy's thrusters fire `thrust_hill_n` over `ticks`.
    pub fn stuck_thrust(
        mut self,
        deputy: DeputyId,
        ticks: Range<u64>,
        thrust_hill_n: [f64; 3],
    ) -> Self {
        self.rules.push(Rule::StuckThrust {
            deputy,
            ticks,
            thrust_hill_n,
        });
        self
    }

    /// Fail one thrust direction of a deputy off over `ticks`: thrust along
    /// `axis` (0–2, Hill x/y/z) on the `positive` (or negative) side is
    /// lost; the other five sides fire as commanded. Its flight software is
    /// not told.
    pub fn dead_thrust(
        mut self,
        deputy: DeputyId,
        axis: usize,
        positive: bool,
        ticks: Range<u64>,
    ) -> Self {
        self.rules.push(Rule::DeadThrust {
            deputy,
            sides: FailedThrust::side(axis.min(2), positive),
            ticks,
        });
        self
    }

    /// Kill a deputy's process at tick `at`.
    pub fn kill(mut self, deputy: DeputyId, at: u64) -> Self {
        self.rules.push(Rule::Kill { deputy, at });
        self
    }

    /// Start a deputy's process (again) at tick `at`.
    pub fn start(mut self, deputy: DeputyId, at: u64) -> Self {
        self.rules.push(Rule::Start { deputy, at });
        self
    }
}

impl Hook for Faults {
    fn before_tick(&mut self, tick: u64, roster: &mut Roster) {
        for r in &self.rules {
            match r {
                Rule::Kill { deputy, at } if *at == tick => roster.remove(*deputy),
                Rule::Start { deputy, at } if *at == tick => roster.start(*deputy),
                _ => {}
            }
        }
    }

    fn sensors(&mut self, tick: u64, msg: Sensors) -> Fate<Sensors> {
        for r in &self.rules {
            if let Rule::DelaySensors { deputy, ticks, by } = r {
                if *deputy == msg.deputy && ticks.contains(&tick) {
                    self.delayed += 1;
                    return Fate::Delay { ticks: *by, msg };
                }
            }
        }
        Fate::Deliver(msg)
    }

    fn actuator(&mut self, tick: u64, mut cmd: ActuatorCommand) -> Fate<ActuatorCommand> {
        for r in &self.rules {
            match r {
                Rule::StuckThrust {
                    deputy,
                    ticks,
                    thrust_hill_n,
                } if *deputy == cmd.deputy && ticks.contains(&tick) => {
                    cmd.thrust_hill_n = *thrust_hill_n;
                }
                Rule::DeadThrust {
                    deputy,
                    sides,
                    ticks,
                } if *deputy == cmd.deputy && ticks.contains(&tick) => {
                    cmd.thrust_hill_n = sides.mask(&cmd.thrust_hill_n.into()).into();
                }
                _ => {}
            }
        }
        Fate::Deliver(cmd)
    }

    fn fleet(&mut self, tick: u64, to: DeputyId, msg: FleetMessage) -> Fate<FleetMessage> {
        for r in &self.rules {
            match r {
                Rule::CutFleet { from, to: t, ticks }
                    if ticks.contains(&tick) && matches(*from, *t, &msg, to) =>
                {
                    self.dropped += 1;
                    return Fate::Drop;
                }
                Rule::DelayFleet {
                    from,
                    to: t,
                    ticks,
                    by,
                } if ticks.contains(&tick) && matches(*from, *t, &msg, to) => {
                    self.delayed += 1;
                    return Fate::Delay { ticks: *by, msg };
                }
                _ => {}
            }
        }
        Fate::Deliver(msg)
    }
}

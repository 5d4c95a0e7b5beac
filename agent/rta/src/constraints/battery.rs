//! Constraint 13, battery charge: the state of charge stays above E_min.
//!
//! Charge integrates the panel's illumination (panel normal body +z), so it
//! depends on attitude history: enforced by switching on prediction. The
//! charge is predicted over the horizon with the attitude held fixed in
//! Hill's frame; if it would fall below the minimum, the backup points the
//! panel at the sun until the charge is `hysteresis` above the minimum.

use crate::attitude::sun_over_horizon;
use crate::barrier::{
    monitor_row, AttitudeBackup, Channel, Constraint, Hardness, Kernel, Row, Spec,
};
use crate::param_set;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

/// Samples of the prediction over the horizon.
const PREDICTION_STEPS: usize = 60;

static SPEC: Spec = Spec {
    name: "battery",
    hardness: Hardness::Soft,
    channel: Channel::Torque,
    help: "Keeps the battery above min_charge of its capacity. The filter predicts the charge horizon_s ahead from the solar \
         panel's illumination and the load; if it would run low, it points the panel (body +z) at the sun (switching \
         backup) until the charge is hysteresis above the minimum. Soft.",
};

param_set! {
    /// Parameters of [`Battery`].
    pub struct BatteryParams {
        min_charge: "fraction" in [0.0, 1.0] => "lowest battery state of charge allowed",
        horizon_s: "s" in [10.0, 50_000.0] => "how far ahead the charge is predicted",
        hysteresis: "fraction" in [0.0, 0.5] => "how far above min_charge the battery must recharge before the panel may turn away",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Battery;

impl Battery {
    pub fn new() -> Constraint<Self> {
        Constraint::new(
            Self,
            BatteryParams {
                min_charge: 0.3,
                horizon_s: 1800.0,
                hysteresis: 0.05,
            },
        )
    }

    /// Lowest charge (J) over the horizon with the attitude held in Hill's frame.
    pub fn predicted_min(p: &BatteryParams, s: &RtaState, m: &Model) -> f64 {
        let tp = &m.thermal_power;
        let panel = s.q_body_to_hill * Vector3::z();
        let (mut e, mut low) = (s.battery_j, s.battery_j);
        for (dt, sun) in sun_over_horizon(s, m, p.horizon_s, PREDICTION_STEPS) {
            e = (e + tp.power_balance(&panel, &sun) * dt).clamp(0.0, s.battery_capacity_j);
            low = low.min(e);
        }
        low
    }
}

impl Kernel for Battery {
    type Params = BatteryParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(&self, p: &BatteryParams, index: usize, s: &RtaState, _m: &Model, out: &mut Vec<Row>) {
        let phi = s.battery_j / s.battery_capacity_j.max(1.0) - p.min_charge;
        out.push(monitor_row(index, phi));
    }
    fn switch(
        &self,
        p: &BatteryParams,
        s: &RtaState,
        m: &Model,
        latched: bool,
    ) -> Option<AttitudeBackup> {
        let cap = s.battery_capacity_j.max(1.0);
        let (min, hyst) = (p.min_charge, p.hysteresis);
        // Release only once recharged above the hysteresis band and clear over the horizon.
        let predicted_low = Self::predicted_min(p, s, m) < min * cap;
        let low = predicted_low || (latched && s.battery_j < (min + hyst) * cap);
        low.then_some(AttitudeBackup::AxisToSun(Vector3::z()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::{model, state};
    use crate::barrier::Barrier;

    #[test]
    fn switches_before_the_battery_runs_low_and_releases_with_hysteresis() {
        let m = model();
        let c = Battery::new();
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        // Panel (body +z) edge-on to the sun: the 8 W load drains 14 400 J in 1800 s.
        s.sun_hill = Vector3::x();
        s.battery_capacity_j = 360_000.0;
        s.battery_j = 0.3 * 360_000.0 + 10_000.0;
        assert!(Battery::predicted_min(&c.p, &s, &m) < 0.3 * 360_000.0);
        assert_eq!(
            c.switch(&s, &m, false),
            Some(AttitudeBackup::AxisToSun(Vector3::z()))
        );
        // Panel on the sun (charging): holds until 35 %, then releases.
        s.sun_hill = Vector3::z();
        s.battery_j = 0.33 * 360_000.0;
        assert!(c.switch(&s, &m, true).is_some());
        s.battery_j = 0.36 * 360_000.0;
        assert!(c.switch(&s, &m, true).is_none());
    }
}

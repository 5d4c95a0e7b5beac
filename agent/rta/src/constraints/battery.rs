//! Constraint 13, battery charge: the state of charge stays above E_min.
//!
//! Charge integrates the panel's illumination (panel normal body +z), so it
//! depends on attitude history: enforced by switching on prediction. The
//! charge is predicted over the horizon with the attitude held fixed in
//! Hill's frame; if it would fall below the minimum, the backup points the
//! panel at the sun until the charge is `hysteresis` above the minimum.

use crate::attitude::sun_over_horizon;
use crate::constraint::AttitudeBackup;
use crate::constraint::{Barrier, Channel, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

/// Samples of the prediction over the horizon.
const PREDICTION_STEPS: usize = 60;

/// α of a monitoring row: always satisfied, never binding.
const MONITOR_ONLY: f64 = 1e9;

#[derive(Debug, Clone)]
pub struct Battery {
    params: [Param; 3],
}

impl Default for Battery {
    fn default() -> Self {
        Self {
            params: [
                Param::new("min_charge", "fraction", 0.3, 0.0, 1.0, "lowest battery state of charge allowed"),
                Param::new("horizon_s", "s", 1800.0, 10.0, 50_000.0, "how far ahead the charge is predicted"),
                Param::new("hysteresis", "fraction", 0.05, 0.0, 0.5, "how far above min_charge the battery must recharge before the panel may turn away"),
            ],
        }
    }
}

impl Battery {
    /// Lowest charge (J) over the horizon with the attitude held in Hill's frame.
    pub fn predicted_min(&self, s: &RtaState, m: &Model) -> f64 {
        let tp = &m.thermal_power;
        let panel = s.q_body_to_hill * Vector3::z();
        let (mut e, mut low) = (s.battery_j, s.battery_j);
        for (dt, sun) in sun_over_horizon(s, m, self.params[1].value, PREDICTION_STEPS) {
            e = (e + tp.power_balance(&panel, &sun) * dt).clamp(0.0, s.battery_capacity_j);
            low = low.min(e);
        }
        low
    }
}

impl Barrier for Battery {
    fn name(&self) -> &'static str {
        "battery"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn channel(&self) -> Channel {
        Channel::Torque
    }
    fn help(&self) -> &'static str {
        "Keeps the battery above min_charge of its capacity. The filter predicts the charge horizon_s ahead from the solar \
         panel's illumination and the load; if it would run low, it points the panel (body +z) at the sun (switching \
         backup) until the charge is hysteresis above the minimum. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, _m: &Model, out: &mut Vec<Row>) {
        let phi = s.battery_j / s.battery_capacity_j.max(1.0) - self.params[0].value;
        out.push(Row {
            constraint: index,
            peer: None,
            h: phi,
            phi,
            lf: 0.0,
            lg: Vector3::zeros(),
            alpha: MONITOR_ONLY,
        });
    }
    fn switch(&self, s: &RtaState, m: &Model, latched: bool) -> Option<AttitudeBackup> {
        let cap = s.battery_capacity_j.max(1.0);
        let (min, hyst) = (self.params[0].value, self.params[2].value);
        // Release only once recharged above the hysteresis band and clear over the horizon.
        let predicted_low = self.predicted_min(s, m) < min * cap;
        let low = predicted_low || (latched && s.battery_j < (min + hyst) * cap);
        low.then_some(AttitudeBackup::AxisToSun(Vector3::z()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::{model, state};

    #[test]
    fn switches_before_the_battery_runs_low_and_releases_with_hysteresis() {
        let m = model();
        let c = Battery::default();
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        // Panel (body +z) edge-on to the sun: the 8 W load drains 14 400 J in 1800 s.
        s.sun_hill = Vector3::x();
        s.battery_capacity_j = 360_000.0;
        s.battery_j = 0.3 * 360_000.0 + 10_000.0;
        assert!(c.predicted_min(&s, &m) < 0.3 * 360_000.0);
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

//! Constraint 12, temperature: the camera face stays below T_max.
//!
//! Temperature responds to attitude through a slow thermal node (relative
//! degree 3 in torque, time constant of hours), so it is enforced by
//! switching on prediction (implicit/backup approach): the face's
//! temperature is predicted over the horizon with the attitude held fixed
//! in Hill's frame and the sun turning; if it would exceed T_max, the
//! backup turns the camera away from the sun until the face has cooled
//! `hysteresis_k` below the limit.

use crate::attitude::sun_over_horizon;
use crate::constraint::AttitudeBackup;
use crate::constraint::{Barrier, Channel, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

/// Samples of the prediction over the horizon.
const PREDICTION_STEPS: usize = 60;

/// α of a monitoring row: always satisfied, never binding.
const MONITOR_ONLY: f64 = 1e9;

#[derive(Debug, Clone)]
pub struct Temperature {
    params: [Param; 3],
}

impl Default for Temperature {
    fn default() -> Self {
        Self {
            params: [
                Param::new(
                    "t_max_k",
                    "K",
                    330.0,
                    200.0,
                    500.0,
                    "highest camera-face temperature allowed",
                ),
                Param::new(
                    "horizon_s",
                    "s",
                    600.0,
                    10.0,
                    20_000.0,
                    "how far ahead the temperature is predicted",
                ),
                Param::new(
                    "hysteresis_k",
                    "K",
                    5.0,
                    0.0,
                    100.0,
                    "how far below t_max_k the face must cool before the camera may turn back",
                ),
            ],
        }
    }
}

impl Temperature {
    /// Highest temperature over the horizon with the attitude held in Hill's frame.
    pub fn predicted_max(&self, s: &RtaState, m: &Model) -> f64 {
        let tp = &m.thermal_power;
        let n_face = s.q_body_to_hill * Vector3::x();
        let (mut t, mut hot) = (s.temperature_k, s.temperature_k);
        for (dt, sun) in sun_over_horizon(s, m, self.params[1].value, PREDICTION_STEPS) {
            (t, _) = tp.step(t, 0.0, &n_face, &Vector3::z(), &sun, dt);
            hot = hot.max(t);
        }
        hot
    }
}

impl Barrier for Temperature {
    fn name(&self) -> &'static str {
        "temperature"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn channel(&self) -> Channel {
        Channel::Torque
    }
    fn help(&self) -> &'static str {
        "Keeps the camera face below t_max_k. The face heats in sunlight and cools by radiation; the filter predicts its \
         temperature horizon_s ahead and, if it would overheat, turns the camera away from the sun (switching backup) \
         until it has cooled hysteresis_k below the limit. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, _m: &Model, out: &mut Vec<Row>) {
        // Monitoring row only (no torque coefficients): φ = T_max − T.
        let phi = self.params[0].value - s.temperature_k;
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
        let (t_max, hyst) = (self.params[0].value, self.params[2].value);
        // Release only once cooled below the hysteresis band and clear over the horizon.
        let predicted_hot = self.predicted_max(s, m) > t_max;
        let hot = predicted_hot || (latched && s.temperature_k > t_max - hyst);
        hot.then_some(AttitudeBackup::AxisAwayFromSun(Vector3::x()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::{model, state};

    #[test]
    fn switches_before_the_face_overheats_and_releases_with_hysteresis() {
        let m = model();
        let c = Temperature::default();
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        // Camera face (body +x) straight at the sun: equilibrium ~372 K.
        s.sun_hill = Vector3::x();
        // 328 K now: heating at ~6 mK/s it passes 330 K within the 600 s horizon.
        s.temperature_k = 328.0;
        assert!(c.predicted_max(&s, &m) > 330.0);
        assert_eq!(
            c.switch(&s, &m, false),
            Some(AttitudeBackup::AxisAwayFromSun(Vector3::x()))
        );
        // Turned away and cooled to 327 K: still latched (hysteresis 5 K) ...
        s.sun_hill = -Vector3::x();
        s.temperature_k = 327.0;
        assert!(c.switch(&s, &m, true).is_some());
        // ... released at 324 K; never tripped when cool and shaded.
        s.temperature_k = 324.0;
        assert!(c.switch(&s, &m, true).is_none());
        assert!(c.switch(&s, &m, false).is_none());
    }
}

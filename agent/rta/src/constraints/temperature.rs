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
use crate::barrier::{
    monitor_row, AttitudeBackup, Channel, Constraint, Hardness, Kernel, Row, Spec,
};
use crate::param_set;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

/// Samples of the prediction over the horizon.
const PREDICTION_STEPS: usize = 60;

static SPEC: Spec = Spec {
    name: "temperature",
    hardness: Hardness::Soft,
    channel: Channel::Torque,
    help: "Keeps the camera face below t_max_k. The face heats in sunlight and cools by radiation; the filter predicts its \
         temperature horizon_s ahead and, if it would overheat, turns the camera away from the sun (switching backup) \
         until it has cooled hysteresis_k below the limit. Soft.",
};

param_set! {
    /// Parameters of [`Temperature`].
    pub struct TemperatureParams {
        t_max_k: "K" in [200.0, 500.0] => "highest camera-face temperature allowed",
        horizon_s: "s" in [10.0, 20_000.0] => "how far ahead the temperature is predicted",
        hysteresis_k: "K" in [0.0, 100.0] => "how far below t_max_k the face must cool before the camera may turn back",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Temperature;

impl Temperature {
    pub fn new() -> Constraint<Self> {
        Constraint::new(
            Self,
            TemperatureParams {
                t_max_k: 330.0,
                horizon_s: 600.0,
                hysteresis_k: 5.0,
            },
        )
    }

    /// Highest temperature over the horizon with the attitude held in Hill's frame.
    pub fn predicted_max(p: &TemperatureParams, s: &RtaState, m: &Model) -> f64 {
        let tp = &m.thermal_power;
        let n_face = s.q_body_to_hill * Vector3::x();
        let (mut t, mut hot) = (s.temperature_k, s.temperature_k);
        for (dt, sun) in sun_over_horizon(s, m, p.horizon_s, PREDICTION_STEPS) {
            (t, _) = tp.step(t, 0.0, &n_face, &Vector3::z(), &sun, dt);
            hot = hot.max(t);
        }
        hot
    }
}

impl Kernel for Temperature {
    type Params = TemperatureParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        p: &TemperatureParams,
        index: usize,
        s: &RtaState,
        _m: &Model,
        out: &mut Vec<Row>,
    ) {
        // Monitoring row only (no torque coefficients): φ = T_max − T.
        let phi = p.t_max_k - s.temperature_k;
        out.push(monitor_row(index, phi));
    }
    fn switch(
        &self,
        p: &TemperatureParams,
        s: &RtaState,
        m: &Model,
        latched: bool,
    ) -> Option<AttitudeBackup> {
        let (t_max, hyst) = (p.t_max_k, p.hysteresis_k);
        // Release only once cooled below the hysteresis band and clear over the horizon.
        let predicted_hot = Self::predicted_max(p, s, m) > t_max;
        let hot = predicted_hot || (latched && s.temperature_k > t_max - hyst);
        hot.then_some(AttitudeBackup::AxisAwayFromSun(Vector3::x()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::{model, state};
    use crate::barrier::Barrier;

    #[test]
    fn switches_before_the_face_overheats_and_releases_with_hysteresis() {
        let m = model();
        let c = Temperature::new();
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        // Camera face (body +x) straight at the sun: equilibrium ~372 K.
        s.sun_hill = Vector3::x();
        // 328 K now: heating at ~6 mK/s it passes 330 K within the 600 s horizon.
        s.temperature_k = 328.0;
        assert!(Temperature::predicted_max(&c.p, &s, &m) > 330.0);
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

//! Deputy thermal and power models (halo design; reference §6 asks for "a
//! face heats with sun exposure and cools radiatively" and "a solar panel
//! ∝ max(0, n̂_panel·ŝ)"). The dynamics server integrates them as truth;
//! the deputy's RTA uses the same functions as its prediction model.
//!
//! * Camera face (normal body +x, the boresight), one thermal node:
//!   C·dT/dt = α·A·S·max(0, n̂·ŝ) + Q_int − ε·σ·A·(T⁴ − T_space⁴).
//! * Battery: dE/dt = P_panel·max(0, n̂_panel·ŝ) − P_load, clamped to
//!   [0, capacity]; the panel normal is body +z.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Stefan–Boltzmann constant, W/(m²·K⁴) (CODATA 2018).
pub const SIGMA_SB: f64 = 5.670374419e-8;
/// Solar constant at 1 AU, W/m² (Kopp & Lean 2011).
pub const SOLAR_CONSTANT_WPM2: f64 = 1361.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalPower {
    /// Camera face: heat capacity J/K, area m², absorptivity, emissivity, internal heat W, initial temperature K.
    pub heat_capacity_jpk: f64,
    pub face_area_m2: f64,
    pub absorptivity: f64,
    pub emissivity: f64,
    pub internal_heat_w: f64,
    pub space_temperature_k: f64,
    pub initial_temperature_k: f64,
    /// Battery: capacity J, initial charge fraction, panel peak power W, load W.
    pub battery_capacity_j: f64,
    pub initial_charge: f64,
    pub panel_peak_w: f64,
    pub load_w: f64,
}

impl Default for ThermalPower {
    fn default() -> Self {
        Self {
            heat_capacity_jpk: 500.0,
            face_area_m2: 0.01,
            absorptivity: 0.6,
            emissivity: 0.8,
            internal_heat_w: 0.5,
            space_temperature_k: 3.0,
            initial_temperature_k: 290.0,
            battery_capacity_j: 360_000.0,
            initial_charge: 0.8,
            panel_peak_w: 20.0,
            load_w: 8.0,
        }
    }
}

impl ThermalPower {
    /// dT/dt, K/s, for camera-face normal `n_hill` and sun `sun_hill` (unit vectors).
    // Single-node radiative balance (Gilmore, Spacecraft Thermal Control Handbook, §2).
    pub fn temperature_rate(
        &self,
        t_k: f64,
        n_hill: &Vector3<f64>,
        sun_hill: &Vector3<f64>,
    ) -> f64 {
        let absorbed = self.absorptivity
            * self.face_area_m2
            * SOLAR_CONSTANT_WPM2
            * n_hill.dot(sun_hill).max(0.0);
        let emitted = self.emissivity
            * SIGMA_SB
            * self.face_area_m2
            * (t_k.powi(4) - self.space_temperature_k.powi(4));
        (absorbed + self.internal_heat_w - emitted) / self.heat_capacity_jpk
    }

    /// Temperature the face settles at under constant illumination `cos_sun` = n̂·ŝ.
    pub fn equilibrium_temperature(&self, cos_sun: f64) -> f64 {
        let q = self.absorptivity * self.face_area_m2 * SOLAR_CONSTANT_WPM2 * cos_sun.max(0.0)
            + self.internal_heat_w;
        (q / (self.emissivity * SIGMA_SB * self.face_area_m2) + self.space_temperature_k.powi(4))
            .powf(0.25)
    }

    /// dE/dt, W, for panel normal `panel_hill` and sun `sun_hill`.
    pub fn power_balance(&self, panel_hill: &Vector3<f64>, sun_hill: &Vector3<f64>) -> f64 {
        self.panel_peak_w * panel_hill.dot(sun_hill).max(0.0) - self.load_w
    }

    /// Advance (T, E) by `dt` with fixed geometry (RK4 on T, exact on E).
    pub fn step(
        &self,
        t_k: f64,
        e_j: f64,
        n_hill: &Vector3<f64>,
        panel_hill: &Vector3<f64>,
        sun_hill: &Vector3<f64>,
        dt: f64,
    ) -> (f64, f64) {
        let f = |t: f64| self.temperature_rate(t, n_hill, sun_hill);
        let k1 = f(t_k);
        let k2 = f(t_k + k1 * dt / 2.0);
        let k3 = f(t_k + k2 * dt / 2.0);
        let k4 = f(t_k + k3 * dt);
        let t = t_k + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * dt / 6.0;
        let e = (e_j + self.power_balance(panel_hill, sun_hill) * dt)
            .clamp(0.0, self.battery_capacity_j);
        (t, e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_settles_at_the_radiative_equilibrium() {
        let m = ThermalPower::default();
        let n = Vector3::x();
        let sun = Vector3::new(0.6, 0.8, 0.0);
        let mut t = 250.0;
        let mut e = 1e5;
        for _ in 0..200_000 {
            (t, e) = m.step(t, e, &n, &Vector3::z(), &sun, 1.0);
        }
        let eq = m.equilibrium_temperature(0.6);
        assert!((t - eq).abs() < 1e-3, "{t} vs {eq}");
        assert!(m.temperature_rate(eq, &n, &sun).abs() < 1e-9);
        // Sun-facing is hot, shaded is cold.
        assert!(m.equilibrium_temperature(1.0) > 360.0 && m.equilibrium_temperature(0.0) < 200.0);
        // Panel edge-on: the battery drains at the load; it never goes negative.
        assert_eq!(e, 0.0);
    }

    #[test]
    fn battery_charges_at_panel_minus_load() {
        let m = ThermalPower::default();
        let sun = Vector3::z();
        let (_, e) = m.step(290.0, 1000.0, &Vector3::x(), &Vector3::z(), &sun, 10.0);
        assert!((e - (1000.0 + (20.0 - 8.0) * 10.0)).abs() < 1e-9);
    }
}

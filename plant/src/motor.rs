//! Electric motor (eq 3): a static, data-driven model. A torque-speed envelope (constant torque
//! to the base speed, then constant power, fading to zero at the maximum speed) and an
//! efficiency map over torque and speed, for motoring and regenerating alike.
//!
//! # The efficiency map
//! The map is a table on an evenly spaced grid of |torque| (0 to peak) and |speed| (0 to max),
//! interpolated bilinearly (no search: a multiply and a floor per axis). Its data are generated
//! once, at construction, from a loss model of a 68 kW traction machine with its inverter,
//!
//! ```text
//!     P_loss = P_pk (0.003 + 0.057 (T/T_pk)^2 + 0.0114 (w/w_b) + 0.0011 (w/w_b)^2)
//! ```
//!
//! (constant, copper, iron and windage losses), then scaled so the map's peak equals
//! `motor_peak_efficiency` (Table 4: 95 %). This gives about 93 % at the corner point
//! (220 Nm, base speed), 95 % at mid torque and 3000-5000 rpm, and low efficiency at light load
//! and low speed, the usual shape of a measured map. The T = 0 row and w = 0 column hold the
//! values half a grid cell in, so the current stays continuous as torque goes to zero.

use std::f64::consts::PI;

const N_TORQUE: usize = 23;
const N_SPEED: usize = 33;

#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    pub peak_torque_nm: f64,
    pub peak_power_w: f64,
    pub base_speed_radps: f64,
    pub max_speed_radps: f64,
    /// Where the torque starts fading to zero at the maximum speed.
    fade_start_radps: f64,
    map: Box<[f64; N_TORQUE * N_SPEED]>,
    inv_dt: f64,
    inv_dw: f64,
}

impl Motor {
    pub fn new(peak_torque_nm: f64, peak_power_w: f64, max_speed_rpm: f64, peak_eff: f64) -> Self {
        let base = peak_power_w / peak_torque_nm;
        let max = max_speed_rpm * PI / 30.0;
        let dt = peak_torque_nm / (N_TORQUE - 1) as f64;
        let dw = max / (N_SPEED - 1) as f64;
        let raw = |t: f64, w: f64| {
            let (tn, wn) = (t / peak_torque_nm, w / base);
            let loss = peak_power_w * (0.003 + 0.057 * tn * tn + 0.0114 * wn + 0.0011 * wn * wn);
            let p = t * w;
            p / (p + loss)
        };
        let mut map = Box::new([0.0; N_TORQUE * N_SPEED]);
        let mut peak = 0.0f64;
        for i in 0..N_TORQUE {
            for j in 0..N_SPEED {
                let t = (i as f64).max(0.5) * dt;
                let w = (j as f64).max(0.5) * dw;
                let e = raw(t, w);
                map[i * N_SPEED + j] = e;
                peak = peak.max(e);
            }
        }
        for e in map.iter_mut() {
            *e = (*e * peak_eff / peak).clamp(0.05, 1.0);
        }
        Self {
            peak_torque_nm,
            peak_power_w,
            base_speed_radps: base,
            max_speed_radps: max,
            fade_start_radps: 0.98 * max,
            map,
            inv_dt: 1.0 / dt,
            inv_dw: 1.0 / dw,
        }
    }

    /// Largest torque magnitude at motor speed `w` (either sign, motoring or regenerating):
    /// T_pk up to the base speed, P_pk/|w| above it, fading linearly to zero over the last 2 %
    /// below the maximum speed.
    #[inline]
    pub fn max_torque(&self, w_radps: f64) -> f64 {
        let a = w_radps.abs();
        let t = if a <= self.base_speed_radps {
            self.peak_torque_nm
        } else {
            self.peak_power_w / a
        };
        if a <= self.fade_start_radps {
            t
        } else {
            t * ((self.max_speed_radps - a) / (self.max_speed_radps - self.fade_start_radps))
                .max(0.0)
        }
    }

    /// Efficiency at (torque, speed) from the map, bilinear, clamped to the map's edges.
    #[inline]
    pub fn efficiency(&self, torque_nm: f64, w_radps: f64) -> f64 {
        let x = (torque_nm.abs() * self.inv_dt).min((N_TORQUE - 1) as f64);
        let y = (w_radps.abs() * self.inv_dw).min((N_SPEED - 1) as f64);
        let i = (x as usize).min(N_TORQUE - 2);
        let j = (y as usize).min(N_SPEED - 2);
        let (fx, fy) = (x - i as f64, y - j as f64);
        let m = &self.map;
        let k = i * N_SPEED + j;
        let a = m[k] + (m[k + 1] - m[k]) * fy;
        let b = m[k + N_SPEED] + (m[k + N_SPEED + 1] - m[k + N_SPEED]) * fy;
        a + (b - a) * fx
    }
}

/// eq 3: I_b u_b = T_e omega / eta^k, k = 1 when motoring (T_e omega >= 0), k = -1 when
/// regenerating: the electrical power the motor draws from the battery (negative = charging).
///
/// `T_e` is the reference torque (the motor is static: T_e = T_e-ref) and omega the motor speed.
/// The battery current then follows from this power and the battery's terminal voltage (eq 7,
/// [`crate::battery::Battery::step`]); eq 3 as printed divides by u_b, which itself depends on
/// I_b through eq 7, so the two are solved together there.
#[inline]
pub fn electrical_power(torque_nm: f64, w_radps: f64, efficiency: f64) -> f64 {
    let p = torque_nm * w_radps;
    if p >= 0.0 {
        p / efficiency
    } else {
        p * efficiency
    }
}

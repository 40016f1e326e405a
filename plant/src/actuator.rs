//! Accelerator and brake pedal actuators (first order) and the switching logic of section II.

/// A first-order lag, discretised exactly for a fixed step: x += (u - x)(1 - exp(-h/tau)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrder {
    alpha: f64,
}

impl FirstOrder {
    pub fn new(time_constant_s: f64, step_s: f64) -> Self {
        Self {
            alpha: -(-step_s / time_constant_s).exp_m1(),
        }
    }

    #[inline]
    pub fn advance(&self, state: f64, target: f64) -> f64 {
        state + (target - state) * self.alpha
    }
}

/// Switching logic: u >= 0 drives the accelerator, u < 0 the brake (u in percent of full pedal).
/// Returns the targets (accelerator, brake) as fractions in [0, 1]; the other pedal is released.
#[inline]
pub fn switching(u_pct: f64) -> (f64, f64) {
    if u_pct >= 0.0 {
        (u_pct / 100.0, 0.0)
    } else {
        (0.0, -u_pct / 100.0)
    }
}

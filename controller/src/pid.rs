//! Discrete velocity-form PID (eq 8, eq 9).

use crate::{clamp_command, ControllerError, ControllerInput, ControllerOutput};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl PidGains {
    pub fn validate(&self, prefix: &str) -> Result<(), ControllerError> {
        for (name, v) in [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControllerError::Param {
                    field: format!("{prefix}{name}"),
                    value: v.to_string(),
                    expected: "a finite gain >= 0",
                });
            }
        }
        Ok(())
    }
}

/// The PID of eq 9 with fixed gains; also the inner law of GA-PID and NN-PID.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    ts_s: f64,
    e1: f64,
    e2: f64,
}

impl Pid {
    pub fn new(gains: PidGains, ts_s: f64) -> Result<Self, ControllerError> {
        gains.validate("")?;
        Ok(Self {
            gains,
            ts_s,
            e1: 0.0,
            e2: 0.0,
        })
    }

    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let e = input.v_ref_mps - input.v_mps;
        let du = pid_increment(self.gains, self.ts_s, e, self.e1, self.e2);
        self.e2 = self.e1;
        self.e1 = e;
        ControllerOutput {
            u_pct: clamp_command(input.u_prev_pct + du),
            kp: self.gains.kp,
            ki: self.gains.ki,
            kd: self.gains.kd,
        }
    }
}

/// eq 9: Delta u(k) = alpha e(k) + beta e(k-1) + gamma e(k-2), trapezoidal integral, backward
/// difference derivative.
pub fn pid_increment(g: PidGains, ts_s: f64, e: f64, e1: f64, e2: f64) -> f64 {
    let alpha = g.kp + g.kd / ts_s + g.ki * ts_s / 2.0;
    let beta = g.ki * ts_s / 2.0 - 2.0 * g.kd / ts_s - g.kp;
    let gamma = g.kd / ts_s;
    alpha * e + beta * e1 + gamma * e2
}

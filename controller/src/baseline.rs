//! The baseline: a fixed PI tuned by the SIMC rule (Skogestad 2003, "Simple analytic rules for
//! model reduction and PID controller tuning", J. Process Control 13) from a first-order plus
//! dead-time (FOPDT) model of the plant, identified from an open-loop step of the pedal.
//!
//! Identification (Smith's two-point method): from the response y(t) to a command step of size
//! du applied at t_step, with y0 the value before and y_inf the settled value,
//! gain k = (y_inf - y0) / du, t28 and t63 the times at which y covers 28.3 % and 63.2 % of its
//! change, tau = 1.5 (t63 - t28), theta = t63 - tau (both measured from t_step).
//!
//! SIMC for a FOPDT model k e^{-theta s} / (tau s + 1), closed-loop time constant tau_c
//! (default tau_c = theta, Skogestad's "tight control" choice):
//! Kc = tau / (k (tau_c + theta)), tau_I = min(tau, 4 (tau_c + theta)), no derivative action.
//! In the parallel form of eq 8: Kp = Kc, Ki = Kc / tau_I, Kd = 0.

use crate::{ControllerError, PidGains};
use serde::{Deserialize, Serialize};

/// A first-order plus dead-time model: k e^{-theta s} / (tau s + 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fopdt {
    /// Static gain, output units per command percent (m/s per %).
    pub gain: f64,
    pub tau_s: f64,
    pub theta_s: f64,
}

impl Fopdt {
    pub fn validate(&self, prefix: &str) -> Result<(), ControllerError> {
        let bad = |field: &str, v: f64, expected| {
            Err(ControllerError::Param {
                field: format!("{prefix}{field}"),
                value: v.to_string(),
                expected,
            })
        };
        if !(self.gain.is_finite() && self.gain > 0.0) {
            return bad("gain", self.gain, "a finite process gain > 0");
        }
        if !(self.tau_s.is_finite() && self.tau_s > 0.0) {
            return bad("tau_s", self.tau_s, "a finite time constant > 0");
        }
        if !(self.theta_s.is_finite() && self.theta_s >= 0.0) {
            return bad("theta_s", self.theta_s, "a finite dead time >= 0");
        }
        Ok(())
    }
}

/// SIMC PI gains for `model` with closed-loop time constant `tau_c_s` (None = theta).
pub fn simc_pi(model: &Fopdt, tau_c_s: Option<f64>) -> PidGains {
    let tau_c = tau_c_s.unwrap_or(model.theta_s);
    let kc = model.tau_s / (model.gain * (tau_c + model.theta_s));
    let tau_i = model.tau_s.min(4.0 * (tau_c + model.theta_s));
    PidGains {
        kp: kc,
        ki: kc / tau_i,
        kd: 0.0,
    }
}

/// Smith's two-point FOPDT fit of a step response `samples` = (t, y) to a command step `du`
/// applied at `t_step_s`. y0 = the last sample before the step, y_inf = the last sample.
/// None if the response never covers 63.2 % of its change or the change is zero.
pub fn fit_two_point(samples: &[(f64, f64)], t_step_s: f64, du: f64) -> Option<Fopdt> {
    let y0 = samples
        .iter()
        .rev()
        .find(|(t, _)| *t < t_step_s)
        .or(samples.first())?
        .1;
    let y_inf = samples.last()?.1;
    let dy = y_inf - y0;
    if dy == 0.0 || du == 0.0 {
        return None;
    }
    let after: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(t, _)| *t >= t_step_s)
        .map(|&(t, y)| (t - t_step_s, (y - y0) / dy))
        .collect();
    let crossing = |level: f64| {
        after.windows(2).find_map(|w| {
            let ((ta, ya), (tb, yb)) = (w[0], w[1]);
            (ya < level && yb >= level).then(|| ta + (level - ya) / (yb - ya) * (tb - ta))
        })
    };
    let t28 = crossing(1.0 - (-1.0f64 / 3.0).exp())?;
    let t63 = crossing(1.0 - (-1.0f64).exp())?;
    let tau_s = 1.5 * (t63 - t28);
    Some(Fopdt {
        gain: dy / du,
        tau_s,
        theta_s: (t63 - tau_s).max(0.0),
    })
}

/// `[controllers.NAME] kind = "baseline"`: the model is inline (`fit = { gain, tau_s, theta_s }`)
/// or read from a file written by `supervisor identify` (`model = "gains/fopdt.json"`, relative
/// to the scenario; inlined into `fit` at load).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<Fopdt>,
    /// SIMC closed-loop time constant; default theta.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_c_s: Option<f64>,
}

impl BaselineSpec {
    /// The PI gains of the rule, or an error naming the field.
    pub fn gains(&self) -> Result<PidGains, ControllerError> {
        let fit = self.fit.ok_or_else(|| ControllerError::Param {
            field: "fit".into(),
            value: "(missing)".into(),
            expected: "`model = \"gains/fopdt.json\"` (a plant fit written by `identify`) or an inline `fit`",
        })?;
        fit.validate("fit.")?;
        if let Some(tc) = self.tau_c_s {
            if !(tc.is_finite() && tc > 0.0) {
                return Err(ControllerError::Param {
                    field: "tau_c_s".into(),
                    value: tc.to_string(),
                    expected: "a closed-loop time constant > 0 s",
                });
            }
        }
        Ok(simc_pi(&fit, self.tau_c_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact FOPDT step response, sampled.
    fn fopdt_response(m: Fopdt, du: f64, t_step: f64, t_end: f64, dt: f64) -> Vec<(f64, f64)> {
        (0..=((t_end / dt) as usize))
            .map(|k| {
                let t = k as f64 * dt;
                let s = t - t_step - m.theta_s;
                let y = if s > 0.0 {
                    2.0 + m.gain * du * (1.0 - (-s / m.tau_s).exp())
                } else {
                    2.0
                };
                (t, y)
            })
            .collect()
    }

    #[test]
    fn two_point_fit_recovers_a_fopdt_model() {
        let m = Fopdt {
            gain: 0.4,
            tau_s: 12.0,
            theta_s: 0.8,
        };
        let y = fopdt_response(m, 5.0, 3.0, 3.0 + 20.0 * m.tau_s, 0.001);
        let f = fit_two_point(&y, 3.0, 5.0).unwrap();
        assert!((f.gain - 0.4).abs() < 1e-6, "{f:?}");
        assert!((f.tau_s - 12.0).abs() < 1e-2, "{f:?}");
        assert!((f.theta_s - 0.8).abs() < 1e-2, "{f:?}");
    }

    #[test]
    fn simc_matches_the_hand_calculation() {
        // k = 0.5, tau = 20, theta = 1, tau_c = theta = 1: Kc = 20 / (0.5 * 2) = 20,
        // tau_I = min(20, 8) = 8, Ki = 2.5.
        let g = simc_pi(
            &Fopdt {
                gain: 0.5,
                tau_s: 20.0,
                theta_s: 1.0,
            },
            None,
        );
        assert!((g.kp - 20.0).abs() < 1e-12 && (g.ki - 2.5).abs() < 1e-12 && g.kd == 0.0);
        // A slow loop (tau_c = 10): tau_I = min(20, 44) = 20, Kc = 20 / (0.5 * 11).
        let g = simc_pi(
            &Fopdt {
                gain: 0.5,
                tau_s: 20.0,
                theta_s: 1.0,
            },
            Some(10.0),
        );
        assert!((g.kp - 40.0 / 11.0).abs() < 1e-12 && (g.ki - g.kp / 20.0).abs() < 1e-12);
    }

    #[test]
    fn missing_or_bad_model_is_named() {
        let e = BaselineSpec {
            model: None,
            fit: None,
            tau_c_s: None,
        }
        .gains()
        .unwrap_err()
        .to_string();
        assert!(e.contains("`fit`"), "{e}");
        let e = BaselineSpec {
            model: None,
            fit: Some(Fopdt {
                gain: -1.0,
                tau_s: 1.0,
                theta_s: 0.0,
            }),
            tau_c_s: None,
        }
        .gains()
        .unwrap_err()
        .to_string();
        assert!(e.contains("fit.gain") && e.contains("-1"), "{e}");
    }
}

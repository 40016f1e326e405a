//! Speed controllers of the paper's section III as pure cores.
//!
//! Every controller is velocity-form: it computes an increment and adds it to the command that
//! was *actually applied* over the previous sample ([`ControllerInput::u_prev_pct`]). A standby
//! controller fed the same inputs therefore takes over without a bump, and saturation never
//! winds up an integrator.

#[cfg(feature = "ecu")]
pub mod ecu;
pub mod metrics;
pub mod pid;

pub use pid::{Pid, PidGains};

use serde::{Deserialize, Serialize};

/// Everything a controller may read at sample k.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerInput {
    pub step: u64,
    pub t_s: f64,
    pub v_ref_mps: f64,
    pub v_mps: f64,
    /// Disturbance signals; only the gain-table GA-PID reads them.
    pub wind_mps: f64,
    pub slope_rad: f64,
    /// Command the plant actually applied over [t_{k-1}, t_k) (whoever sent it).
    pub u_prev_pct: f64,
}

/// A controller's answer at sample k.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerOutput {
    /// Command in percent of full pedal, in [-100, 100]: >= 0 accelerator, < 0 brake.
    pub u_pct: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("controller parameter `{field}` = {value}: expected {expected}")]
    Param {
        field: String,
        value: String,
        expected: &'static str,
    },
}

/// A controller as configured in a scenario (`[controllers.NAME]`), tagged by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// Fixed-gain discrete PID (eq 9).
    Pid(PidGains),
}

impl ControllerSpec {
    /// Kinds `run --controller KIND` accepts.
    pub const KINDS: &'static [&'static str] = &["pid"];

    /// The controller of `kind` with its documented defaults.
    pub fn default_of_kind(kind: &str) -> Option<Self> {
        match kind {
            "pid" => Some(ControllerSpec::Pid(PidGains {
                kp: 20.0,
                ki: 2.0,
                kd: 0.0,
            })),
            _ => None,
        }
    }

    /// Makes file paths in the spec absolute, relative to the scenario's directory.
    pub fn resolve_paths(&mut self, _base: &std::path::Path) {}
}

/// A runnable controller (static dispatch: the GA clones thousands of them).
#[derive(Debug, Clone)]
pub enum Controller {
    Pid(Pid),
}

impl Controller {
    /// Builds the controller of `spec` for sample time `ts_s`.
    pub fn new(spec: &ControllerSpec, ts_s: f64) -> Result<Self, ControllerError> {
        Ok(match spec {
            ControllerSpec::Pid(g) => Controller::Pid(Pid::new(*g, ts_s)?),
        })
    }

    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        match self {
            Controller::Pid(c) => c.step(input),
        }
    }
}

/// Clamps a command to the pedal range; NaN maps to 0 (coast), never through.
pub fn clamp_command(u_pct: f64) -> f64 {
    if u_pct.is_nan() {
        0.0
    } else {
        u_pct.clamp(-100.0, 100.0)
    }
}

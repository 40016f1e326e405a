//! The environment: reference speed, wind and slope as pure functions of time.

use crate::profile::ReferenceSpec;
use crate::{DisturbanceError, ReferenceProfile, Signal, SignalSpec};
use serde::{Deserialize, Serialize};

/// What the environment holds at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnvironmentSample {
    pub v_ref_mps: f64,
    /// Positive = head wind.
    pub wind_mps: f64,
    /// Positive = uphill.
    pub slope_rad: f64,
}

/// Reference profile plus disturbances. `sample` is the model's `step`: it depends only on time,
/// which is why the disturbance ECU may publish ahead of the plant.
#[derive(Debug, Clone)]
pub struct Environment {
    pub reference: ReferenceProfile,
    pub wind_mps: Signal,
    pub slope_rad: Signal,
}

impl Environment {
    pub fn sample(&self, t_s: f64) -> EnvironmentSample {
        EnvironmentSample {
            v_ref_mps: self.reference.v_ref_mps(t_s),
            wind_mps: self.wind_mps.at(t_s),
            slope_rad: self.slope_rad.at(t_s),
        }
    }
}

/// The serialisable description of an environment: what a scenario says and what the
/// disturbance ECU is started with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    pub reference: ReferenceSpec,
    /// Wind terms in m/s, summed (positive = head wind).
    #[serde(default)]
    pub wind_mps: Vec<SignalSpec>,
    /// Slope terms in degrees, summed (positive = uphill).
    #[serde(default)]
    pub slope_deg: Vec<SignalSpec>,
    /// Gusts are drawn up to this time.
    pub horizon_s: f64,
}

/// Largest |wind| accepted: beyond a severe storm is a unit mistake.
pub const MAX_WIND_MPS: f64 = 40.0;
/// Largest |slope| accepted; the steepest public roads are about 20 degrees.
pub const MAX_SLOPE_DEG: f64 = 30.0;

impl EnvironmentSpec {
    pub fn build(&self) -> Result<Environment, DisturbanceError> {
        let wind_mps = Signal::new(&self.wind_mps, "wind_mps", self.horizon_s, 1.0)?;
        let slope_rad = Signal::new(
            &self.slope_deg,
            "slope_deg",
            self.horizon_s,
            std::f64::consts::PI / 180.0,
        )?;
        if wind_mps.bound() > MAX_WIND_MPS {
            return Err(DisturbanceError::Value {
                field: "wind_mps".into(),
                value: format!("{} (largest possible |sum|)", wind_mps.bound()),
                expected: "|wind| <= 40 m/s",
            });
        }
        if slope_rad.bound().to_degrees() > MAX_SLOPE_DEG {
            return Err(DisturbanceError::Value {
                field: "slope_deg".into(),
                value: format!(
                    "{} (largest possible |sum|)",
                    slope_rad.bound().to_degrees()
                ),
                expected: "|slope| <= 30 degrees",
            });
        }
        Ok(Environment {
            reference: self.reference.build()?,
            wind_mps,
            slope_rad,
        })
    }
}

//! Vehicle parameters: Table 4 of the paper (Renault Zoe) as defaults, every one overridable from
//! a scenario's `[vehicle]` table.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Total mass M (Table 4).
    pub mass_kg: f64,
    /// Aerodynamic drag coefficient C_d.
    pub drag_coefficient: f64,
    /// Frontal area A.
    pub frontal_area_m2: f64,
    /// Rolling resistance coefficient C_r.
    pub rolling_resistance: f64,
    /// Air density rho.
    pub air_density_kgpm3: f64,
    /// Gravity g.
    pub gravity_mps2: f64,
    /// Gearbox ratio k_g.
    pub gear_ratio: f64,
    /// Wheel radius R_w.
    pub wheel_radius_m: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 1468.0,
            drag_coefficient: 0.29,
            frontal_area_m2: 2.22,
            rolling_resistance: 0.007,
            air_density_kgpm3: 1.225,
            gravity_mps2: 9.81,
            gear_ratio: 3.4,
            wheel_radius_m: 0.329,
        }
    }
}

impl VehicleParams {
    /// Checks every parameter is physical; the error names the field and the value.
    pub fn validate(&self) -> Result<(), crate::PlantError> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("drag_coefficient", self.drag_coefficient),
            ("frontal_area_m2", self.frontal_area_m2),
            ("air_density_kgpm3", self.air_density_kgpm3),
            ("gravity_mps2", self.gravity_mps2),
            ("gear_ratio", self.gear_ratio),
            ("wheel_radius_m", self.wheel_radius_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(crate::PlantError::Param {
                    field,
                    value,
                    expected: "a finite number > 0",
                });
            }
        }
        if !(self.rolling_resistance.is_finite() && (0.0..1.0).contains(&self.rolling_resistance)) {
            return Err(crate::PlantError::Param {
                field: "rolling_resistance",
                value: self.rolling_resistance,
                expected: "a number in [0, 1)",
            });
        }
        Ok(())
    }
}

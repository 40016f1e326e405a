//! PLACEHOLDER point-mass model so the workspace runs end to end; the full model of section II
//! replaces it (plant issue).

use crate::VehicleParams;

/// What drives the plant over one interval (zero-order hold).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantInput {
    /// Command in percent of full pedal: >= 0 accelerator, < 0 brake. Range [-100, 100].
    pub u_pct: f64,
    /// Wind speed, positive = head wind.
    pub wind_mps: f64,
    /// Road slope, positive = uphill.
    pub slope_rad: f64,
}

/// Initial state of a run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialState {
    pub v_mps: f64,
    pub soc: f64,
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            v_mps: 0.0,
            soc: 0.9,
        }
    }
}

/// Everything the plant reports at a sample instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleOutput {
    pub t_s: f64,
    pub v_mps: f64,
    pub a_mps2: f64,
    pub wheel_speed_radps: f64,
    pub x_m: f64,
    pub soc: f64,
    pub battery_current_a: f64,
    pub battery_voltage_v: f64,
    pub motor_torque_nm: f64,
    pub brake_torque_nm: f64,
    pub throttle_pct: f64,
    pub brake_pct: f64,
    /// Net energy drawn from the battery since the start, integral of u_b * I_b (regen subtracts).
    pub battery_energy_j: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("vehicle parameter `{field}` = {value}: expected {expected}")]
    Param {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("plant input `{field}` = {value}: expected {expected}")]
    Input {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    substep_s: f64,
    out: VehicleOutput,
}

impl Vehicle {
    pub fn new(
        params: VehicleParams,
        initial: InitialState,
        substep_s: f64,
    ) -> Result<Self, PlantError> {
        params.validate()?;
        Ok(Self {
            params,
            substep_s,
            out: VehicleOutput {
                v_mps: initial.v_mps,
                soc: initial.soc,
                ..Default::default()
            },
        })
    }

    pub fn output(&self) -> VehicleOutput {
        self.out
    }

    pub fn step(&mut self, input: &PlantInput, dt_s: f64) -> Result<VehicleOutput, PlantError> {
        if !(input.u_pct.is_finite() && (-100.0..=100.0).contains(&input.u_pct)) {
            return Err(PlantError::Input {
                field: "u_pct",
                value: input.u_pct,
                expected: "a number in [-100, 100]",
            });
        }
        let p = &self.params;
        let n = (dt_s / self.substep_s).round().max(1.0) as usize;
        let h = dt_s / n as f64;
        for _ in 0..n {
            let v = self.out.v_mps;
            let traction = input.u_pct.max(0.0) / 100.0 * 220.0 * p.gear_ratio / p.wheel_radius_m;
            let brake = (-input.u_pct).max(0.0) / 100.0 * 12000.0 * (v > 0.0) as u8 as f64;
            let v_air = v + input.wind_mps;
            let drag = 0.5
                * p.air_density_kgpm3
                * p.drag_coefficient
                * p.frontal_area_m2
                * v_air
                * v_air.abs();
            let roll = if v > 0.0 {
                p.mass_kg * p.gravity_mps2 * p.rolling_resistance * input.slope_rad.cos()
            } else {
                0.0
            };
            let grade = p.mass_kg * p.gravity_mps2 * input.slope_rad.sin();
            let a = (traction - brake - drag - roll - grade) / p.mass_kg;
            self.out.v_mps = (v + a * h).max(0.0);
            self.out.a_mps2 = a;
            self.out.x_m += self.out.v_mps * h;
            self.out.t_s += h;
        }
        self.out.throttle_pct = input.u_pct.max(0.0);
        self.out.brake_pct = (-input.u_pct).max(0.0);
        self.out.wheel_speed_radps = self.out.v_mps / p.wheel_radius_m;
        Ok(self.out)
    }
}

//! Longitudinal vehicle model of the paper's section II (eq 1 to eq 7), Table 4 defaults.
//!
//! A pure core: [`Vehicle`] is a plain struct with a [`Vehicle::step`] method and no I/O.

#[cfg(feature = "ecu")]
pub mod ecu;
pub mod params;
pub mod vehicle;

pub use params::VehicleParams;
pub use vehicle::{InitialState, PlantError, PlantInput, Vehicle, VehicleOutput};

/// What the plant ECU (or an in-process run) is built from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    pub vehicle: VehicleParams,
    pub initial: InitialState,
    /// Integration substep inside each sample.
    pub substep_s: f64,
}

impl PlantConfig {
    pub fn build(&self) -> Result<Vehicle, PlantError> {
        Vehicle::new(self.vehicle.clone(), self.initial, self.substep_s)
    }
}

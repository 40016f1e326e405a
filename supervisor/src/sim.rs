//! The closed loop in one process: the same cores the ECUs run, in the same order, so a
//! lockstep multi-process run must produce the same samples bit for bit.
//!
//! Step k, t_k = k * Ts: the plant reports y(k); the environment gives r(k), d(k); every
//! controller (active and standby) computes its command from y(k), r(k), d(k) and the command
//! applied over the previous sample; the active one's u(k) is applied with d(k) over
//! [t_k, t_k+1) (zero-order hold).

use crate::scenario::Scenario;
use controller::{Controller, ControllerInput, ControllerOutput};
use disturbance::EnvironmentSample;
use plant::{PlantInput, VehicleOutput};

/// One row of a run: everything recorded at sample k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub step: u64,
    pub t_s: f64,
    pub env: EnvironmentSample,
    pub y: VehicleOutput,
    pub cmd: ControllerOutput,
    /// Index of the controller whose command was applied.
    pub controller: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("building the plant: {0}")]
    Plant(#[from] plant::PlantError),
    #[error("building the environment: {0}")]
    Environment(#[from] disturbance::DisturbanceError),
    #[error("building controller `{name}`: {source}")]
    Controller {
        name: String,
        source: controller::ControllerError,
    },
    #[error("plant rejected the command at step {step}: {source}")]
    Step {
        step: u64,
        source: plant::PlantError,
    },
}

/// Builds every controller instance of the scenario.
pub fn build_controllers(sc: &Scenario) -> Result<Vec<Controller>, SimError> {
    sc.controllers
        .iter()
        .map(|c| {
            Controller::new(&c.spec, sc.ts_s).map_err(|source| SimError::Controller {
                name: c.name.clone(),
                source,
            })
        })
        .collect()
}

/// Runs the scenario in process, calling `sink` with every sample in order.
pub fn run(sc: &Scenario, mut sink: impl FnMut(&Sample)) -> Result<(), SimError> {
    let env = sc.environment.build()?;
    let mut vehicle = sc.plant.build()?;
    let mut controllers = build_controllers(sc)?;
    let mut outputs = vec![ControllerOutput::default(); controllers.len()];
    let mut u_prev_pct = 0.0;
    for step in 0..sc.steps {
        let t_s = step as f64 * sc.ts_s;
        let d = env.sample(t_s);
        let y = vehicle.output();
        let input = ControllerInput {
            step,
            t_s,
            v_ref_mps: d.v_ref_mps,
            v_mps: y.v_mps,
            wind_mps: d.wind_mps,
            slope_rad: d.slope_rad,
            u_prev_pct,
        };
        for (c, out) in controllers.iter_mut().zip(outputs.iter_mut()) {
            *out = c.step(&input);
        }
        let active = sc.active_at(step);
        let cmd = outputs[active];
        sink(&Sample {
            step,
            t_s,
            env: d,
            y,
            cmd,
            controller: active,
        });
        vehicle
            .step(
                &PlantInput {
                    u_pct: cmd.u_pct,
                    wind_mps: d.wind_mps,
                    slope_rad: d.slope_rad,
                },
                sc.ts_s,
            )
            .map_err(|source| SimError::Step { step, source })?;
        u_prev_pct = cmd.u_pct;
    }
    Ok(())
}

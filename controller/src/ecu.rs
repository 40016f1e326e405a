//! The controller ECU: moves signals between the bus and [`Controller::step`], nothing else.
//! Active and standby instances run the same loop; the plant decides whose command it applies.

use crate::{Controller, ControllerError, ControllerInput, ControllerSpec};
use bus::lockstep::ControllerLink;
use bus::process::EcuEnv;
use bus::{BusError, Command, Ipc};
use serde::{Deserialize, Serialize};

/// One controller instance's part of a resolved scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerEcuConfig {
    pub ts_s: f64,
    pub steps: u64,
    /// Instance index (scenario order) and name.
    pub index: u32,
    pub name: String,
    pub spec: ControllerSpec,
}

#[derive(Debug, thiserror::Error)]
pub enum EcuError {
    #[error("{0}")]
    Bus(#[source] BusError),
    #[error("building controller: {0}")]
    Build(ControllerError),
    #[error("config: {0}")]
    Config(String),
}

impl From<BusError> for EcuError {
    fn from(e: BusError) -> Self {
        EcuError::Bus(e)
    }
}

/// Runs one controller instance in lockstep until the supervisor's STOP.
pub fn run(env: &EcuEnv, cfg: &ControllerEcuConfig) -> Result<(), EcuError> {
    let mut controller = Controller::new(&cfg.spec, cfg.ts_s).map_err(EcuError::Build)?;
    let mut link = ControllerLink::<Ipc>::open(&env.run, cfg.index, env.wait)?;
    link.ecu.ready(env.connect_timeout)?;
    let mut own_last = 0.0;
    while let Some(input) = link.next_step()? {
        let step = input.plant.step;
        // Velocity form: add to our own last output if ours was applied, else to what the plant
        // had in effect (a standby tracks the loop and takes over without a bump).
        let applied_ours = step > 0 && input.plant.applied_controller == cfg.index;
        let out = controller.step(&ControllerInput {
            step,
            t_s: step as f64 * cfg.ts_s,
            v_ref_mps: input.reference.v_ref_mps,
            v_mps: input.plant.v_meas_mps,
            wind_mps: input.disturbance.wind_mps,
            slope_rad: input.disturbance.slope_rad,
            u_prev_pct: if applied_ours {
                own_last
            } else {
                input.plant.u_applied_pct
            },
        });
        own_last = out.u_pct;
        let cmd = Command {
            u_pct: out.u_pct,
            kp: out.kp,
            ki: out.ki,
            kd: out.kd,
            ..Default::default()
        };
        link.send(&input, cmd)?;
    }
    link.ecu.linger()?;
    Ok(())
}

/// `controller-ecu` / `supervisor ecu controller`: reads the process contract and runs.
pub fn main(args: impl IntoIterator<Item = String>) -> std::process::ExitCode {
    bus::process::ecu_main("controller", args, |env| {
        let text = env.config_text().map_err(EcuError::Config)?;
        let cfg: ControllerEcuConfig = serde_json::from_str(&text)
            .map_err(|e| EcuError::Config(format!("{}: {e}", env.config.display())))?;
        run(env, &cfg)
    })
}

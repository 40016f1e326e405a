//! The disturbance ECU: publishes r(k) and d(k) from [`Environment::sample`], ahead of the plant
//! (bounded by `bus::lockstep::AHEAD`), nothing else.

use crate::{DisturbanceError, Environment, EnvironmentSpec};
use bus::lockstep::DisturbanceLink;
use bus::process::EcuEnv;
use bus::realtime::RtTiming;
use bus::rt_link::RtDisturbanceLink;
use bus::{BusError, Disturbance, Ipc, Reference};
use serde::{Deserialize, Serialize};

/// The disturbance ECU's part of a resolved scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceEcuConfig {
    pub ts_s: f64,
    pub steps: u64,
    pub environment: EnvironmentSpec,
    pub controllers: usize,
    /// Realtime periods; `None` runs in lockstep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RtTiming>,
}

#[derive(Debug, thiserror::Error)]
pub enum EcuError {
    #[error("{0}")]
    Bus(#[source] BusError),
    #[error("building the environment: {0}")]
    Build(DisturbanceError),
    #[error("config: {0}")]
    Config(String),
}

impl From<BusError> for EcuError {
    fn from(e: BusError) -> Self {
        EcuError::Bus(e)
    }
}

fn publish(
    link: &mut DisturbanceLink<Ipc>,
    env: &Environment,
    step: u64,
    ts_s: f64,
) -> Result<(), BusError> {
    let t_s = step as f64 * ts_s;
    let s = env.sample(t_s);
    link.publish(
        Reference {
            step,
            t_s,
            v_ref_mps: s.v_ref_mps,
            ..Default::default()
        },
        Disturbance {
            step,
            t_s,
            wind_mps: s.wind_mps,
            slope_rad: s.slope_rad,
            ..Default::default()
        },
    )
}

/// Runs the disturbance ECU in lockstep until the supervisor's STOP.
pub fn run(env: &EcuEnv, cfg: &DisturbanceEcuConfig) -> Result<(), EcuError> {
    let environment = cfg.environment.build().map_err(EcuError::Build)?;
    let mut link = DisturbanceLink::<Ipc>::open(&env.run, cfg.controllers, env.wait)?;
    link.ecu.ready(env.connect_timeout)?;
    let mut next = 0;
    while let Some(window) = link.window(next, cfg.steps)? {
        for step in window.clone() {
            publish(&mut link, &environment, step, cfg.ts_s)?;
        }
        next = window.end;
        link.wake()?;
    }
    link.ecu.linger()?;
    Ok(())
}

/// Runs the disturbance ECU on wall-clock time (see `bus::rt_link`) until the supervisor's STOP.
pub fn run_realtime(
    env: &EcuEnv,
    cfg: &DisturbanceEcuConfig,
    t: &RtTiming,
) -> Result<(), EcuError> {
    let environment = cfg.environment.build().map_err(EcuError::Build)?;
    let mut link = RtDisturbanceLink::<Ipc>::open(&env.run, env.wait)?;
    link.ecu.ready(env.connect_timeout)?;
    let stats = link.run(t, cfg.steps, |t_s| {
        let s = environment.sample(t_s);
        (
            Reference {
                t_s,
                v_ref_mps: s.v_ref_mps,
                ..Default::default()
            },
            Disturbance {
                t_s,
                wind_mps: s.wind_mps,
                slope_rad: s.slope_rad,
                ..Default::default()
            },
        )
    })?;
    env.finish_realtime(&mut link.ecu, &stats)?;
    Ok(())
}

/// `disturbance-ecu` / `supervisor ecu disturbance`: reads the process contract and runs.
pub fn main(args: impl IntoIterator<Item = String>) -> std::process::ExitCode {
    bus::process::ecu_main("disturbance", args, |env| {
        let cfg: DisturbanceEcuConfig = env.config().map_err(EcuError::Config)?;
        match &cfg.realtime {
            Some(t) => run_realtime(env, &cfg, t),
            None => run(env, &cfg),
        }
    })
}

//! The process contract of an ECU, the same for the built-in shells and any external executable
//! a scenario names (`command = [...]`):
//!
//! | variable                 | meaning                                                   |
//! |--------------------------|-----------------------------------------------------------|
//! | `COSIM_RUN_ID`           | run id: every service is `cosim/<run-id>/<signal>`        |
//! | `COSIM_ROLE`             | `plant`, `disturbance` or `controller`                    |
//! | `COSIM_CONTROLLER_INDEX` | index of this controller instance (controllers only)      |
//! | `COSIM_CONFIG`           | JSON file with this ECU's part of the resolved scenario   |
//! | `COSIM_WAIT`             | wait strategy, `block` or `spin:<us>` (a hint)             |
//! | `COSIM_CONNECT_TIMEOUT_MS` | how long to wait for `START` after `READY`              |
//! | `COSIM_SCHED`            | realtime runs: `fifo:<priority>` or `other` (`bus::rt_sched`) |
//! | `COSIM_CPUS`             | realtime runs, optional: CPUs to run on, e.g. `0,1`       |
//!
//! `--run-id ID` and `--config FILE` on the command line override the variables. The supervisor
//! starts every ECU with PR_SET_PDEATHSIG = SIGTERM, so an ECU must exit on SIGTERM (the built-in
//! ones drop their ports and leave no iceoryx2 files).

use crate::names::RunId;
use crate::port::{install_termination_handler, quiet_iceoryx_log, BusError, WaitStrategy};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

pub const ENV_RUN_ID: &str = "COSIM_RUN_ID";
pub const ENV_ROLE: &str = "COSIM_ROLE";
pub const ENV_CONTROLLER_INDEX: &str = "COSIM_CONTROLLER_INDEX";
pub const ENV_CONFIG: &str = "COSIM_CONFIG";
pub const ENV_WAIT: &str = "COSIM_WAIT";
pub const ENV_CONNECT_TIMEOUT_MS: &str = "COSIM_CONNECT_TIMEOUT_MS";

/// Default wait strategy of every port (the measurement: docs/network.md, "Speed, and the wait
/// strategy").
pub const DEFAULT_WAIT: WaitStrategy = WaitStrategy::Block;
pub const DEFAULT_CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// What an ECU process is started with.
#[derive(Debug, Clone)]
pub struct EcuEnv {
    pub run: RunId,
    pub config: PathBuf,
    pub wait: WaitStrategy,
    pub connect_timeout: Duration,
}

impl EcuEnv {
    /// Reads the environment, then `--run-id` / `--config` from `args` (program name excluded).
    pub fn from_env(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        let mut run = std::env::var(ENV_RUN_ID).ok();
        let mut config = std::env::var(ENV_CONFIG).ok();
        let mut args = args.into_iter();
        while let Some(a) = args.next() {
            match a.as_str() {
                "--run-id" => run = args.next(),
                "--config" => config = args.next(),
                other => return Err(format!("unexpected argument `{other}`")),
            }
        }
        let run = run.ok_or_else(|| format!("missing --run-id (or {ENV_RUN_ID})"))?;
        let run = RunId::new(&run).map_err(|e| e.to_string())?;
        let config = config.ok_or_else(|| format!("missing --config (or {ENV_CONFIG})"))?;
        let wait = match std::env::var(ENV_WAIT) {
            Ok(w) => WaitStrategy::parse(&w)
                .ok_or_else(|| format!("{ENV_WAIT} = `{w}`: expected `block` or `spin:<us>`"))?,
            Err(_) => DEFAULT_WAIT,
        };
        let connect_timeout = match std::env::var(ENV_CONNECT_TIMEOUT_MS) {
            Ok(ms) => Duration::from_millis(
                ms.parse()
                    .map_err(|_| format!("{ENV_CONNECT_TIMEOUT_MS} = `{ms}`: expected ms"))?,
            ),
            Err(_) => DEFAULT_CONNECT_TIMEOUT,
        };
        Ok(Self {
            run,
            config: PathBuf::from(config),
            wait,
            connect_timeout,
        })
    }

    /// Reads and parses the config file into the shell's own config type.
    pub fn config<T: serde::de::DeserializeOwned>(&self) -> Result<T, String> {
        let text = std::fs::read_to_string(&self.config)
            .map_err(|e| format!("cannot read config {}: {e}", self.config.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", self.config.display()))
    }

    /// Ends a realtime run: writes the ECU's timing statistics next to its config, then
    /// announces DONE and waits for STOP.
    pub fn finish_realtime<S: iceoryx2::prelude::Service>(
        &self,
        ecu: &mut crate::lockstep::Ecu<S>,
        stats: &crate::rt_link::RtStats,
    ) -> Result<(), BusError> {
        crate::rt_link::write_stats(&self.config, stats)
            .map_err(|e| BusError::Protocol(format!("writing timing statistics: {e}")))?;
        ecu.linger()
    }
}

/// Runs an ECU body with the process contract: quiet iceoryx2, SIGTERM handled, errors printed
/// as `error: <name> ECU: ...` with a non-zero exit. A STOP from the supervisor is a clean exit.
pub fn ecu_main<E: std::error::Error + 'static>(
    name: &str,
    args: impl IntoIterator<Item = String>,
    body: impl FnOnce(&EcuEnv) -> Result<(), E>,
) -> ExitCode {
    quiet_iceoryx_log();
    install_termination_handler();
    let env = match EcuEnv::from_env(args) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {name} ECU: {e}");
            return ExitCode::from(2);
        }
    };
    // A run across hosts: this process's zenoh session, from the environment.
    #[cfg(feature = "hosts")]
    if let Err(e) = crate::net::install_from_env(&env.run) {
        eprintln!("error: {name} ECU (run {}): {e}", env.run);
        return ExitCode::FAILURE;
    }
    if let Err(e) = realtime_setup(&env) {
        eprintln!("error: {name} ECU: {e}");
        return ExitCode::from(2);
    }
    let result = body(&env);
    #[cfg(feature = "hosts")]
    crate::net::shutdown();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match bus_error(&e) {
            Some(BusError::Stopped) => ExitCode::SUCCESS,
            Some(BusError::Terminated) => ExitCode::from(3),
            _ => {
                eprintln!("error: {name} ECU (run {}): {e}", env.run);
                ExitCode::FAILURE
            }
        },
    }
}

/// Applies the scheduling request of the environment (if any) before the ECU opens a port, and
/// writes what it got beside the config for the supervisor. A refusal is not an error.
fn realtime_setup(env: &EcuEnv) -> Result<(), String> {
    let Some(req) = crate::rt_sched::SchedRequest::from_env()? else {
        return Ok(());
    };
    let got = crate::rt_sched::apply(&req);
    #[cfg(feature = "hosts")]
    let got = raise_transport_threads(env, &req, got);
    let text = serde_json::to_string(&got).map_err(|e| e.to_string())?;
    let path = crate::rt_sched::outcome_path(&env.config);
    std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The zenoh session is open (its threads exist): under a FIFO policy they go above every ECU,
/// since they carry what the ECU waits for (`net::raise_transport_threads`).
#[cfg(feature = "hosts")]
fn raise_transport_threads(
    env: &EcuEnv,
    req: &crate::rt_sched::SchedRequest,
    mut got: crate::rt_sched::SchedOutcome,
) -> crate::rt_sched::SchedOutcome {
    if let Some(p) = req.transport_priority.filter(|_| got.policy == "fifo") {
        match crate::net::raise_transport_threads(&env.run, p) {
            Ok(true) => got.transport_priority = Some(p),
            Ok(false) => {}
            Err(why) => got.refused.push(why),
        }
    }
    got
}

/// The [`BusError`] in `e`'s source chain (`e` itself included), if any.
pub fn bus_error<'a>(e: &'a (dyn std::error::Error + 'static)) -> Option<&'a BusError> {
    let mut cur = Some(e);
    while let Some(err) = cur {
        if let Some(b) = err.downcast_ref::<BusError>() {
            return Some(b);
        }
        cur = err.source();
    }
    None
}

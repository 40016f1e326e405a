//! Swapping the active controller of a running realtime run from another terminal:
//! `supervisor swap --run RUN_ID --to NAME`.
//!
//! A run writes a small registry (`run.json`: its pid, mode, controller names, t0, Ts) into its
//! run-scoped directory (see [`super::registry`]), removed at the end of the run. `swap` checks
//! that the run still holds its id, reads the registry (bounded), validates it and the name,
//! and publishes a `SWAP` on the run's control service for a sample
//! boundary a few samples ahead; the plant switches there, and the run logs the swap (cause
//! `user`, its step and bump) in `events.jsonl`.

use super::registry::{ReadError, Runs};
use bus::lockstep::CONTROL_QOS;
use bus::names::signal;
use bus::port::Bus;
use bus::{run_control, Ipc, RunControl, RunId};
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum SwapError {
    #[error("no run `{run}` of this user is going on this host ({why})")]
    UnknownRun { run: String, why: String },
    #[error("run `{run}` (pid {pid}) is no longer running")]
    Gone { run: String, pid: u32 },
    #[error("run `{run}` is a {mode} run: swaps at run time need a realtime run (`[timing] mode = \"realtime\"` or `run --realtime`); a lockstep run swaps with [[events]] swap_to")]
    NotRealtime { run: String, mode: String },
    #[error("run `{run}` has no controller `{name}`; its controllers: {known}")]
    UnknownController {
        run: String,
        name: String,
        known: String,
    },
    #[error("run `{run}` has its plant on host {host}: `swap` reaches a plant on this host only (its SWAP goes over this host's shared memory); with the plant on another host, swap with [[events]] swap_to or `run --live`")]
    RemotePlant { run: String, host: String },
    #[error("{0}")]
    Bus(#[from] bus::BusError),
    #[error("run `{run}`: bad registry: {message}")]
    BadRegistry { run: String, message: String },
}

/// Where a swap was asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SwapRequest {
    pub step: u64,
    pub to: u32,
}

/// Samples between "now" and the boundary asked for: time for run control to reach the plant.
pub const AHEAD_SAMPLES: u64 = 3;

/// The run-control message that makes controller `to` active from sample `step` on.
pub fn swap_control(step: u64, to: u32) -> RunControl {
    RunControl {
        kind: run_control::SWAP,
        swap_at_step: step,
        active_controller: to,
        ..Default::default()
    }
}

/// Asks run `run` to make controller `name` active at a sample boundary a few samples ahead.
pub fn swap(run: &str, name: &str) -> Result<SwapRequest, SwapError> {
    let id = RunId::new(run).map_err(|_| SwapError::UnknownRun {
        run: run.into(),
        why: "not a valid run id".into(),
    })?;
    let runs = Runs::of_this_user().map_err(|e| SwapError::UnknownRun {
        run: run.into(),
        why: e.to_string(),
    })?;
    let reg = runs.read(&id).map_err(|e| match e {
        ReadError::Missing(p) => SwapError::UnknownRun {
            run: run.into(),
            why: format!("no {}", p.display()),
        },
        other => SwapError::BadRegistry {
            run: run.into(),
            message: other.to_string(),
        },
    })?;
    // The run holds its id's lock while it lives: a registry without it is a leftover or a
    // forgery, whatever pid it names.
    if !runs.is_claimed(&id) || !process_exists(reg.pid) {
        return Err(SwapError::Gone {
            run: run.into(),
            pid: reg.pid,
        });
    }
    check_timing(run, &reg)?;
    if reg.mode != "realtime" {
        return Err(SwapError::NotRealtime {
            run: run.into(),
            mode: reg.mode,
        });
    }
    if let Some(host) = reg.plant_host {
        return Err(SwapError::RemotePlant {
            run: run.into(),
            host,
        });
    }
    let Some(to) = reg.controllers.iter().position(|c| c == name) else {
        return Err(SwapError::UnknownController {
            run: run.into(),
            name: name.into(),
            known: reg.controllers.join(", "),
        });
    };
    let node = Bus::<Ipc>::new(&id, &format!("swap-{}", std::process::id()))?;
    let control =
        node.sender::<RunControl>(signal::RUN_CONTROL, &CONTROL_QOS, Duration::from_secs(1))?;
    // The boundary is chosen once the port is open (the slow part on a busy host).
    let now = bus::monotonic_ns();
    let step = now.saturating_sub(reg.t0_ns) / reg.ts_ns.max(1) + AHEAD_SAMPLES;
    control.send(swap_control(step, to as u32))?;
    // Keep the publisher (which owns the sample's memory) until the plant has read it.
    bus::realtime::sleep_until(reg.t0_ns + (step + 2) * reg.ts_ns);
    drop(control);
    Ok(SwapRequest {
        step,
        to: to as u32,
    })
}

/// `kill(pid, 0)`: EPERM means the process exists but belongs to another user.
fn process_exists(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 only checks that the process exists.
    let alive = unsafe { libc::kill(pid, 0) } == 0;
    alive || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Sample periods a run can have, and a start no later than now (bounded waits only).
fn check_timing(run: &str, reg: &super::registry::Registry) -> Result<(), SwapError> {
    let bad = |message: String| SwapError::BadRegistry {
        run: run.into(),
        message,
    };
    if !(1_000..=10_000_000_000).contains(&reg.ts_ns) {
        return Err(bad(format!("ts_ns = {} is not a sample period", reg.ts_ns)));
    }
    // A realtime run's step 0 is 100 ms after it wrote the registry.
    if reg.t0_ns > bus::monotonic_ns() + 1_000_000_000 {
        return Err(bad(format!("t0_ns = {} lies in the future", reg.t0_ns)));
    }
    Ok(())
}

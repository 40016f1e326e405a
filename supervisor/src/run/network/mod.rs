//! The multi-process run: starts the ECUs, holds the connect barrier, records every sample
//! through the same [`Recorder`] as the in-process run (so `trace.csv` is byte-identical),
//! watches liveness, stops the ECUs and leaves no iceoryx2 resources of the run behind.
//!
//! The supervisor is off the per-step path: it reads the buffered samples about every
//! millisecond; a full buffer blocks the publisher (backpressure), so no sample is ever lost.
//!
//! In order of a run: `plan` (which ECUs, with which config), `ports` (the supervisor's own
//! iceoryx2 ports), `launch` (processes), `supervise` (barrier, START, recording loop) with
//! `watch` (liveness), `inject` (process faults), `collect` / `realtime_collect` (samples to
//! rows), `swap` (registry and client of run-time swaps), `steer` (pacing at `--rtf`, a live
//! view's pause, swap and stop), `timing` (`timing.json`), `hosts` (ECUs on other hosts,
//! started by agents; feature `hosts`).
//! A new transport is a sibling of this module, not a branch inside it.

pub mod collect;
#[cfg(feature = "hosts")]
pub mod hosts;
#[cfg(not(feature = "hosts"))]
#[path = "hosts/none.rs"]
pub mod hosts;
pub mod inject;
pub mod launch;
mod plan;
mod ports;
pub mod progress;
pub mod realtime_collect;
pub mod registry;
pub mod sched;
mod steer;
mod supervise;
pub mod swap;
mod timing;
pub mod watch;

use crate::report::timing::TimingReport;
use crate::report::Recorder;
use crate::run::live::LiveHandle;
use crate::run::stress::{Stress, StressSpec};
use crate::scenario::{Scenario, TimeMode};
use bus::lockstep::Role;
use bus::{run_control, BusError, Ipc, RunId, WaitStrategy};
use collect::{Collect, CollectError, Collector};
use inject::Injector;
use launch::{EcuCommand, EcuProcess, LaunchError};
use ports::Ports;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervise::Supervision;
use watch::{Fault, Watch};

/// Subdirectory of `--out` holding the config each ECU was started with.
pub const ECU_CONFIG_DIR: &str = "ecu-config";

/// How the supervisor runs a network.
#[derive(Debug, Clone)]
pub struct NetworkOptions {
    /// The binary built-in ECUs are started from (`<exe> ecu <role>`).
    pub exe: PathBuf,
    pub run_id: RunId,
    pub wait: WaitStrategy,
    pub connect_timeout: Duration,
    /// Pin plant and controllers (the strictly sequential per-step chain) to this CPU: a wake-up
    /// then costs a context switch instead of waking another (virtual) CPU. See the README.
    /// Ignored in realtime.
    pub pin: Option<usize>,
    /// ECUs placed on other hosts (`run --host`, `[hosts]`); empty: all on this host.
    pub hosts: hosts::HostsSpec,
    /// Lockstep: a run with no step recorded for this long stops (see `progress`).
    pub progress_timeout: Duration,
}

#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error("bus: {0}")]
    Bus(#[from] BusError),
    #[error("recording: {0}")]
    Collect(#[from] CollectError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    Config(String),
    #[error(
        "{fault}; recorded {recorded} of {steps} steps (t = {t_s:.2} s); stopped the other ECUs"
    )]
    Fault {
        fault: Fault,
        recorded: u64,
        steps: u64,
        t_s: f64,
    },
    #[error("ECU(s) {missing} did not connect within {timeout:?}")]
    NotConnected { missing: String, timeout: Duration },
    #[error("ECU {label} (pid {pid}) {exit} at the end of the run")]
    BadExit {
        label: String,
        pid: i32,
        exit: launch::Exit,
    },
    #[error(transparent)]
    Claim(#[from] registry::ClaimError),
    #[error("interrupted (SIGINT/SIGTERM)")]
    Interrupted,
    #[error(transparent)]
    Hosts(#[from] hosts::HostsError),
    #[error("stopped from the live view (q)")]
    StoppedByUser,
}

/// How a user watches and steers a network run (`run --rtf`, `run --live`).
#[derive(Default)]
pub struct Observe<'a> {
    /// Lockstep: pace the steps at this real-time factor (1 = wall-clock speed).
    pub rtf: Option<f64>,
    /// A live view's state and commands.
    pub live: Option<&'a LiveHandle>,
}

/// Runs `sc` as a network of ECU processes, recording into `rec`.
pub fn run(
    sc: &Scenario,
    opts: &NetworkOptions,
    rec: &mut Recorder,
) -> Result<TimingReport, NetworkError> {
    run_observed(sc, opts, rec, Observe::default())
}

/// [`run`], watched and steered as `observe` says.
pub fn run_observed(
    sc: &Scenario,
    opts: &NetworkOptions,
    rec: &mut Recorder,
    observe: Observe,
) -> Result<TimingReport, NetworkError> {
    let realtime = sc.timing.mode == TimeMode::Realtime;
    if realtime && !sc.links.plant_to_controller.is_ideal() {
        tracing::warn!(
            "{}: a simulated plant-to-controller fault applies in lockstep only; in realtime only the controller-to-plant link takes injected faults",
            sc.file.display()
        );
    }
    // The run id is claimed (a lock held for the run) before anything of the run exists; the
    // registry `swap` reads lives in the claim's directory, removed at the end. Those of
    // supervisors that were killed are removed here, by the next run.
    let runs = registry::Runs::of_this_user().map_err(registry::ClaimError::from)?;
    runs.remove_stale();
    let claim = runs.claim(&opts.run_id)?;
    refuse_run_id_in_use(&opts.run_id)?;
    let config_dir = fresh_config_dir(rec.dir())?;
    let plan = plan::plan(sc, opts, &config_dir)?;
    // Before any port: the ports of a run across hosts put to zenoh too.
    let hosts = open_hosts(sc, opts)?;
    let steer = steer::Steer::new(sc, observe.rtf, observe.live);
    let mut ports = Ports::open(
        &opts.run_id,
        sc.controllers.len(),
        plant_keeps_ledger(sc),
        steer.plant_buffer(),
    )?;
    let started = Instant::now();
    let sched = realtime.then(|| (sc.sched(), sc.active));
    let procs = match launch_all(&plan, opts, sched.as_ref(), &ports, hosts.as_ref()) {
        Ok(procs) => procs,
        Err(e) => {
            drop(ports);
            cleanup(&opts.run_id);
            return Err(e.into());
        }
    };
    let mut watch = Watch::new(&opts.run_id, procs, started);
    watch.hosts = hosts;
    let mut col = collector(sc, rec);
    let stress = start_stress(sc);
    let mut injector = Injector::new(sc);
    let result = Supervision {
        sc,
        opts,
        rec,
        ports: &mut ports,
        watch: &mut watch,
        col: col.as_mut(),
        injector: &mut injector,
        claim: &claim,
        plan: &plan,
        steer,
    }
    .run();
    injector.resume_all(&watch);
    let stress_workers = stress.map_or(0, |(w, s)| {
        s.stop();
        w
    });
    shutdown(&ports, watch.hosts.as_ref(), &mut watch.procs);
    drop(ports);
    watch.hosts = None;
    cleanup(&opts.run_id);
    let wall_s = result?;
    check_exits(&watch)?;
    if realtime {
        // ECUs on other hosts report what they ran with in their exit report.
        let remote = watch.procs.iter().filter(|p| p.remote.is_some());
        if let Some(w) = sched::refusal_warning(&sc.sched(), remote) {
            tracing::warn!("on other hosts: {w}");
        }
    }
    let mut timing = timing::lockstep_timing(sc, opts, col.as_ref(), &watch, wall_s);
    if realtime {
        timing::add_realtime(
            &mut timing,
            sc,
            &plan,
            &watch,
            col.as_ref(),
            rec.dir(),
            stress_workers,
        )?;
    }
    Ok(timing)
}

/// The ECU configs live in the output directory, beside the results they produced: a record
/// of what each ECU was started with, and nothing in /tmp to leak when the supervisor is killed.
fn fresh_config_dir(out: &Path) -> Result<PathBuf, NetworkError> {
    let config_dir = out.join(ECU_CONFIG_DIR);
    match std::fs::remove_dir_all(&config_dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e.into()),
        _ => {}
    }
    std::fs::create_dir_all(&config_dir)?;
    Ok(config_dir)
}

fn refuse_run_id_in_use(run: &RunId) -> Result<(), NetworkError> {
    if let Some(user) = bus::port::nodes_of_run::<Ipc>(run)
        .into_iter()
        .find(|(_, alive)| *alive)
    {
        return Err(NetworkError::Config(format!(
            "run id `{}` is in use by a running network (iceoryx2 node `{}`); choose another --run-id",
            run, user.0
        )));
    }
    Ok(())
}

/// The agents of a run placed on several hosts, if it is.
fn open_hosts(sc: &Scenario, opts: &NetworkOptions) -> Result<Option<hosts::Hosts>, NetworkError> {
    if opts.hosts.ecus.is_empty() {
        return Ok(None);
    }
    let names: Vec<String> = sc.controllers.iter().map(|c| c.name.clone()).collect();
    let h = hosts::Hosts::open(&opts.run_id, &opts.hosts, &names, opts.connect_timeout)?;
    Ok(Some(h))
}

/// Starts every planned ECU (by its host's agent if it is placed on another host); if one
/// cannot start, stops those already started. A realtime run has `sched`: the scheduling and
/// the scenario's active controller.
fn launch_all(
    plan: &[(EcuCommand, PathBuf)],
    opts: &NetworkOptions,
    sched: Option<&(bus::rt_sched::SchedSpec, usize)>,
    ports: &Ports,
    hosts: Option<&hosts::Hosts>,
) -> Result<Vec<EcuProcess>, LaunchError> {
    let realtime = sched.is_some();
    let mut procs: Vec<EcuProcess> = Vec::new();
    for (cmd, config) in plan {
        let mut cmd = cmd.clone();
        if let Some(h) = hosts {
            cmd.env = h.env_of(cmd.role);
        }
        let request = sched.map(|(spec, active)| sched::request(spec, cmd.role, *active));
        // Realtime ECUs sleep and spin on their own periods: pinning would serialise them.
        let cpu = opts
            .pin
            .filter(|_| cmd.role != Role::Disturbance && !realtime);
        let started = match hosts.filter(|h| h.is_remote(cmd.role)) {
            Some(h) => h.start(&cmd, config, opts, cpu, request.as_ref()),
            None => launch::spawn(
                &cmd,
                &opts.run_id,
                config,
                opts.wait,
                opts.connect_timeout,
                cpu,
                request.as_ref(),
            ),
        };
        match started {
            Ok(p) => procs.push(p),
            Err(e) => {
                shutdown(ports, hosts, &mut procs);
                return Err(e);
            }
        }
    }
    Ok(procs)
}

/// The built-in plant publishes its energy ledger beside y(k); an FMU plant keeps none.
fn plant_keeps_ledger(sc: &Scenario) -> bool {
    sc.plant_fmu.is_none()
}

/// The collector of the run's mode (realtime rows may name pseudo controllers).
fn collector(sc: &Scenario, rec: &mut Recorder) -> Box<dyn Collect> {
    let energy = plant_keeps_ledger(sc);
    if sc.timing.mode == TimeMode::Realtime {
        rec.add_names(&realtime_collect::RtCollector::pseudo_names());
        Box::new(realtime_collect::RtCollector::new(sc, energy))
    } else {
        let ideal = sc.links.controller_to_plant.is_ideal();
        let mut c = Collector::new(sc.ts_s, sc.steps, sc.controllers.len(), ideal);
        if energy {
            c = c.with_energy();
        }
        Box::new(c)
    }
}

/// The `[timing] stress` load of a realtime run, with its worker count.
fn start_stress(sc: &Scenario) -> Option<(usize, Stress)> {
    let realtime = sc.timing.mode == TimeMode::Realtime;
    (realtime && sc.timing.stress).then(|| {
        let mut spec = StressSpec::default();
        if let Some(w) = sc.timing.stress_workers {
            spec.workers = w;
        }
        (spec.workers, Stress::start(spec))
    })
}

/// Any ECU that did not exit with status 0 (and whose death was not tolerated) fails the run.
fn check_exits(watch: &Watch) -> Result<(), NetworkError> {
    for p in &watch.procs {
        if let Some((exit, _)) = p.exit {
            if exit != launch::Exit::Code(0) && !watch.is_tolerated(p.pid) {
                return Err(NetworkError::BadExit {
                    label: p.label.clone(),
                    pid: p.pid,
                    exit,
                });
            }
        }
    }
    Ok(())
}

/// STOP, then a grace period, then SIGKILL for whatever is left (the agents do the same on
/// their hosts, then report).
fn shutdown(ports: &Ports, hosts: Option<&hosts::Hosts>, procs: &mut [EcuProcess]) {
    let _ = ports.send_control(run_control::STOP);
    if let Some(h) = hosts {
        h.stop();
    }
    launch::stop_all(procs, Duration::from_millis(500));
}

/// Removes what dead ECUs of this run left (node files, port resources, services).
fn cleanup(run: &RunId) {
    let removed = bus::port::cleanup_dead_nodes_of_run::<Ipc>(run);
    if removed > 0 {
        tracing::info!(run = %run, removed, "removed stale iceoryx2 resources of dead ECUs");
    }
    let services = bus::port::services_of_run::<Ipc>(run);
    let nodes = bus::port::nodes_of_run::<Ipc>(run);
    if !services.is_empty() || !nodes.is_empty() {
        tracing::warn!(run = %run, ?services, ?nodes, "iceoryx2 resources of the run remain");
    }
}

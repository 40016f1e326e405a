//! The multi-process run: starts the ECUs, holds the connect barrier, records every sample
//! through the same [`Recorder`] as the in-process run (so `trace.csv` is byte-identical),
//! watches liveness, stops the ECUs and leaves no iceoryx2 resources of the run behind.
//!
//! The supervisor is off the per-step path: it reads the buffered samples about every
//! millisecond; a full buffer blocks the publisher (backpressure), so no sample is ever lost.

use crate::collect::{Collect, CollectError, Collector};
use crate::inject::Injector;
use crate::launch::{self, EcuCommand, EcuProcess, LaunchError};
use crate::record::Recorder;
use crate::scenario::{Scenario, TimeMode};
use crate::timing::{EcuReport, LinkReport, TimingReport};
use crate::watch::{Fault, Watch};
use bus::lockstep::{self, command_signal, Role, BUFFER, CONTROL_QOS, DATA_QOS, HEARTBEAT_QOS};
use bus::names::signal;
use bus::port::{Bus, Receiver, Sender, Waker};
use bus::{run_control, BusError, Ipc, RunControl, RunId, WaitStrategy};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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
    #[error("interrupted (SIGINT/SIGTERM)")]
    Interrupted,
}

/// A run-scoped directory (the swap registry), removed on drop.
struct RunDir(PathBuf);

impl RunDir {
    fn create(path: PathBuf) -> std::io::Result<Self> {
        std::fs::create_dir_all(&path)?;
        Ok(Self(path))
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn write_config(
    dir: &Path,
    name: &str,
    value: &impl serde::Serialize,
) -> Result<PathBuf, NetworkError> {
    let path = dir.join(name);
    let text =
        serde_json::to_string_pretty(value).map_err(|e| NetworkError::Config(e.to_string()))?;
    std::fs::write(&path, text)?;
    Ok(path)
}

/// The ECUs of a scenario: what to start and with which config.
fn plan(
    sc: &Scenario,
    opts: &NetworkOptions,
    dir: &Path,
) -> Result<Vec<(EcuCommand, PathBuf)>, NetworkError> {
    let n = sc.controllers.len();
    if n > lockstep::MAX_CONTROLLERS {
        return Err(NetworkError::Config(format!(
            "{}: {n} controllers, at most {} can run as ECUs",
            sc.file.display(),
            lockstep::MAX_CONTROLLERS
        )));
    }
    let builtin = |role: &str| (opts.exe.clone(), vec!["ecu".to_string(), role.to_string()]);
    let mut out = Vec::new();
    let (ts_ns, substep_ns, substeps) = sc.time_base_ns();
    let realtime = (sc.timing.mode == TimeMode::Realtime).then(|| sc.rt_timing());
    let plant = plant::ecu::PlantEcuConfig {
        ts_s: sc.ts_s,
        steps: sc.steps,
        plant: sc.plant.clone(),
        controllers: n,
        active: sc.active,
        swaps: sc.swaps.iter().map(|s| (s.step, s.to)).collect(),
        ts_ns,
        substep_ns,
        substeps,
        controller_to_plant: sc.links.controller_to_plant,
        plant_to_controller: sc.links.plant_to_controller,
        realtime,
    };
    let (program, args) = builtin("plant");
    out.push((
        EcuCommand {
            label: "plant".into(),
            role: Role::Plant,
            program,
            args,
        },
        write_config(dir, "plant.json", &plant)?,
    ));
    let dist = disturbance::ecu::DisturbanceEcuConfig {
        ts_s: sc.ts_s,
        steps: sc.steps,
        environment: sc.environment.clone(),
        controllers: n,
        realtime,
    };
    let (program, args) = builtin("disturbance");
    out.push((
        EcuCommand {
            label: "disturbance".into(),
            role: Role::Disturbance,
            program,
            args,
        },
        write_config(dir, "disturbance.json", &dist)?,
    ));
    for (i, c) in sc.controllers.iter().enumerate() {
        let cfg = controller::ecu::ControllerEcuConfig {
            ts_s: sc.ts_s,
            steps: sc.steps,
            index: i as u32,
            name: c.name.clone(),
            spec: c.spec.clone(),
            realtime,
        };
        let (program, args) = match &c.command {
            Some(cmd) => (PathBuf::from(&cmd[0]), cmd[1..].to_vec()),
            None => builtin("controller"),
        };
        out.push((
            EcuCommand {
                label: format!("controller \"{}\"", c.name),
                role: Role::Controller(i as u32),
                program,
                args,
            },
            write_config(dir, &format!("controller-{i}.json"), &cfg)?,
        ));
    }
    Ok(out)
}

/// The supervisor's ports.
struct Ports {
    plant: Receiver<Ipc, bus::PlantOutput>,
    reference: Receiver<Ipc, bus::Reference>,
    disturbance: Receiver<Ipc, bus::Disturbance>,
    commands: Vec<Receiver<Ipc, bus::Command>>,
    heartbeat: Receiver<Ipc, bus::Heartbeat>,
    control: Sender<Ipc, RunControl>,
    wakers: Vec<Waker<Ipc>>,
    /// Kept last so the node outlives every port (fields drop in order).
    _bus: Bus<Ipc>,
}

impl Ports {
    fn open(run: &RunId, controllers: usize) -> Result<Self, BusError> {
        let bus = Bus::<Ipc>::new(run, "supervisor")?;
        let mut roles = vec![Role::Plant, Role::Disturbance];
        roles.extend((0..controllers as u32).map(Role::Controller));
        Ok(Self {
            plant: bus.receiver(signal::PLANT_OUTPUT, &DATA_QOS, BUFFER, 0)?,
            reference: bus.receiver(signal::REFERENCE, &DATA_QOS, BUFFER, 0)?,
            disturbance: bus.receiver(signal::DISTURBANCE, &DATA_QOS, BUFFER, 0)?,
            commands: (0..controllers as u32)
                .map(|i| bus.receiver(&command_signal(i), &DATA_QOS, BUFFER, 0))
                .collect::<Result<_, _>>()?,
            heartbeat: bus.unchecked_receiver(
                signal::HEARTBEAT,
                &HEARTBEAT_QOS,
                HEARTBEAT_QOS.max_buffer,
            )?,
            control: bus.sender(signal::RUN_CONTROL, &CONTROL_QOS, lockstep::SEND_GIVE_UP)?,
            wakers: roles
                .iter()
                .map(|r| bus.waker(&r.inbox()))
                .collect::<Result<_, _>>()?,
            _bus: bus,
        })
    }

    fn send_control(&self, kind: u32) -> Result<(), BusError> {
        self.send_control_arg(kind, 0)
    }

    /// Run control with an argument (START of a realtime run: t0 in `swap_at_step`).
    fn send_control_arg(&self, kind: u32, arg: u64) -> Result<(), BusError> {
        self.control.send(RunControl {
            kind,
            swap_at_step: arg,
            ..Default::default()
        })?;
        self.wakers.iter().try_for_each(|w| w.wake())
    }

    /// Moves every buffered sample into the collector.
    fn drain(&mut self, col: &mut dyn Collect, watch: &mut Watch) -> Result<(), NetworkError> {
        while let Some(hb) = self.heartbeat.try_next()? {
            watch.note(&hb);
        }
        while let Some(r) = self.reference.try_next()? {
            col.push_reference(r);
        }
        while let Some(d) = self.disturbance.try_next()? {
            col.push_disturbance(d);
        }
        for rx in &mut self.commands {
            while let Some(c) = rx.try_next()? {
                col.push_command(c)?;
            }
        }
        while let Some(y) = self.plant.try_next()? {
            col.push_plant(y);
        }
        Ok(())
    }
}

/// Runs `sc` as a network of ECU processes, recording into `rec`.
pub fn run(
    sc: &Scenario,
    opts: &NetworkOptions,
    rec: &mut Recorder,
) -> Result<TimingReport, NetworkError> {
    let realtime = sc.timing.mode == TimeMode::Realtime;
    if realtime && !sc.links.plant_to_controller.is_ideal() {
        tracing::warn!(
            "{}: a simulated plant-to-controller fault applies in lockstep only; in realtime only the controller-to-plant link takes injected faults",
            sc.file.display()
        );
    }
    // The registry `swap` reads lives in a run-scoped directory of its own, removed at the end;
    // those of supervisors that were killed are removed here, by the next run.
    crate::swap::remove_stale_run_dirs();
    let _registry_dir = RunDir::create(crate::swap::run_dir(&opts.run_id))?;
    // The ECU configs live in the output directory, beside the results they produced: a record
    // of what each ECU was started with, and nothing in /tmp to leak when the supervisor is killed.
    let config_dir = rec.dir().join(ECU_CONFIG_DIR);
    match std::fs::remove_dir_all(&config_dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e.into()),
        _ => {}
    }
    std::fs::create_dir_all(&config_dir)?;
    if let Some(user) = bus::port::nodes_of_run::<Ipc>(&opts.run_id)
        .into_iter()
        .find(|(_, alive)| *alive)
    {
        return Err(NetworkError::Config(format!(
            "run id `{}` is in use by a running network (iceoryx2 node `{}`); choose another --run-id",
            opts.run_id, user.0
        )));
    }
    let plan = plan(sc, opts, &config_dir)?;
    let mut ports = Ports::open(&opts.run_id, sc.controllers.len())?;
    let started = Instant::now();
    let mut procs: Vec<EcuProcess> = Vec::new();
    for (cmd, config) in &plan {
        // Realtime ECUs sleep and spin on their own periods: pinning would serialise them.
        let cpu = opts
            .pin
            .filter(|_| cmd.role != Role::Disturbance && !realtime);
        match launch::spawn(
            cmd,
            &opts.run_id,
            config,
            opts.wait,
            opts.connect_timeout,
            cpu,
        ) {
            Ok(p) => procs.push(p),
            Err(e) => {
                shutdown(&ports, &mut procs);
                drop(ports);
                cleanup(&opts.run_id);
                return Err(e.into());
            }
        }
    }
    let mut watch = Watch::new(&opts.run_id, procs, started);
    let ideal = sc.links.controller_to_plant.is_ideal();
    let mut col: Box<dyn Collect> = if realtime {
        rec.add_names(&crate::rt_collect::RtCollector::pseudo_names());
        Box::new(crate::rt_collect::RtCollector::new(sc))
    } else {
        Box::new(Collector::new(
            sc.ts_s,
            sc.steps,
            sc.controllers.len(),
            ideal,
        ))
    };
    let stress = (realtime && sc.timing.stress).then(|| {
        let mut spec = crate::stress::StressSpec::default();
        if let Some(w) = sc.timing.stress_workers {
            spec.workers = w;
        }
        (spec.workers, crate::stress::Stress::start(spec))
    });
    let mut injector = Injector::new(sc);
    let result = supervise(
        sc,
        opts,
        rec,
        &mut ports,
        &mut watch,
        col.as_mut(),
        &mut injector,
    );
    injector.resume_all(&watch);
    let stress_workers = stress.map_or(0, |(w, s)| {
        s.stop();
        w
    });
    shutdown(&ports, &mut watch.procs);
    drop(ports);
    cleanup(&opts.run_id);
    let wall_s = result?;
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
    let mut timing = report(sc, opts, col.as_ref(), &watch, wall_s);
    if realtime {
        let stats: Vec<_> = plan
            .iter()
            .zip(&watch.procs)
            .map(|((_, config), p)| {
                let st = std::fs::read_to_string(bus::rt_link::stats_path(config))
                    .ok()
                    .and_then(|t| serde_json::from_str::<bus::rt_link::RtStats>(&t).ok());
                (p.label.clone(), st, p.cpu.as_secs_f64())
            })
            .collect();
        let misses = stats
            .first()
            .and_then(|s| s.1.as_ref())
            .map_or_else(Vec::new, |s| s.deadline_misses.clone());
        timing.mode = "realtime".into();
        timing.wait = format!(
            "sleep-then-spin (margin {} us)",
            sc.rt_timing().spin_margin_ns / 1000
        );
        timing.deadline_misses = misses.len() as u64;
        let lat = col.latency();
        crate::rt_report::write_latency_svg(
            &rec.dir().join("latency.svg"),
            lat,
            stats.first().and_then(|s| s.1.as_ref()),
        )
        .map_err(|e| NetworkError::Config(e.to_string()))?;
        timing.realtime = Some(crate::rt_report::RealtimeReport::new(
            sc.rt_timing(),
            lat,
            &stats,
            &misses,
            wall_s,
            stress_workers,
        ));
    }
    Ok(timing)
}

/// Barrier, stepping, recording; returns the wall time of the stepping phase.
fn supervise(
    sc: &Scenario,
    opts: &NetworkOptions,
    rec: &mut Recorder,
    ports: &mut Ports,
    watch: &mut Watch,
    col: &mut dyn Collect,
    injector: &mut Injector,
) -> Result<f64, NetworkError> {
    let started = watch.started();
    let realtime = sc.timing.mode == TimeMode::Realtime;
    let tick = Duration::from_millis(5);
    let fault = |f: Fault, col: &dyn Collect| NetworkError::Fault {
        t_s: col.recorded() as f64 * sc.ts_s,
        recorded: col.recorded(),
        steps: sc.steps,
        fault: f,
    };
    // Connect barrier: every ECU READY before START, so no sample is published unheard.
    loop {
        ports.drain(col, watch)?;
        if let Some(f) = watch.check() {
            return Err(fault(f, col));
        }
        let missing = watch.not_ready();
        if missing.is_empty() {
            break;
        }
        if started.elapsed() > opts.connect_timeout {
            return Err(NetworkError::NotConnected {
                missing: missing.join(", "),
                timeout: opts.connect_timeout,
            });
        }
        if bus::port::termination_requested() {
            return Err(NetworkError::Interrupted);
        }
        std::thread::sleep(tick);
    }
    // Realtime: step 0 is 100 ms from now, time for every ECU to see START and arm its timer.
    let t0_ns = if realtime {
        bus::monotonic_ns() + 100_000_000
    } else {
        0
    };
    ports.send_control_arg(run_control::START, t0_ns)?;
    let registry = crate::swap::Registry {
        run_id: opts.run_id.to_string(),
        pid: std::process::id(),
        mode: if realtime { "realtime" } else { "lockstep" }.into(),
        controllers: sc.controllers.iter().map(|c| c.name.clone()).collect(),
        t0_ns,
        ts_ns: sc.rt_timing().ts_ns,
    };
    crate::record::write_json(&crate::swap::registry_path(&opts.run_id), &registry)?;
    let stepping = Instant::now();
    let mut failed: Option<NetworkError> = None;
    while !col.finished() {
        ports.drain(col, watch)?;
        if let Err(e) = col.drain_into(rec) {
            failed = Some(e.into());
            break;
        }
        if col.finished() {
            break;
        }
        injector.poll(col.recorded(), watch, rec)?;
        if let Some(f) = watch.check() {
            if realtime && watch.tolerate(&f) {
                // The plant's deadline policy handles a missing controller: log and go on.
                let step = bus::monotonic_ns().saturating_sub(t0_ns) / registry.ts_ns.max(1);
                rec.event(&crate::record::Event {
                    step,
                    t_s: step as f64 * sc.ts_s,
                    kind: crate::record::EventKind::Fault {
                        ecu: fault_ecu(&f),
                        what: f.to_string(),
                    },
                })?;
                continue;
            }
            // Record what the others had already sent, then report.
            let _ = ports.drain(col, watch);
            let _ = col.drain_into(rec);
            failed = Some(fault(f, col));
            break;
        }
        if bus::port::termination_requested() {
            failed = Some(NetworkError::Interrupted);
            break;
        }
        std::thread::sleep(tick);
    }
    rec.flush()?;
    if let Some(e) = failed {
        return Err(e);
    }
    Ok(stepping.elapsed().as_secs_f64())
}

/// The ECU a fault is about, as events name it.
fn fault_ecu(f: &Fault) -> String {
    match f {
        Fault::Died { label, .. } | Fault::Silent { label, .. } => label.clone(),
        Fault::DeadNode { name } => name.clone(),
    }
}

/// STOP, then a grace period, then SIGKILL for whatever is left.
fn shutdown(ports: &Ports, procs: &mut [EcuProcess]) {
    let _ = ports.send_control(run_control::STOP);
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

fn report(
    sc: &Scenario,
    opts: &NetworkOptions,
    col: &dyn Collect,
    watch: &Watch,
    wall_s: f64,
) -> TimingReport {
    let l = col.latency();
    let stepping_s = col.stepping_ns() as f64 * 1e-9;
    TimingReport {
        mode: "lockstep".into(),
        transport: "iceoryx2 ipc (shared memory + event)".into(),
        wait: match opts.pin {
            Some(cpu) => format!("{} pinned:{cpu}", opts.wait),
            None => opts.wait.to_string(),
        },
        steps: sc.steps,
        wall_s,
        step_wall_us: l.step.percentiles(),
        steps_per_s: if stepping_s > 0.0 {
            sc.steps as f64 / stepping_s
        } else {
            0.0
        },
        links: Some(LinkReport {
            plant_to_controller: l.plant_to_controller.percentiles(),
            controller_to_plant: l.controller_to_plant.percentiles(),
            sensor_to_actuator: l.sensor_to_actuator.percentiles(),
            disturbance_lead: l.disturbance_lead.percentiles(),
        }),
        ecus: watch
            .procs
            .iter()
            .map(|p| EcuReport {
                name: p.label.clone(),
                pid: p.pid,
                exit: p.exit.map_or("running".into(), |(e, _)| e.to_string()),
                cpu_s: p.cpu.as_secs_f64(),
            })
            .collect(),
        deadline_misses: 0,
        realtime: None,
    }
}

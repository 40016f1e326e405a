//! Supervising a started network: the connect barrier, START, the swap registry, then
//! recording every sample while injecting faults and watching liveness, until the plant's final
//! output, a fault, or SIGINT/SIGTERM.

use super::collect::Collect;
use super::inject::Injector;
use super::launch::EcuCommand;
use super::ports::Ports;
use super::progress::ProgressWatchdog;
use super::registry::{Registry, RunClaim};
use super::sched::RssProbe;
use super::steer::Steer;
use super::watch::{Fault, Watch};
use super::{NetworkError, NetworkOptions};
use crate::report::{Event, EventKind, Recorder};
use crate::scenario::{Scenario, TimeMode};
use bus::run_control;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often the supervisor reads the buffered samples.
const TICK: Duration = Duration::from_millis(5);

/// Everything a running network is supervised with.
pub(super) struct Supervision<'a> {
    pub sc: &'a Scenario,
    pub opts: &'a NetworkOptions,
    pub rec: &'a mut Recorder,
    pub ports: &'a mut Ports,
    pub watch: &'a mut Watch,
    pub col: &'a mut dyn Collect,
    pub injector: &'a mut Injector,
    pub claim: &'a RunClaim,
    /// What was started, with each ECU's config (its scheduling outcome lies beside it).
    pub plan: &'a [(EcuCommand, PathBuf)],
    pub steer: Steer<'a>,
}

impl Supervision<'_> {
    /// Barrier, stepping, recording; returns the wall time of the stepping phase.
    pub fn run(&mut self) -> Result<f64, NetworkError> {
        self.connect_barrier()?;
        // Across hosts: run control reaches every remote ECU before START is sent.
        if let Some(h) = &self.watch.hosts {
            h.wait_connected(self.opts.connect_timeout)?;
        }
        let realtime = self.sc.timing.mode == TimeMode::Realtime;
        if realtime {
            // Every ECU has applied its scheduling before READY.
            super::sched::observe_sched(self.plan, &mut self.watch.procs);
            let spec = self.sc.sched();
            if let Some(w) = super::sched::refusal_warning(&spec, &self.watch.procs) {
                tracing::warn!("{w}");
            }
        }
        // Realtime: step 0 is 100 ms from now, time for every ECU to see START and arm its timer.
        let t0_ns = if realtime {
            bus::monotonic_ns() + 100_000_000
        } else {
            0
        };
        self.ports.send_control_arg(run_control::START, t0_ns)?;
        let ts_ns = self.publish_registry(realtime, t0_ns)?;
        let stepping = Instant::now();
        self.steer.start();
        let failed = self.record_until_done(realtime, t0_ns, ts_ns);
        self.steer.release_all(self.watch);
        let failed = failed?;
        self.rec.flush()?;
        if let Some(e) = failed {
            return Err(e);
        }
        Ok(stepping.elapsed().as_secs_f64())
    }

    fn fault(&self, f: Fault) -> NetworkError {
        NetworkError::Fault {
            t_s: self.col.recorded() as f64 * self.sc.ts_s,
            recorded: self.col.recorded(),
            steps: self.sc.steps,
            fault: f,
        }
    }

    /// Every ECU READY before START, so no sample is published unheard.
    fn connect_barrier(&mut self) -> Result<(), NetworkError> {
        let started = self.watch.started();
        loop {
            self.ports.drain(self.col, self.watch, None)?;
            if let Some(f) = self.watch.check() {
                return Err(self.fault(f));
            }
            let missing = self.watch.not_ready();
            if missing.is_empty() {
                return Ok(());
            }
            if started.elapsed() > self.opts.connect_timeout {
                return Err(NetworkError::NotConnected {
                    missing: missing.join(", "),
                    timeout: self.opts.connect_timeout,
                });
            }
            if bus::port::termination_requested() {
                return Err(NetworkError::Interrupted);
            }
            std::thread::sleep(TICK);
        }
    }

    /// Writes the registry `swap` reads; returns the sample period in ns.
    fn publish_registry(&self, realtime: bool, t0_ns: u64) -> Result<u64, NetworkError> {
        let registry = Registry {
            run_id: self.opts.run_id.to_string(),
            pid: std::process::id(),
            mode: if realtime { "realtime" } else { "lockstep" }.into(),
            controllers: self.sc.controllers.iter().map(|c| c.name.clone()).collect(),
            t0_ns,
            ts_ns: self.sc.rt_timing().ts_ns,
            plant_host: (self.opts.hosts.ecus.iter())
                .find(|(ecu, _)| ecu == "plant")
                .map(|(_, endpoint)| endpoint.clone()),
        };
        self.claim
            .write_registry(&registry)
            .map_err(|e| NetworkError::Config(format!("run registry: {e}")))?;
        Ok(registry.ts_ns)
    }

    /// Records until the collector has every row. `Ok(Some(e))`: the run failed with `e` after
    /// recording what had arrived (the trace is flushed by the caller); `Err`: the supervisor
    /// itself failed.
    fn record_until_done(
        &mut self,
        realtime: bool,
        t0_ns: u64,
        ts_ns: u64,
    ) -> Result<Option<NetworkError>, NetworkError> {
        let mut progress = ProgressWatchdog::new(self.opts.progress_timeout);
        let mut rss = RssProbe::new(self.sc.ts_s, self.sc.steps);
        while !self.col.finished() {
            let limit = self.steer.plant_limit();
            let plant_read = self.ports.drain(self.col, self.watch, limit)?;
            self.steer.after_drain(self.watch, plant_read);
            if let Err(e) = self.col.drain_into(self.rec) {
                return Ok(Some(e.into()));
            }
            if realtime {
                rss.poll(self.col.recorded(), &mut self.watch.procs);
            }
            if self.col.finished() {
                break;
            }
            self.injector
                .poll(self.col.recorded(), self.watch, self.rec)?;
            if self.steer.holds(self.col.recorded()) {
                progress.excuse();
            }
            let fault = self
                .watch
                .check()
                .or_else(|| progress.check(self.sc, &*self.col, self.watch));
            if let Some(f) = fault {
                if realtime && self.watch.tolerate(&f) {
                    // The plant's deadline policy handles a missing controller: log and go on.
                    let step = bus::monotonic_ns().saturating_sub(t0_ns) / ts_ns.max(1);
                    self.rec.event(&Event {
                        step,
                        t_s: step as f64 * self.sc.ts_s,
                        kind: EventKind::Fault {
                            ecu: fault_ecu(&f),
                            what: f.to_string(),
                        },
                    })?;
                    continue;
                }
                // Record what the others had already sent, log the fault, then report.
                let _ = self.ports.drain(self.col, self.watch, limit);
                let _ = self.col.drain_into(self.rec);
                let step = self.col.recorded();
                self.rec.event(&Event {
                    step,
                    t_s: step as f64 * self.sc.ts_s,
                    kind: EventKind::Fault {
                        ecu: fault_ecu(&f),
                        what: f.to_string(),
                    },
                })?;
                return Ok(Some(self.fault(f)));
            }
            if let Some(stop) = self
                .steer
                .poll(self.ports, self.watch, self.rec, t0_ns, ts_ns)?
            {
                return Ok(Some(stop));
            }
            if bus::port::termination_requested() {
                return Ok(Some(NetworkError::Interrupted));
            }
            std::thread::sleep(TICK);
        }
        Ok(None)
    }
}

/// The ECU a fault is about, as events name it.
fn fault_ecu(f: &Fault) -> String {
    match f {
        Fault::Died { label, .. } | Fault::Silent { label, .. } => label.clone(),
        Fault::DeadNode { name } => name.clone(),
        Fault::HostLost { endpoint, .. } => endpoint.clone(),
        Fault::NoProgress { label, .. } => label.clone(),
    }
}

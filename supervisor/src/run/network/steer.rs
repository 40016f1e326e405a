//! A user steering a running network: pacing a lockstep run at a real-time factor (`--rtf`),
//! pausing it, swapping the active controller and stopping the run from a live view.
//!
//! Pacing needs no change in the ECUs: the supervisor subscribes to the plant's output with a
//! one-sample buffer and reads y(k) only once k Ts / rtf of wall time has passed; a full
//! buffer blocks the plant's publisher (the bus's backpressure), so the whole lockstep chain
//! runs at the factor. A received plant output counts as the plant's sign of life (paced
//! heartbeats can be far apart). A pause stops the plant (SIGSTOP) rather than leaving it
//! blocked, since a publisher gives up after `SEND_GIVE_UP`; resuming releases the buffered
//! sample before SIGCONT so the plant's blocked send completes at once.
//!
//! Swaps go out on run control exactly as `supervisor swap` sends them (realtime: a few samples
//! ahead of now; lockstep: past the plant's next run-control read, 64 steps) and are recorded
//! with cause `user`.

use super::ports::Ports;
use super::swap;
use super::watch::Watch;
use super::NetworkError;
use crate::report::{Event, EventKind, Recorder};
use crate::run::live::{EcuStatus, LiveHandle, UserCommand};
use crate::scenario::{Scenario, TimeMode};
use bus::lockstep::Role;
use std::time::{Duration, Instant};

/// Steps between a lockstep plant's reads of run control, with a margin: a lockstep swap is
/// asked for this far past the plant's last published sample.
const LOCKSTEP_SWAP_AHEAD: u64 = 2 * 64;
/// How often the view's ECU list is refreshed.
const ECU_REFRESH: Duration = Duration::from_millis(200);

/// Wall-clock pacing of lockstep steps.
#[derive(Debug, Clone)]
pub(super) struct Pacer {
    /// Wall ns per step (Ts / rtf).
    step_ns: f64,
    origin: Instant,
    paused_at: Option<Instant>,
}

impl Pacer {
    pub(super) fn new(ts_s: f64, rtf: f64) -> Self {
        Self {
            step_ns: ts_s * 1e9 / rtf,
            origin: Instant::now(),
            paused_at: None,
        }
    }

    /// Restarts the clock: step 0 is due now.
    pub(super) fn start(&mut self) {
        self.origin = Instant::now();
    }

    /// The last step whose plant output may be read now.
    pub(super) fn release(&self) -> u64 {
        let now = self.paused_at.unwrap_or_else(Instant::now);
        (now.duration_since(self.origin).as_nanos() as f64 / self.step_ns) as u64
    }

    pub(super) fn paused(&self) -> bool {
        self.paused_at.is_some()
    }

    pub(super) fn pause(&mut self) {
        self.paused_at.get_or_insert_with(Instant::now);
    }

    /// Resumes with step `next` due now.
    pub(super) fn resume(&mut self, next: u64) {
        self.paused_at = None;
        let behind = Duration::from_nanos((next as f64 * self.step_ns) as u64);
        self.origin = Instant::now().checked_sub(behind).unwrap_or(self.origin);
    }
}

/// The steering of one run.
pub(super) struct Steer<'a> {
    live: Option<&'a LiveHandle>,
    pacer: Option<Pacer>,
    realtime: bool,
    ts_s: f64,
    controllers: Vec<String>,
    last_ecu_refresh: Option<Instant>,
}

impl<'a> Steer<'a> {
    pub(super) fn new(sc: &Scenario, rtf: Option<f64>, live: Option<&'a LiveHandle>) -> Self {
        let realtime = sc.timing.mode == TimeMode::Realtime;
        Self {
            live,
            pacer: rtf.filter(|_| !realtime).map(|r| Pacer::new(sc.ts_s, r)),
            realtime,
            ts_s: sc.ts_s,
            controllers: sc.controllers.iter().map(|c| c.name.clone()).collect(),
            last_ecu_refresh: None,
        }
    }

    /// The supervisor's plant-output buffer: one sample when pacing.
    pub(super) fn plant_buffer(&self) -> Option<usize> {
        self.pacer.as_ref().map(|_| 1)
    }

    /// Called at START: step 0 is due now.
    pub(super) fn start(&mut self) {
        if let Some(p) = &mut self.pacer {
            p.start();
        }
    }

    /// The last plant output the supervisor may read now (`None`: all of them).
    pub(super) fn plant_limit(&self) -> Option<u64> {
        self.pacer.as_ref().map(Pacer::release)
    }

    /// Whether the supervisor itself holds the run before row `next` (paused, or pacing not yet
    /// due): the progress watchdog must not call that a stall.
    pub(super) fn holds(&self, next: u64) -> bool {
        self.pacer
            .as_ref()
            .is_some_and(|p| p.paused() || p.release() < next)
    }

    /// After reading: a paced plant's outputs are its heartbeat.
    pub(super) fn after_drain(&mut self, watch: &mut Watch, plant_read: bool) {
        if plant_read && self.pacer.as_ref().is_some_and(|p| !p.paused()) {
            watch.excuse(Role::Plant, Instant::now());
        }
        let due = self
            .last_ecu_refresh
            .is_none_or(|t| t.elapsed() >= ECU_REFRESH);
        if let (Some(live), true) = (self.live, due) {
            self.last_ecu_refresh = Some(Instant::now());
            let ecus: Vec<EcuStatus> = watch
                .procs
                .iter()
                .map(|p| EcuStatus {
                    label: p.label.clone(),
                    pid: p.pid,
                    exit: p.exit.map(|(e, _)| e.to_string()),
                })
                .collect();
            live.set_ecus(ecus);
        }
    }

    /// Acts on the user's commands. `Some(StoppedByUser)` when the user stopped the run.
    pub(super) fn poll(
        &mut self,
        ports: &mut Ports,
        watch: &mut Watch,
        rec: &mut Recorder,
        t0_ns: u64,
        ts_ns: u64,
    ) -> Result<Option<NetworkError>, NetworkError> {
        let Some(live) = self.live else {
            return Ok(None);
        };
        while let Some(cmd) = live.next_command() {
            let step = self.now_step(ports, t0_ns, ts_ns);
            match cmd {
                UserCommand::Stop => {
                    self.log(
                        rec,
                        step,
                        "stopped by the user (q): trace kept, run incomplete",
                    )?;
                    return Ok(Some(NetworkError::StoppedByUser));
                }
                UserCommand::Swap(to) => self.swap(ports, rec, live, step, to)?,
                UserCommand::TogglePause => self.toggle_pause(ports, watch, rec, live, step)?,
            }
        }
        Ok(None)
    }

    /// The step the run is at: realtime from the clock, lockstep from the plant's outputs.
    fn now_step(&self, ports: &Ports, t0_ns: u64, ts_ns: u64) -> u64 {
        if self.realtime {
            bus::monotonic_ns().saturating_sub(t0_ns) / ts_ns.max(1)
        } else {
            ports.plant_next()
        }
    }

    fn swap(
        &mut self,
        ports: &mut Ports,
        rec: &mut Recorder,
        live: &LiveHandle,
        step: u64,
        to: usize,
    ) -> Result<(), NetworkError> {
        let Some(name) = self.controllers.get(to).cloned() else {
            live.update(|st| st.notice = Some(format!("no controller {}", to + 1)));
            return Ok(());
        };
        let at = step
            + if self.realtime {
                swap::AHEAD_SAMPLES
            } else {
                LOCKSTEP_SWAP_AHEAD
            };
        ports.send(swap::swap_control(at, to as u32))?;
        if !self.realtime {
            // A realtime plant flags a run-control swap itself (USER_SWAP); a lockstep one not.
            rec.set_swap_cause_at(at, "user");
        }
        let t_s = at as f64 * self.ts_s;
        live.update(|st| {
            st.notice = Some(format!(
                "swap to `{name}` asked for step {at} (t = {t_s:.2} s)"
            ))
        });
        Ok(())
    }

    fn toggle_pause(
        &mut self,
        ports: &mut Ports,
        watch: &mut Watch,
        rec: &mut Recorder,
        live: &LiveHandle,
        step: u64,
    ) -> Result<(), NetworkError> {
        let Some(pacer) = &mut self.pacer else {
            let why = if self.realtime {
                "a realtime run cannot pause (wall-clock deadlines)"
            } else {
                "only a paced run (--rtf) can pause"
            };
            live.update(|st| st.notice = Some(why.into()));
            return Ok(());
        };
        let signal_plant = |watch: &Watch, sig| {
            if let Some(p) = watch.procs.iter().find(|p| p.role == Role::Plant) {
                p.signal(sig);
            }
        };
        if pacer.paused() {
            pacer.resume(ports.plant_next());
            // Release the buffered sample first, so the plant's blocked send completes.
            ports.drain_plant_until(Some(pacer.release()))?;
            watch.excuse(Role::Plant, Instant::now());
            signal_plant(watch, libc::SIGCONT);
            live.update(|st| st.paused = false);
            self.log(rec, step, "resumed by the user (p)")
        } else {
            signal_plant(watch, libc::SIGSTOP);
            // Silent while stopped; counted again from the resume.
            watch.excuse(
                Role::Plant,
                Instant::now() + Duration::from_secs(86_400 * 365),
            );
            pacer.pause();
            live.update(|st| st.paused = true);
            self.log(rec, step, "paused by the user (p): plant stopped (SIGSTOP)")
        }
    }

    /// Before shutdown: a paused plant must run again to see STOP.
    pub(super) fn release_all(&mut self, watch: &Watch) {
        if let Some(p) = self.pacer.as_mut().filter(|p| p.paused()) {
            p.paused_at = None;
            if let Some(plant) = watch.procs.iter().find(|p| p.role == Role::Plant) {
                plant.signal(libc::SIGCONT);
            }
        }
    }

    fn log(&self, rec: &mut Recorder, step: u64, what: &str) -> Result<(), NetworkError> {
        rec.event(&Event {
            step,
            t_s: step as f64 * self.ts_s,
            kind: EventKind::Action { what: what.into() },
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pacer_releases_steps_at_the_factor_and_holds_them_while_paused() {
        // 10 ms samples at 2x: one step per 5 ms of wall time.
        let mut p = Pacer::new(0.01, 2.0);
        p.origin = Instant::now() - Duration::from_millis(52);
        assert_eq!(p.release(), 10);
        p.pause();
        let held = p.release();
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(p.release(), held, "no step is released while paused");
        p.resume(11);
        assert_eq!(
            p.release(),
            11,
            "the next step is due at once after a resume"
        );
    }
}

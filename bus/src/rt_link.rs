//! The realtime protocol: the per-ECU links and the loops that drive them on wall-clock time.
//! The services and QoS are those of [`lockstep`](crate::lockstep); only who waits for what
//! changes.
//!
//! With Ts the sample time, P the plant period and t_k = t0 + k Ts:
//! * the **plant** ticks every P (one integration substep per tick). A command is applied from
//!   the first tick after it arrives (transport latency becomes actuation delay, quantised to
//!   P). At t_k it closes sample k-1 (deadline `t_{k-1} + deadline`, see
//!   [`Arbiter`](crate::realtime::Arbiter)), publishes y(k) with the flags of sample k-1, polls
//!   briefly for the active command (so its arrival is stamped), then wakes the controllers
//!   that block (standbys);
//! * every **controller** answers y(k): the one whose command was applied last wakes
//!   [`RtTiming::spin_margin_ns`] before t_k, polls until [`RtTiming::bare_spin_ns`] past it
//!   and then blocks (the plant notifies it right after y(k)); standbys block;
//! * the **disturbance** ECU publishes r(k) every Ts and d every
//!   [`RtTiming::disturbance_period_ns`], each [`RtTiming::lead_ns`] before the instant it
//!   belongs to; readers use the newest sample not later than their instant (zero-order hold).

use crate::link::{DelayLine, LinkFault};
use crate::lockstep::{
    command_signal, Ecu, Role, Schedule, BUFFER, DATA_QOS, ENERGY_QOS, SEND_GIVE_UP,
};
use crate::names::{signal, RunId};
use crate::port::{BusError, Receiver, Result, Sender, WaitStrategy, Waker};
use crate::realtime::{spin_receive, tighten_timer_slack, Applied, Arbiter, JitterStats};
use crate::realtime::{PeriodicTimer, RtTiming};
use crate::signals::*;
use iceoryx2::prelude::{ipc, Service};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What an ECU measured about its own timing, written next to its config at the end.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RtStats {
    pub period_ns: u64,
    pub jitter: JitterStats,
    /// Steps whose active command missed its deadline (plant only).
    pub deadline_misses: Vec<u64>,
    /// (step, controller, u as text: JSON has no NaN) of the first [`MAX_REJECTED`] commands
    /// the plant refused, and how many it refused in all.
    pub rejected: Vec<(u64, u32, String)>,
    pub rejected_count: u64,
    /// Samples for which a receiver's sleep-then-spin gave up and blocked.
    pub blocked_waits: u64,
    /// Plant only: d sent -> picked up by the plant (polled every plant tick).
    pub disturbance_latency: JitterStats,
    /// Timer ECUs: the instant tick 0 was due and the last wake-up, so ticks due by the end
    /// (`(last_wake_ns - t0_ns) / period_ns + 1`) can be checked against ticks executed
    /// (`jitter.wakeups`): equal unless the loop drifted.
    #[serde(default)]
    pub t0_ns: u64,
    #[serde(default)]
    pub last_wake_ns: u64,
}

impl RtStats {
    /// Ticks due from tick 0 up to the last wake-up (0 if the ECU has no timer).
    pub fn ticks_due(&self) -> u64 {
        if self.last_wake_ns == 0 || self.period_ns == 0 {
            return 0;
        }
        self.last_wake_ns.saturating_sub(self.t0_ns) / self.period_ns + 1
    }
}

/// Rejected commands listed one by one in [`RtStats`].
pub const MAX_REJECTED: usize = 100;

/// Keeps the samples of one stream and yields the newest one not later than an instant.
/// Also measures sent -> received of every sample (the latency of a polled link).
struct Newest<T> {
    queue: VecDeque<T>,
    current: Option<T>,
    latency: JitterStats,
}

impl<T: Stamped> Newest<T> {
    fn new() -> Self {
        Self {
            queue: VecDeque::with_capacity(BUFFER),
            current: None,
            latency: JitterStats::preallocated(),
        }
    }

    fn at<S: Service>(
        &mut self,
        rx: &mut Receiver<S, T>,
        not_after: impl Fn(&T) -> bool,
    ) -> Result<Option<T>> {
        while let Some(v) = rx.try_next()? {
            let late = monotonic_ns().saturating_sub(v.sent_ns());
            self.latency.record(late, u64::MAX);
            self.queue.push_back(v);
        }
        while self.queue.front().is_some_and(&not_after) {
            self.current = self.queue.pop_front();
        }
        Ok(self.current)
    }
}

fn started_t0<S: Service>(ecu: &Ecu<S>) -> Result<u64> {
    ecu.t0_ns()
        .filter(|&t| t > 0)
        .ok_or_else(|| BusError::Protocol("START of a realtime run carries no t0".into()))
}

/// The plant's model as the realtime loop sees it.
pub trait RtPlant {
    type Error: std::fmt::Display;
    /// y(k) with the command in effect at t_k and the flags of sample k-1.
    fn output(&mut self, step: u64, applied: &Applied, status: u32) -> PlantOutput;
    /// Integrates one plant period with command `u_pct` and disturbance `d`.
    fn substep(&mut self, u_pct: f64, d: &Disturbance) -> std::result::Result<(), Self::Error>;
    /// The energy ledger at t_k (sent beside y(k) if the link publishes it), `None` for a plant
    /// that keeps none.
    fn energy(&mut self, _step: u64) -> Option<PlantEnergy> {
        None
    }
}

/// The plant's side of a realtime run.
pub struct RtPlantLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    output: Sender<S, PlantOutput>,
    /// The energy ledger beside y(k), if the plant keeps one ([`RtPlantLink::with_energy`]).
    energy: Option<Sender<S, PlantEnergy>>,
    commands: Vec<Receiver<S, Command>>,
    /// Injected controller-to-plant faults: each command is held back from the arbiter until
    /// its simulated arrival (received + delay + jitter), or dropped. Ideal by default.
    delays: Vec<DelayLine<Command>>,
    released: Vec<Option<u64>>,
    disturbance: Receiver<S, Disturbance>,
    wake_controllers: Vec<Waker<S>>,
}

impl<S: Service> RtPlantLink<S> {
    pub fn open(run: &RunId, controllers: usize, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Plant, wait)?;
        let b = &ecu.bus;
        Ok(Self {
            output: b.sender(signal::PLANT_OUTPUT, &DATA_QOS, SEND_GIVE_UP)?,
            energy: None,
            commands: (0..controllers as u32)
                .map(|i| b.receiver(&command_signal(i), &DATA_QOS, BUFFER, 0))
                .collect::<Result<_>>()?,
            delays: (0..controllers)
                .map(|_| DelayLine::new(&LinkFault::default(), Command::default()))
                .collect(),
            released: vec![None; controllers],
            disturbance: b.receiver(signal::DISTURBANCE, &DATA_QOS, BUFFER, 0)?,
            wake_controllers: (0..controllers as u32)
                .map(|i| b.waker(&Role::Controller(i).inbox()))
                .collect::<Result<_>>()?,
            ecu,
        })
    }

    /// Also publishes the plant's energy ledger (`plant_energy`, for the supervisor's audit):
    /// call before the connect barrier, for a plant that keeps a ledger.
    pub fn with_energy(mut self) -> Result<Self> {
        let tx = self
            .ecu
            .bus
            .sender(signal::PLANT_ENERGY, &ENERGY_QOS, SEND_GIVE_UP)?;
        self.energy = Some(tx);
        Ok(self)
    }

    /// The ledger of y(k), after y(k) and its wake-up (nobody on the per-step path reads it).
    fn send_energy<P: RtPlant>(&self, plant: &mut P, k: u64) -> Result<()> {
        if let Some(tx) = &self.energy {
            if let Some(e) = plant.energy(k) {
                tx.send(e)?;
            }
        }
        Ok(())
    }

    /// Injects `fault` on every controller-to-plant link, on top of the real transport
    /// latency (each controller's link draws from its own stream of the fault's seed).
    pub fn set_link_fault(&mut self, fault: &LinkFault) {
        for (i, line) in self.delays.iter_mut().enumerate() {
            let per_link = LinkFault {
                seed: fault.seed.wrapping_add(i as u64),
                ..*fault
            };
            *line = DelayLine::new(&per_link, Command::default());
        }
    }

    fn wake_all(&self) -> Result<()> {
        self.wake_controllers.iter().try_for_each(|w| w.wake())
    }

    fn wake_standbys(&self, active: u32) -> Result<()> {
        self.wake_controllers
            .iter()
            .enumerate()
            .filter(|(i, _)| *i as u32 != active)
            .try_for_each(|(_, w)| w.wake())
    }

    fn offer_all(&mut self, arb: &mut Arbiter) -> Result<()> {
        let links = self.commands.iter_mut().zip(&mut self.delays);
        for ((rx, line), released) in links.zip(&mut self.released) {
            while let Some(c) = rx.try_next()? {
                line.send(c.step, monotonic_ns(), c);
            }
            // The newest command that has (virtually) arrived goes to the arbiter, once.
            let now = monotonic_ns();
            if let (Some(step), c) = line.poll(now) {
                if *released != Some(step) {
                    *released = Some(step);
                    arb.offer(c, now)
                        .map_err(|e| BusError::Protocol(e.to_string()))?;
                }
            }
        }
        Ok(())
    }

    /// Runs `steps` samples on wall-clock time; `schedule` holds the scenario's swaps, swaps
    /// from run control are added as they arrive. Errors: bus, the model's, or the abort policy.
    pub fn run<P: RtPlant>(
        &mut self,
        t: &RtTiming,
        steps: u64,
        mut schedule: Schedule,
        plant: &mut P,
    ) -> Result<RtStats> {
        tighten_timer_slack();
        let t0 = started_t0(&self.ecu)?;
        let per = t.ts_ns / t.plant_period_ns;
        let deadline_ticks = t.deadline_ns.div_ceil(t.plant_period_ns).clamp(1, per);
        let mut timer = PeriodicTimer::new(t0, t.plant_period_ns);
        let mut arb = Arbiter::new(
            t.policy,
            self.commands.len() as u32,
            schedule.active_at(0) as u32,
        );
        let mut dist = Newest::new();
        let mut d = Disturbance::default();
        let mut user_swaps: Vec<u64> = Vec::new();
        let mut stats = RtStats {
            period_ns: t.plant_period_ns,
            ..Default::default()
        };
        for j in 0..=steps * per {
            stats.last_wake_ns = timer.wait(j);
            self.offer_all(&mut arb)?;
            let (k, r) = (j / per, j % per);
            if j >= deadline_ticks && (j - deadline_ticks).is_multiple_of(per) {
                arb.deadline()
                    .map_err(|e| BusError::Protocol(e.to_string()))?;
            }
            if r == 0 {
                self.ecu.service(k)?;
                for (at, to) in self.ecu.take_swaps() {
                    // A swap asked for a past sample takes effect now, at this boundary.
                    let at = at.max(k);
                    schedule.add(at, to as usize);
                    user_swaps.push(at);
                }
                let swap_to = (k > 0 && schedule.active_at(k) != schedule.active_at(k - 1))
                    .then(|| schedule.active_at(k) as u32);
                let status = arb.begin(k, swap_to, user_swaps.contains(&k));
                let last = k == steps;
                let flags = status | if last { plant_status::FINAL } else { 0 };
                let y = plant.output(k, &arb.applied, flags);
                self.output.send(y)?;
                if last {
                    self.wake_all()?;
                    self.send_energy(plant, k)?;
                    break;
                }
                // The active controller polls for y(k); if it gave up (a late plant tick), it
                // blocks and needs this wake-up at once.
                if let Some(w) = self.wake_controllers.get(arb.active() as usize) {
                    w.wake()?;
                }
                self.send_energy(plant, k)?;
            }
            // The command in effect over this tick is the one known at its start.
            let u_pct = arb.applied.u_pct;
            if r == 0 {
                // Woken at once after y(k); every other controller is woken below.
                let active = arb.active();
                if !arb.in_safe_stop() {
                    // Stamp the active command's arrival: the active controller is polling for
                    // y(k), so its answer is due within microseconds.
                    let due = monotonic_ns();
                    let got = spin_receive(
                        due,
                        0,
                        t.bare_spin_ns,
                        t.spin_max_ns,
                        || -> Result<Option<()>> {
                            self.offer_all(&mut arb)?;
                            // Decided, or a failover now waits for a standby: stop polling.
                            Ok((arb.decided() || arb.active() != active).then_some(()))
                        },
                    )?;
                    stats.blocked_waits += u64::from(got.is_none());
                }
                // Only now wake the standby controllers: woken earlier they would
                // preempt the active one or delay the plant (measured: p99 380 us instead of
                // tens of us on 2 CPUs).
                self.wake_standbys(active)?;
            }
            let since_t0 = j * t.plant_period_ns;
            if let Some(v) = dist.at(&mut self.disturbance, |x: &Disturbance| {
                x.step * t.disturbance_period_ns <= since_t0
            })? {
                d = v;
            }
            plant
                .substep(u_pct, &d)
                .map_err(|e| BusError::Protocol(format!("plant at step {k}: {e}")))?;
        }
        stats.jitter = timer.jitter;
        stats.t0_ns = t0;
        stats.disturbance_latency = dist.latency;
        stats.deadline_misses = arb.misses.clone();
        stats.rejected_count = arb.rejected.len() as u64;
        stats.rejected = arb
            .rejected
            .iter()
            .take(MAX_REJECTED)
            .map(|r| (r.step, r.controller, r.u_pct.to_string()))
            .collect();
        Ok(stats)
    }
}

/// A controller's side of a realtime run.
pub struct RtControllerLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    index: u32,
    timing: RtTiming,
    output: Sender<S, Command>,
    plant: Receiver<S, PlantOutput>,
    reference: Receiver<S, Reference>,
    disturbance: Receiver<S, Disturbance>,
    refs: Newest<Reference>,
    dists: Newest<Disturbance>,
    spin: bool,
    pub stats: RtStats,
}

impl<S: Service> RtControllerLink<S> {
    pub fn open(run: &RunId, index: u32, timing: RtTiming, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Controller(index), wait)?;
        let b = &ecu.bus;
        Ok(Self {
            output: b.sender(&command_signal(index), &DATA_QOS, SEND_GIVE_UP)?,
            plant: b.receiver(signal::PLANT_OUTPUT, &DATA_QOS, BUFFER, 0)?,
            reference: b.receiver(signal::REFERENCE, &DATA_QOS, BUFFER, 0)?,
            disturbance: b.receiver(signal::DISTURBANCE, &DATA_QOS, BUFFER, 0)?,
            refs: Newest::new(),
            dists: Newest::new(),
            spin: true,
            stats: RtStats {
                period_ns: timing.ts_ns,
                jitter: JitterStats::preallocated(),
                ..Default::default()
            },
            index,
            timing,
            ecu,
        })
    }

    /// The inputs of the next sample (newest r and d not later than it), `None` after the
    /// plant's final output.
    pub fn next_step(&mut self) -> Result<Option<crate::lockstep::ControllerStepInput>> {
        tighten_timer_slack();
        let t0 = started_t0(&self.ecu)?;
        let k = self.plant.expected();
        let due = t0 + k * self.timing.ts_ns;
        let plant = &mut self.plant;
        let mut poll = || plant.try_next().map(|p| p.map(|p| (p, monotonic_ns())));
        // Under SCHED_FIFO: spin from just before t_k to `bare_spin` past it, then block: the
        // plant notifies this controller right after y(k), so a late y(k) wakes it at once.
        // Sleeping between polls instead quantised the late ones by the sleeps and their timer
        // wake-ups (each 20 to 50 us late on this VM's idle vCPUs). Under SCHED_OTHER it
        // yields between polls up to `spin_max` first: blocked, a time-sharing thread waits for
        // the scheduler's wake-up (measured idle: plant->controller p50 56 us, 11 with yields).
        let t = &self.timing;
        let (margin, bare, spin_max) = if !self.spin {
            (0, 0, 0)
        } else if crate::rt_sched::this_thread_is_realtime() {
            (t.spin_margin_ns, t.bare_spin_ns, t.bare_spin_ns)
        } else {
            (t.spin_margin_ns, t.bare_spin_ns, t.spin_max_ns)
        };
        let first = spin_receive(due, margin, bare, spin_max, &mut poll)?;
        if let Some((_, late)) = first {
            self.stats
                .jitter
                .record(late.saturating_sub(due), self.timing.ts_ns);
        }
        let (y, recv_ns) = match first {
            Some(v) => v,
            None => {
                self.stats.blocked_waits += 1;
                let plant = &mut self.plant;
                self.ecu
                    .wait_for(|| plant.try_next().map(|p| p.map(|p| (p, monotonic_ns()))))?
            }
        };
        if y.status & plant_status::FINAL != 0 {
            return Ok(None);
        }
        // The controller whose command was applied last spins; standbys block.
        self.spin = y.applied_controller == self.index || y.applied_controller == NO_CONTROLLER;
        let t = self.timing;
        let ref_at = |r: &Reference| r.step <= k;
        let dist_at = |d: &Disturbance| d.step * t.disturbance_period_ns <= k * t.ts_ns;
        let (refs, reference) = (&mut self.refs, &mut self.reference);
        let (dists, disturbance) = (&mut self.dists, &mut self.disturbance);
        let mut r = refs.at(reference, ref_at)?;
        let mut d = dists.at(disturbance, dist_at)?;
        if r.is_none() || d.is_none() {
            // Only before the first reference and disturbance ever arrive.
            (r, d) = self.ecu.wait_for(|| {
                Ok(
                    match (refs.at(reference, ref_at)?, dists.at(disturbance, dist_at)?) {
                        (Some(r), Some(d)) => Some((Some(r), Some(d))),
                        _ => None,
                    },
                )
            })?;
        }
        Ok(Some(crate::lockstep::ControllerStepInput {
            plant: y,
            recv_ns,
            reference: r.expect("waited for"),
            disturbance: d.expect("waited for"),
        }))
    }

    /// Sends u(k) (the plant polls; no wake-up on the fast path).
    pub fn send(
        &mut self,
        input: &crate::lockstep::ControllerStepInput,
        mut cmd: Command,
    ) -> Result<()> {
        cmd.step = input.plant.step;
        cmd.controller = self.index;
        cmd.input_recv_ns = input.recv_ns;
        self.output.send(cmd)?;
        self.ecu.service(cmd.step)
    }
}

/// The disturbance ECU's side of a realtime run.
pub struct RtDisturbanceLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    reference: Sender<S, Reference>,
    disturbance: Sender<S, Disturbance>,
}

impl<S: Service> RtDisturbanceLink<S> {
    pub fn open(run: &RunId, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Disturbance, wait)?;
        let b = &ecu.bus;
        Ok(Self {
            reference: b.sender(signal::REFERENCE, &DATA_QOS, SEND_GIVE_UP)?,
            disturbance: b.sender(signal::DISTURBANCE, &DATA_QOS, SEND_GIVE_UP)?,
            ecu,
        })
    }

    /// Publishes r(k) for k < `steps` every Ts and d(m) every disturbance period, each
    /// [`RtTiming::lead_ns`] early; `sample(t_s)` gives (r, d) at an instant.
    pub fn run(
        &mut self,
        t: &RtTiming,
        steps: u64,
        mut sample: impl FnMut(f64) -> (Reference, Disturbance),
    ) -> Result<RtStats> {
        tighten_timer_slack();
        let t0 = started_t0(&self.ecu)?;
        let mut timer = PeriodicTimer::new(t0 - t.lead_ns(), t.ts_ns);
        let every = (t.disturbance_period_ns / t.ts_ns).max(1);
        for k in 0..steps {
            timer.wait(k);
            let t_s = (k * t.ts_ns) as f64 * 1e-9;
            let (mut r, mut d) = sample(t_s);
            r.step = k;
            self.reference.send(r)?;
            if k.is_multiple_of(every) {
                d.step = k / every;
                self.disturbance.send(d)?;
            }
            self.ecu.service(k)?;
        }
        Ok(RtStats {
            period_ns: t.ts_ns,
            jitter: timer.jitter,
            ..Default::default()
        })
    }
}

/// Writes an ECU's [`RtStats`] next to its config (`<config>.stats.json`).
pub fn write_stats(config: &std::path::Path, stats: &RtStats) -> std::io::Result<()> {
    let text = serde_json::to_string(stats).map_err(std::io::Error::other)?;
    std::fs::write(stats_path(config), text)
}

/// Where [`write_stats`] puts an ECU's statistics.
pub fn stats_path(config: &std::path::Path) -> std::path::PathBuf {
    let mut p = config.as_os_str().to_owned();
    p.push(".stats.json");
    p.into()
}

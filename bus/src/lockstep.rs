//! The lockstep protocol: who publishes what, with which QoS, and who waits for whom.
//!
//! Step k (t_k = k Ts):
//! 1. the plant publishes y(k) ([`PlantOutput`], carrying the command applied over the previous
//!    sample and its sender) and wakes every controller;
//! 2. every controller (active and standby) answers [`Command`] k from y(k), r(k), d(k) and
//!    wakes the plant;
//! 3. the plant applies the active controller's u(k) with d(k) over [t_k, t_k+1).
//!
//! Reference and disturbance depend only on time: the disturbance ECU publishes them up to
//! [`AHEAD`] steps ahead of the plant (it observes the plant output; the plant wakes it every
//! [`AHEAD`]/4 steps), so only plant and active controller sit on the per-step path. After its
//! last step the plant publishes y(N) with [`plant_status::FINAL`]. Every ECU then waits for the
//! supervisor's `STOP` (sent once everything is recorded) and exits.
//!
//! Before step 0 every ECU opens its ports, sends a `READY` heartbeat and waits for `START`
//! (the connect barrier): no sample is published before every subscriber exists.

use crate::names::{signal, RunId};
use crate::port::{
    request_termination, Bus, BusError, Inbox, Qos, Receiver, Result, Sender, WaitStrategy, Waker,
};
use crate::signals::*;
use iceoryx2::prelude::{ipc, Service};
use std::time::{Duration, Instant};

/// Most controller instances a run may have.
pub const MAX_CONTROLLERS: usize = 8;
/// Buffer of every data subscriber (samples); a full buffer blocks the publisher.
pub const BUFFER: usize = 4096;
/// How far ahead of the plant the disturbance ECU publishes (< [`BUFFER`]).
pub const AHEAD: u64 = 2048;
/// Heartbeat period of every ECU, also the longest time a wait blocks without looking around.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);
/// A publisher blocked this long on a full buffer gives up (its reader is stuck or dead).
pub const SEND_GIVE_UP: Duration = Duration::from_secs(10);

/// QoS of the data services (reference, disturbance, plant output, commands): no sample lost.
pub const DATA_QOS: Qos = Qos {
    max_publishers: 2,
    max_subscribers: MAX_CONTROLLERS + 4,
    max_nodes: MAX_CONTROLLERS + 6,
    max_buffer: BUFFER,
    history: 0,
    safe_overflow: false,
};

/// QoS of run control (supervisor and a `swap` tool publish, every ECU subscribes).
pub const CONTROL_QOS: Qos = Qos {
    max_publishers: 2,
    max_subscribers: MAX_CONTROLLERS + 4,
    max_nodes: MAX_CONTROLLERS + 6,
    max_buffer: 64,
    history: 0,
    safe_overflow: false,
};

/// QoS of heartbeats: only the newest matter, so an old one may be overwritten.
pub const HEARTBEAT_QOS: Qos = Qos {
    max_publishers: MAX_CONTROLLERS + 4,
    max_subscribers: 2,
    max_nodes: MAX_CONTROLLERS + 6,
    max_buffer: 256,
    history: 0,
    safe_overflow: true,
};

/// QoS of the plant's energy ledger ([`PlantEnergy`]): one writer (the plant), read by the
/// supervisor only (one more subscriber for a monitoring tool); like the data services, no
/// sample is lost (the audit needs the ledger of every recorded row).
pub const ENERGY_QOS: Qos = Qos {
    max_publishers: 1,
    max_subscribers: 2,
    max_nodes: 3,
    max_buffer: BUFFER,
    history: 0,
    safe_overflow: false,
};

/// An ECU of the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    Disturbance,
    Controller(u32),
}

impl Role {
    /// The id in [`Heartbeat::ecu`]: 0 plant, 1 disturbance, 2 + i controller i.
    pub fn id(self) -> u32 {
        match self {
            Role::Plant => 0,
            Role::Disturbance => 1,
            Role::Controller(i) => 2 + i,
        }
    }

    pub fn from_id(id: u32) -> Self {
        match id {
            0 => Role::Plant,
            1 => Role::Disturbance,
            i => Role::Controller(i - 2),
        }
    }

    /// `plant`, `disturbance`, `controller/<i>`: node name and inbox prefix.
    pub fn name(self) -> String {
        match self {
            Role::Plant => "plant".into(),
            Role::Disturbance => "disturbance".into(),
            Role::Controller(i) => format!("controller/{i}"),
        }
    }

    /// Service name of this ECU's inbox event.
    pub fn inbox(self) -> String {
        format!("{}/inbox", self.name())
    }
}

/// Service name of controller `i`'s commands.
pub fn command_signal(i: u32) -> String {
    format!("{}/{i}", signal::COMMAND)
}

/// What every ECU process has: its node, inbox, run control and heartbeat.
pub struct Ecu<S: Service = ipc::Service> {
    pub bus: Bus<S>,
    inbox: Inbox<S>,
    control: Receiver<S, RunControl>,
    heartbeat: Sender<S, Heartbeat>,
    role: Role,
    parent: libc::pid_t,
    last_beat: Instant,
    step: u64,
    swaps: Vec<(u64, u32)>,
    t0_ns: Option<u64>,
}

/// Polls run control; a STOP ends every wait. A START's argument (the realtime t0) goes to `t0`.
fn poll_control<S: Service>(
    control: &mut Receiver<S, RunControl>,
    swaps: &mut Vec<(u64, u32)>,
    t0: &mut Option<u64>,
) -> Result<bool> {
    let mut started = false;
    while let Some(c) = control.try_next()? {
        match c.kind {
            run_control::START => {
                started = true;
                *t0 = Some(c.swap_at_step);
            }
            run_control::STOP => return Err(BusError::Stopped),
            run_control::SWAP => swaps.push((c.swap_at_step, c.active_controller)),
            k => return Err(BusError::Protocol(format!("unknown run control kind {k}"))),
        }
    }
    Ok(started)
}

fn beat<S: Service>(hb: &Sender<S, Heartbeat>, role: Role, step: u64, state: u32) -> Result<()> {
    hb.send(Heartbeat {
        step,
        ecu: role.id(),
        pid: std::process::id(),
        state,
        ..Default::default()
    })
    .map(|_| ())
}

impl<S: Service> Ecu<S> {
    /// Opens the node `cosim/<run>/<role>` and the ports every ECU has.
    pub fn open(run: &RunId, role: Role, wait: WaitStrategy) -> Result<Self> {
        let bus = Bus::<S>::new(run, &role.name())?;
        let inbox = bus.inbox(&role.inbox(), wait)?;
        let control =
            bus.unchecked_receiver(signal::RUN_CONTROL, &CONTROL_QOS, CONTROL_QOS.max_buffer)?;
        let heartbeat = bus.sender(signal::HEARTBEAT, &HEARTBEAT_QOS, SEND_GIVE_UP)?;
        Ok(Self {
            bus,
            inbox,
            control,
            heartbeat,
            role,
            // SAFETY: getppid has no preconditions.
            parent: unsafe { libc::getppid() },
            last_beat: Instant::now(),
            step: 0,
            swaps: Vec::new(),
            t0_ns: None,
        })
    }

    /// The instant of step 0 given with START (realtime runs), once started.
    pub fn t0_ns(&self) -> Option<u64> {
        self.t0_ns
    }

    /// Realtime: reads run control now and sends a heartbeat when one is due (call once per
    /// period; a STOP is `Err(Stopped)`).
    pub fn service(&mut self, step: u64) -> Result<()> {
        self.step = step;
        poll_control(&mut self.control, &mut self.swaps, &mut self.t0_ns)?;
        // SAFETY: getppid has no preconditions.
        if unsafe { libc::getppid() } != self.parent || crate::port::termination_requested() {
            request_termination();
            return Err(BusError::Terminated);
        }
        if self.last_beat.elapsed() >= HEARTBEAT_PERIOD {
            self.last_beat = Instant::now();
            beat(&self.heartbeat, self.role, step, ecu_state::RUNNING)?;
        }
        Ok(())
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The connect barrier: announces READY, then waits for START.
    pub fn ready(&mut self, timeout: Duration) -> Result<()> {
        // Across hosts, READY also means every remote reader has subscribed.
        #[cfg(feature = "hosts")]
        crate::net::wait_connected(self.bus.run(), timeout)?;
        beat(&self.heartbeat, self.role, 0, ecu_state::READY)?;
        let deadline = Instant::now() + timeout;
        let Self {
            inbox,
            control,
            swaps,
            heartbeat,
            role,
            t0_ns,
            ..
        } = self;
        let role = *role;
        inbox.wait_for(
            || Ok(poll_control(control, swaps, t0_ns)?.then_some(())),
            HEARTBEAT_PERIOD,
            || {
                beat(heartbeat, role, 0, ecu_state::READY)?;
                if Instant::now() > deadline {
                    return Err(BusError::Timeout(
                        timeout,
                        "START from the supervisor".into(),
                    ));
                }
                Ok(())
            },
        )
    }

    /// Waits until `poll` yields, watching run control, the parent and the heartbeat clock.
    pub fn wait_for<T>(&mut self, mut poll: impl FnMut() -> Result<Option<T>>) -> Result<T> {
        let Self {
            inbox,
            control,
            swaps,
            heartbeat,
            role,
            parent,
            last_beat,
            step,
            t0_ns,
            ..
        } = self;
        let (role, step, parent) = (*role, *step, *parent);
        // Run control is read when a wake-up brings no data (a STOP or START wakes us with
        // nothing else) and every 64 steps in `progress`, not on the per-step fast path.
        inbox.wait_for(&mut poll, HEARTBEAT_PERIOD, || {
            poll_control(control, swaps, t0_ns)?;
            // SAFETY: getppid has no preconditions.
            if unsafe { libc::getppid() } != parent {
                request_termination();
                return Err(BusError::Terminated);
            }
            if last_beat.elapsed() >= HEARTBEAT_PERIOD {
                *last_beat = Instant::now();
                beat(heartbeat, role, step, ecu_state::RUNNING)?;
            }
            Ok(())
        })
    }

    /// Records progress; every 64 steps reads run control (so a SWAP must name a step at least
    /// 64 steps ahead) and sends a heartbeat when one is due. Cheap to call every step.
    pub fn progress(&mut self, step: u64) -> Result<()> {
        self.step = step;
        if step & 63 != 0 {
            return Ok(());
        }
        poll_control(&mut self.control, &mut self.swaps, &mut self.t0_ns)?;
        if self.last_beat.elapsed() >= HEARTBEAT_PERIOD {
            self.last_beat = Instant::now();
            beat(&self.heartbeat, self.role, step, ecu_state::RUNNING)?;
        }
        Ok(())
    }

    /// After the last step: announces DONE and waits for the supervisor's STOP.
    pub fn linger(&mut self) -> Result<()> {
        beat(&self.heartbeat, self.role, self.step, ecu_state::DONE)?;
        match self.wait_for(|| Ok(None::<()>)) {
            Err(BusError::Stopped) => Ok(()),
            Err(e) => Err(e),
            Ok(()) => unreachable!(),
        }
    }

    /// Swaps received on run control, (step, controller), in arrival order.
    pub fn take_swaps(&mut self) -> Vec<(u64, u32)> {
        std::mem::take(&mut self.swaps)
    }
}

/// The plant's side: publishes y(k), takes the active command and d(k).
pub struct PlantLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    output: Sender<S, PlantOutput>,
    /// The energy ledger beside y(k), if the plant keeps one ([`PlantLink::with_energy`]).
    energy: Option<Sender<S, PlantEnergy>>,
    commands: Vec<Receiver<S, Command>>,
    latest: Vec<Option<(Command, u64)>>,
    disturbance: Receiver<S, Disturbance>,
    wake_controllers: Vec<Waker<S>>,
    wake_disturbance: Waker<S>,
}

/// What the plant applies over [t_k, t_k+1).
#[derive(Debug, Clone, Copy)]
pub struct PlantStepInput {
    pub command: Command,
    /// When the command arrived (CLOCK_MONOTONIC ns).
    pub command_recv_ns: u64,
    pub disturbance: Disturbance,
}

impl<S: Service> PlantLink<S> {
    pub fn open(run: &RunId, controllers: usize, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Plant, wait)?;
        let b = &ecu.bus;
        let output = b.sender(signal::PLANT_OUTPUT, &DATA_QOS, SEND_GIVE_UP)?;
        let commands = (0..controllers as u32)
            .map(|i| b.receiver(&command_signal(i), &DATA_QOS, BUFFER, 0))
            .collect::<Result<Vec<_>>>()?;
        let disturbance = b.receiver(signal::DISTURBANCE, &DATA_QOS, BUFFER, 0)?;
        let wake_controllers = (0..controllers as u32)
            .map(|i| b.waker(&Role::Controller(i).inbox()))
            .collect::<Result<Vec<_>>>()?;
        let wake_disturbance = b.waker(&Role::Disturbance.inbox())?;
        Ok(Self {
            ecu,
            output,
            energy: None,
            latest: vec![None; commands.len()],
            commands,
            disturbance,
            wake_controllers,
            wake_disturbance,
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

    /// Publishes y(k) and wakes the controllers (and, every AHEAD/4 steps, the disturbance ECU);
    /// then the ledger of t_k, if this plant publishes one (nobody on the per-step path reads
    /// it, so it goes after the wake-ups).
    pub fn publish(&mut self, y: PlantOutput, energy: Option<PlantEnergy>) -> Result<()> {
        let step = y.step;
        self.output.send(y)?;
        for w in &self.wake_controllers {
            w.wake()?;
        }
        if let (Some(tx), Some(e)) = (&self.energy, energy) {
            tx.send(e)?;
        }
        // AHEAD is a power of two.
        if step & (AHEAD / 4 - 1) == 0 || y.status & plant_status::FINAL != 0 {
            self.wake_disturbance.wake()?;
        }
        self.ecu.progress(step)
    }

    /// Waits for controller `active`'s command of `step` and for d(step); drains the others.
    pub fn inputs(&mut self, step: u64, active: usize) -> Result<PlantStepInput> {
        if active >= self.commands.len() {
            return Err(BusError::Protocol(format!(
                "active controller {active} does not exist ({} controllers)",
                self.commands.len()
            )));
        }
        let Self {
            ecu,
            commands,
            latest,
            disturbance,
            ..
        } = self;
        let mut d = None;
        ecu.wait_for(|| {
            for (i, rx) in commands.iter_mut().enumerate() {
                // Standby commands are only drained; the active one is read up to `step`.
                while latest[i].is_none_or(|(c, _)| c.step < step) {
                    match rx.try_next()? {
                        Some(c) => latest[i] = Some((c, monotonic_ns())),
                        None => break,
                    }
                }
            }
            if d.is_none() {
                d = disturbance.try_next()?;
            }
            Ok(match (latest[active], d) {
                (Some((c, recv)), Some(dist)) if c.step == step => Some(PlantStepInput {
                    command: c,
                    command_recv_ns: recv,
                    disturbance: dist,
                }),
                _ => None,
            })
        })
    }
}

/// A controller's side: takes y(k), r(k), d(k), answers u(k).
pub struct ControllerLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    index: u32,
    output: Sender<S, Command>,
    plant: Receiver<S, PlantOutput>,
    reference: Receiver<S, Reference>,
    disturbance: Receiver<S, Disturbance>,
    wake_plant: Waker<S>,
}

/// What a controller reads at step k.
#[derive(Debug, Clone, Copy)]
pub struct ControllerStepInput {
    pub plant: PlantOutput,
    pub recv_ns: u64,
    pub reference: Reference,
    pub disturbance: Disturbance,
}

impl<S: Service> ControllerLink<S> {
    pub fn open(run: &RunId, index: u32, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Controller(index), wait)?;
        let b = &ecu.bus;
        Ok(Self {
            output: b.sender(&command_signal(index), &DATA_QOS, SEND_GIVE_UP)?,
            plant: b.receiver(signal::PLANT_OUTPUT, &DATA_QOS, BUFFER, 0)?,
            reference: b.receiver(signal::REFERENCE, &DATA_QOS, BUFFER, 0)?,
            disturbance: b.receiver(signal::DISTURBANCE, &DATA_QOS, BUFFER, 0)?,
            wake_plant: b.waker(&Role::Plant.inbox())?,
            index,
            ecu,
        })
    }

    /// The inputs of the next step, or `None` after the plant's final output.
    pub fn next_step(&mut self) -> Result<Option<ControllerStepInput>> {
        let Self {
            ecu,
            plant,
            reference,
            disturbance,
            ..
        } = self;
        let (mut y, mut r, mut d) = (None, None, None);
        ecu.wait_for(|| {
            if y.is_none() {
                y = plant.try_next()?.map(|p| (p, monotonic_ns()));
            }
            if let Some((p, _)) = y {
                if p.status & plant_status::FINAL != 0 {
                    return Ok(Some(None));
                }
            }
            if r.is_none() {
                r = reference.try_next()?;
            }
            if d.is_none() {
                d = disturbance.try_next()?;
            }
            Ok(match (y, r, d) {
                (Some((plant, recv_ns)), Some(reference), Some(disturbance)) => {
                    Some(Some(ControllerStepInput {
                        plant,
                        recv_ns,
                        reference,
                        disturbance,
                    }))
                }
                _ => None,
            })
        })
    }

    /// Sends u(k) (`controller` and `input_recv_ns` are filled in) and wakes the plant.
    pub fn send(&mut self, input: &ControllerStepInput, mut cmd: Command) -> Result<()> {
        cmd.step = input.plant.step;
        cmd.controller = self.index;
        cmd.input_recv_ns = input.recv_ns;
        self.output.send(cmd)?;
        self.wake_plant.wake()?;
        self.ecu.progress(cmd.step)
    }
}

/// The disturbance ECU's side: publishes r(k), d(k) ahead of the plant.
pub struct DisturbanceLink<S: Service = ipc::Service> {
    pub ecu: Ecu<S>,
    reference: Sender<S, Reference>,
    disturbance: Sender<S, Disturbance>,
    plant: Receiver<S, PlantOutput>,
    wakers: Vec<Waker<S>>,
    plant_step: Option<u64>,
    finished: bool,
}

impl<S: Service> DisturbanceLink<S> {
    pub fn open(run: &RunId, controllers: usize, wait: WaitStrategy) -> Result<Self> {
        let ecu = Ecu::<S>::open(run, Role::Disturbance, wait)?;
        let b = &ecu.bus;
        let mut wakers = vec![b.waker(&Role::Plant.inbox())?];
        for i in 0..controllers as u32 {
            wakers.push(b.waker(&Role::Controller(i).inbox())?);
        }
        Ok(Self {
            // A window's samples cross hosts together, flushed before its wake-up.
            reference: b
                .sender(signal::REFERENCE, &DATA_QOS, SEND_GIVE_UP)?
                .hold_remote(),
            disturbance: b
                .sender(signal::DISTURBANCE, &DATA_QOS, SEND_GIVE_UP)?
                .hold_remote(),
            plant: b.receiver(signal::PLANT_OUTPUT, &DATA_QOS, BUFFER, 0)?,
            wakers,
            plant_step: None,
            finished: false,
            ecu,
        })
    }

    /// Steps that may be published now, given that `next` is the first unpublished one; waits
    /// while the plant is [`AHEAD`] steps behind. `None` once the plant's final output arrived.
    pub fn window(&mut self, next: u64, steps: u64) -> Result<Option<std::ops::Range<u64>>> {
        let Self {
            ecu,
            plant,
            plant_step,
            finished,
            ..
        } = self;
        ecu.wait_for(|| {
            while let Some(p) = plant.try_next()? {
                *plant_step = Some(p.step);
                *finished |= p.status & plant_status::FINAL != 0;
            }
            if *finished {
                return Ok(Some(None));
            }
            let end = plant_step.map_or(AHEAD, |p| p + AHEAD).min(steps);
            Ok((next < end).then_some(Some(next..end)))
        })
    }

    pub fn publish(&mut self, r: Reference, d: Disturbance) -> Result<()> {
        self.reference.send(r)?;
        self.disturbance.send(d)?;
        self.ecu.progress(r.step)
    }

    /// Puts the batch to other hosts and wakes plant and controllers.
    pub fn wake(&self) -> Result<()> {
        self.reference.flush()?;
        self.disturbance.flush()?;
        self.wakers.iter().try_for_each(|w| w.wake())
    }
}

/// Which controller is active at each step: the scenario's schedule plus swaps received at run
/// time (same rule as the in-process loop: the last swap with `step <= k` wins).
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    initial: usize,
    swaps: Vec<(u64, usize)>,
}

impl Schedule {
    pub fn new(initial: usize, mut swaps: Vec<(u64, usize)>) -> Self {
        swaps.sort_by_key(|s| s.0);
        Self { initial, swaps }
    }

    pub fn add(&mut self, step: u64, to: usize) {
        self.swaps.push((step, to));
        self.swaps.sort_by_key(|s| s.0);
    }

    pub fn active_at(&self, step: u64) -> usize {
        self.swaps
            .iter()
            .take_while(|s| s.0 <= step)
            .last()
            .map_or(self.initial, |s| s.1)
    }
}

//! Typed ports over iceoryx2: a [`Bus`] (one node per process, run-namespaced services with
//! explicit QoS), [`Sender`] / [`Receiver`] for samples with step checking, and an [`Inbox`] /
//! [`Waker`] event pair for blocking waits.
//!
//! Every port is generic over the iceoryx2 service type `S` (`ipc::Service` by default), so the
//! benchmark can compare event mechanisms without touching the protocol.

use crate::names::RunId;
use crate::signals::{monotonic_ns, Stamped};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Transport errors. A step error means a sample was rejected, never used.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("iceoryx2 {what} `{name}`: {detail}")]
    Iceoryx {
        what: &'static str,
        name: String,
        detail: String,
    },
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("stopped by the supervisor")]
    Stopped,
    #[error("termination requested (SIGTERM, or the supervisor is gone)")]
    Terminated,
    #[error("timed out after {0:?} waiting for {1}")]
    Timeout(Duration, String),
    #[error("{0}")]
    Protocol(String),
}

pub type Result<T> = std::result::Result<T, BusError>;

fn ice(what: &'static str, name: &str, e: impl std::fmt::Debug) -> BusError {
    BusError::Iceoryx {
        what,
        name: name.to_string(),
        detail: format!("{e:?}"),
    }
}

/// iceoryx2's default root directory (`global.root-path` of its config).
pub const ICEORYX_ROOT: &str = "/tmp/iceoryx2/";

/// Adds why iceoryx2 may have refused this user to `e`: its root directory belongs to another
/// user, who ran first on this host (iceoryx2 itself says only `InternalError`).
fn with_root_hint(e: BusError, root: &Path) -> BusError {
    match (e, foreign_root_hint(root)) {
        (BusError::Iceoryx { what, name, detail }, Some(hint)) => BusError::Iceoryx {
            what,
            name,
            detail: format!("{detail}; {hint}"),
        },
        (e, _) => e,
    }
}

/// `Some(explanation)` if `root` exists and belongs to another user than this process's.
pub fn foreign_root_hint(root: &Path) -> Option<String> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::symlink_metadata(root).ok()?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    (m.uid() != me).then(|| {
        format!(
            "{} belongs to uid {} (mode {:04o}), not to this user (uid {me}): another user's iceoryx2 ran on this host first; give each user an iceoryx2 config with a `root-path` and `prefix` of their own (docs/reliability.md, \"Several users on one host\")",
            root.display(),
            m.uid(),
            m.mode() & 0o7777
        )
    })
}

/// What is wrong with a sample's step.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StepError {
    #[error("`{service}`: expected step {expected}, got {got} ({} sample(s) missing)", got - expected)]
    Gap {
        service: String,
        expected: u64,
        got: u64,
    },
    #[error("`{service}`: expected step {expected}, got {got} again (duplicate)")]
    Duplicate {
        service: String,
        expected: u64,
        got: u64,
    },
    #[error("`{service}`: expected step {expected}, got {got} from the past (stale)")]
    Stale {
        service: String,
        expected: u64,
        got: u64,
    },
}

/// Classifies `got` against `expected`: `Ok` only for the expected step.
pub fn check_step(service: &str, expected: u64, got: u64) -> std::result::Result<(), StepError> {
    let service = service.to_string();
    match got {
        g if g == expected => Ok(()),
        g if g > expected => Err(StepError::Gap {
            service,
            expected,
            got,
        }),
        g if g + 1 == expected => Err(StepError::Duplicate {
            service,
            expected,
            got,
        }),
        _ => Err(StepError::Stale {
            service,
            expected,
            got,
        }),
    }
}

/// Quality of service of a publish-subscribe service, always set explicitly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
    /// Largest subscriber buffer (samples) the service allows.
    pub max_buffer: usize,
    pub history: usize,
    /// Off wherever losing a sample is wrong: a full buffer then blocks the publisher.
    pub safe_overflow: bool,
}

/// Set by SIGTERM (see [`install_termination_handler`]) or when the parent died.
static TERMINATE: AtomicBool = AtomicBool::new(false);

/// True once termination was requested; checked in every wait.
pub fn termination_requested() -> bool {
    TERMINATE.load(Ordering::Relaxed)
}

pub fn request_termination() {
    TERMINATE.store(true, Ordering::Relaxed);
}

extern "C" fn on_sigterm(_: libc::c_int) {
    TERMINATE.store(true, Ordering::Relaxed);
}

/// Makes SIGTERM and SIGINT set the termination flag (without SA_RESTART, so a blocking wait
/// returns early) instead of killing the process, so an ECU can drop its ports cleanly.
pub fn install_termination_handler() {
    // SAFETY: installing an async-signal-safe handler (one atomic store) with a zeroed sigaction.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_sigterm as *const () as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
    }
}

/// Quiets iceoryx2's own logging (it would print to stderr on every expected disconnect).
pub fn quiet_iceoryx_log() {
    set_log_level(LogLevel::Fatal);
}

/// One iceoryx2 node of one run: the factory of every port of a process.
pub struct Bus<S: Service = ipc::Service> {
    node: Node<S>,
    run: RunId,
    /// The signals of this run that cross hosts, if it spans several (`crate::net`).
    #[cfg(feature = "hosts")]
    net: Option<std::sync::Arc<crate::net::Net>>,
    /// Wakes this process's inbox when a sample arrives from another host.
    #[cfg(feature = "hosts")]
    net_wake: std::cell::RefCell<Option<std::sync::Arc<crate::net::InboxWake>>>,
}

impl<S: Service> Bus<S> {
    /// Creates the node `cosim/<run-id>/<role>`; signal handling stays with us.
    pub fn new(run: &RunId, role: &str) -> Result<Self> {
        let name = run.service(role);
        let node_name = NodeName::new(&name).map_err(|e| ice("node name", &name, e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| with_root_hint(ice("node", &name, e), Path::new(ICEORYX_ROOT)))?;
        Ok(Self {
            node,
            run: run.clone(),
            #[cfg(feature = "hosts")]
            net: crate::net::current(run),
            #[cfg(feature = "hosts")]
            net_wake: std::cell::RefCell::new(None),
        })
    }

    pub fn run(&self) -> &RunId {
        &self.run
    }

    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    fn service_name(&self, signal: &str) -> Result<(String, ServiceName)> {
        let name = self.run.service(signal);
        let sn = ServiceName::new(&name).map_err(|e| ice("service name", &name, e))?;
        Ok((name, sn))
    }

    fn pubsub<T: Stamped>(
        &self,
        signal: &str,
        qos: &Qos,
    ) -> Result<(
        String,
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>,
    )> {
        let (name, sn) = self.service_name(signal)?;
        let f = self
            .node
            .service_builder(&sn)
            .publish_subscribe::<T>()
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .subscriber_max_buffer_size(qos.max_buffer)
            .history_size(qos.history)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(qos.safe_overflow)
            .open_or_create()
            .map_err(|e| ice("service", &name, e))?;
        Ok((name, f))
    }

    /// A publisher of `signal`. A full subscriber buffer blocks the send (backpressure) until the
    /// subscriber reads, termination is requested, or `give_up` passes (a stuck subscriber).
    pub fn sender<T: Stamped>(
        &self,
        signal: &str,
        qos: &Qos,
        give_up: Duration,
    ) -> Result<Sender<S, T>> {
        let (name, f) = self.pubsub::<T>(signal, qos)?;
        let publisher = f
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                if termination_requested() || info.elapsed_time > give_up {
                    BackpressureAction::DiscardDataAndFail
                } else {
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(|e| ice("publisher", &name, e))?;
        Ok(Sender {
            publisher,
            name,
            #[cfg(feature = "hosts")]
            net: match &self.net {
                Some(n) => n.publishers(signal)?,
                None => Vec::new(),
            },
            #[cfg(feature = "hosts")]
            held: None,
        })
    }

    /// A subscriber of `signal` with `buffer` samples, expecting `first_step` first.
    pub fn receiver<T: Stamped>(
        &self,
        signal: &str,
        qos: &Qos,
        buffer: usize,
        first_step: u64,
    ) -> Result<Receiver<S, T>> {
        let (name, f) = self.pubsub::<T>(signal, qos)?;
        #[cfg(feature = "hosts")]
        let (net, local) = match self.net.as_ref().filter(|n| n.receives_remote(signal)) {
            Some(n) => {
                let wake = self.net_wake.borrow().clone();
                // Heartbeats come from every host; any other signal has one writer.
                let local = n.placement.writer_of(signal).is_none();
                (Some(n.subscriber::<T>(signal, buffer, wake)?), local)
            }
            None => (None, true),
        };
        #[cfg(not(feature = "hosts"))]
        let local = true;
        let subscriber = if local {
            Some(
                f.subscriber_builder()
                    .buffer_size(buffer)
                    .create()
                    .map_err(|e| ice("subscriber", &name, e))?,
            )
        } else {
            None
        };
        Ok(Receiver {
            subscriber,
            #[cfg(feature = "hosts")]
            net,
            name,
            expected: first_step,
            checked: true,
        })
    }

    /// A subscriber that does not check steps: for signals with several publishers
    /// (heartbeats, run control seen by a monitor).
    pub fn unchecked_receiver<T: Stamped>(
        &self,
        signal: &str,
        qos: &Qos,
        buffer: usize,
    ) -> Result<Receiver<S, T>> {
        let mut r = self.receiver(signal, qos, buffer, 0)?;
        r.checked = false;
        Ok(r)
    }

    fn event(
        &self,
        signal: &str,
    ) -> Result<(
        String,
        iceoryx2::service::port_factory::event::PortFactory<S>,
    )> {
        let (name, sn) = self.service_name(signal)?;
        let f = self
            .node
            .service_builder(&sn)
            .event()
            .max_notifiers(16)
            .max_listeners(2)
            .max_nodes(20)
            .event_id_max_value(WAKE_EVENT_MAX)
            .open_or_create()
            .map_err(|e| ice("event service", &name, e))?;
        Ok((name, f))
    }

    /// The inbox of this process: one event every peer notifies after publishing to it.
    pub fn inbox(&self, signal: &str, wait: WaitStrategy) -> Result<Inbox<S>> {
        let (name, f) = self.event(signal)?;
        let listener = f
            .listener_builder()
            .create()
            .map_err(|e| ice("listener", &name, e))?;
        #[cfg(feature = "hosts")]
        if self.net.is_some() {
            *self.net_wake.borrow_mut() = Some(crate::net::InboxWake::open(&self.run, signal)?);
        }
        Ok(Inbox {
            listener,
            name,
            wait,
        })
    }

    /// A notifier of another process's inbox.
    pub fn waker(&self, signal: &str) -> Result<Waker<S>> {
        #[cfg(feature = "hosts")]
        if let Some(n) = &self.net {
            // An inbox on another host is woken there, by the subscriber that queued the sample.
            let owner = signal.strip_suffix("/inbox").unwrap_or(signal);
            if n.placement.host_of(owner) != n.placement.here {
                return Ok(Waker {
                    notifier: None,
                    name: self.run.service(signal),
                });
            }
        }
        let (name, f) = self.event(signal)?;
        let notifier = f
            .notifier_builder()
            .create()
            .map_err(|e| ice("notifier", &name, e))?;
        Ok(Waker {
            notifier: Some(notifier),
            name,
        })
    }

    /// Removes the resources of dead nodes (any run), returns how many were removed.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// Event ids used on inboxes (the id says nothing; a wake only means "look again").
pub const WAKE_EVENT_MAX: usize = 1;

/// Publishes samples, stamping `sent_ns`.
pub struct Sender<S: Service, T: Stamped> {
    publisher: Publisher<S, T, ()>,
    name: String,
    /// Towards the other hosts that read this signal.
    #[cfg(feature = "hosts")]
    net: Vec<std::sync::Arc<zenoh::pubsub::Publisher<'static>>>,
    /// With [`Sender::hold_remote`]: the samples not yet put to other hosts.
    #[cfg(feature = "hosts")]
    held: Option<std::cell::RefCell<Vec<T>>>,
}

impl<S: Service, T: Stamped> Sender<S, T> {
    /// Stamps `sent_ns` and sends; returns the stamped sample.
    pub fn send(&self, mut value: T) -> Result<T> {
        value.set_sent_ns(monotonic_ns());
        self.publisher
            .send_copy(value)
            .map_err(|e| ice("send on", &self.name, e))?;
        #[cfg(feature = "hosts")]
        match &self.held {
            Some(held) if !self.net.is_empty() => {
                let full = {
                    let mut held = held.borrow_mut();
                    held.push(value);
                    held.len() >= crate::net::samples_per_put::<T>()
                };
                if full {
                    self.flush()?;
                }
            }
            _ => crate::net::put_all(&self.net, &value)?,
        }
        Ok(value)
    }

    /// For samples published ahead of need and followed by a wake-up (the lockstep
    /// disturbance ECU's window): their copies for other hosts are held and put together, many
    /// to a message, by [`Sender::flush`], which must run before the wake-up. Local readers
    /// see every sample at once as before.
    pub fn hold_remote(self) -> Self {
        #[cfg(feature = "hosts")]
        return Self {
            held: Some(std::cell::RefCell::new(Vec::new())),
            ..self
        };
        #[cfg(not(feature = "hosts"))]
        self
    }

    /// Puts the held samples to the other hosts (see [`Sender::hold_remote`]).
    pub fn flush(&self) -> Result<()> {
        #[cfg(feature = "hosts")]
        if let Some(held) = &self.held {
            let samples = std::mem::take(&mut *held.borrow_mut());
            crate::net::put_many(&self.net, &samples)?;
        }
        Ok(())
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Receives samples in step order; anything else is a [`StepError`].
pub struct Receiver<S: Service, T: Stamped> {
    /// Samples written on this host (none for a signal whose writer is on another host).
    subscriber: Option<Subscriber<S, T, ()>>,
    /// Samples written on other hosts.
    #[cfg(feature = "hosts")]
    net: Option<crate::net::NetRx<T>>,
    name: String,
    expected: u64,
    checked: bool,
}

impl<S: Service, T: Stamped> Receiver<S, T> {
    /// The next sample if one is buffered. It must carry the expected step.
    pub fn try_next(&mut self) -> Result<Option<T>> {
        let Some(value) = self.next_unchecked()? else {
            return Ok(None);
        };
        if self.checked {
            check_step(&self.name, self.expected, value.step())?;
            self.expected += 1;
        }
        Ok(Some(value))
    }

    fn next_unchecked(&mut self) -> Result<Option<T>> {
        if let Some(sub) = &self.subscriber {
            if let Some(sample) = sub
                .receive()
                .map_err(|e| ice("receive on", &self.name, e))?
            {
                return Ok(Some(*sample.payload()));
            }
        }
        #[cfg(feature = "hosts")]
        if let Some(net) = &self.net {
            return net.try_next();
        }
        Ok(None)
    }

    /// The step the next sample must carry.
    pub fn expected(&self) -> u64 {
        self.expected
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

/// How a process waits for its next input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block in the kernel right away.
    Block,
    /// Poll for this long, then block.
    SpinThenBlock(Duration),
}

impl WaitStrategy {
    /// `block` or `spin:<us>` (e.g. `spin:20`).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "block" => Some(Self::Block),
            _ => s
                .strip_prefix("spin:")
                .and_then(|us| us.parse::<u64>().ok())
                .map(|us| Self::SpinThenBlock(Duration::from_micros(us))),
        }
    }
}

impl std::fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Block => f.write_str("block"),
            Self::SpinThenBlock(d) => write!(f, "spin:{}", d.as_micros()),
        }
    }
}

/// The listening side of a process's wake-up event.
pub struct Inbox<S: Service> {
    listener: Listener<S>,
    name: String,
    wait: WaitStrategy,
}

impl<S: Service> Inbox<S> {
    /// Calls `poll` until it yields a value: first at once, then spinning (if the strategy
    /// says so), then blocking on the event. Every `tick` (at most) `on_tick` runs, e.g. to send
    /// a heartbeat or notice a dead parent; termination ends the wait.
    pub fn wait_for<T>(
        &self,
        mut poll: impl FnMut() -> Result<Option<T>>,
        tick: Duration,
        mut on_tick: impl FnMut() -> Result<()>,
    ) -> Result<T> {
        if let Some(v) = poll()? {
            return Ok(v);
        }
        if let WaitStrategy::SpinThenBlock(spin) = self.wait {
            let start = Instant::now();
            while start.elapsed() < spin {
                std::hint::spin_loop();
                if let Some(v) = poll()? {
                    return Ok(v);
                }
            }
        }
        loop {
            if termination_requested() {
                return Err(BusError::Terminated);
            }
            match self.listener.timed_wait(|_| {}, tick) {
                Ok(_) => {}
                // A signal interrupted the wait: look at the flag above.
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ice("wait on", &self.name, e)),
            }
            if let Some(v) = poll()? {
                return Ok(v);
            }
            on_tick()?;
        }
    }

    /// Consumes pending notifications without blocking.
    pub fn drain(&self) -> Result<()> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| ice("wait on", &self.name, e))
    }

    pub fn strategy(&self) -> WaitStrategy {
        self.wait
    }
}

/// The notifying side: wakes one process's [`Inbox`].
pub struct Waker<S: Service> {
    /// `None` for an inbox on another host (woken there when the sample arrives).
    notifier: Option<Notifier<S>>,
    name: String,
}

impl<S: Service> Waker<S> {
    pub fn wake(&self) -> Result<()> {
        let Some(n) = &self.notifier else {
            return Ok(());
        };
        n.notify()
            .map(|_| ())
            .map_err(|e| ice("notify", &self.name, e))
    }
}

/// Names (`cosim/<run>/...`) of the live and dead nodes of `run` on this host.
pub fn nodes_of_run<S: Service>(run: &RunId) -> Vec<(String, bool)> {
    let prefix = run.service("");
    let mut found = Vec::new();
    let _ = Node::<S>::list(Config::global_config(), |state| {
        let (details, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => (None, false),
        };
        if let Some(d) = details {
            let name = d.name().to_string();
            if name.starts_with(&prefix) {
                found.push((name, alive));
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Removes the stale resources of every dead node of `run`; returns how many were removed.
pub fn cleanup_dead_nodes_of_run<S: Service>(run: &RunId) -> usize {
    cleanup_dead_nodes_named::<S>(&run.service(""))
}

/// Removes the stale resources of every dead node of any run (`cosim/...`): what ECUs killed
/// with nobody left to clean up after them (their supervisor or agent killed too) left behind.
pub fn cleanup_dead_nodes_of_all_runs<S: Service>() -> usize {
    cleanup_dead_nodes_named::<S>("cosim/")
}

fn cleanup_dead_nodes_named<S: Service>(prefix: &str) -> usize {
    let mut dead = Vec::new();
    let _ = Node::<S>::list(Config::global_config(), |state| {
        if let NodeState::Dead(v) = state {
            if v.details()
                .as_ref()
                .is_some_and(|d| d.name().to_string().starts_with(prefix))
            {
                dead.push(v);
            }
        }
        CallbackProgression::Continue
    });
    dead.into_iter()
        .map(|v| v.blocking_remove_stale_resources(Duration::from_millis(500)))
        .filter(|r| r.is_ok())
        .count()
}

/// Names of the services of `run` that still exist on this host.
pub fn services_of_run<S: Service>(run: &RunId) -> Vec<String> {
    let prefix = run.service("");
    let mut found = Vec::new();
    let _ = S::list(Config::global_config(), |details| {
        let name = details.static_details.name().to_string();
        if name.starts_with(&prefix) {
            found.push(name);
        }
        CallbackProgression::Continue
    });
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_root_directory_of_another_user_is_explained() {
        let dir = std::env::temp_dir().join(format!("bus-root-hint-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(foreign_root_hint(&dir), None, "our own directory");
        assert_eq!(foreign_root_hint(&dir.join("absent")), None);
        let plain = ice("node", "cosim/x/plant", "InternalError");
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            let c = std::ffi::CString::new(dir.to_str().unwrap()).unwrap();
            // SAFETY: a valid NUL-terminated path; nobody's uid and gid.
            assert_eq!(unsafe { libc::chown(c.as_ptr(), 65534, 65534) }, 0);
            let e = with_root_hint(plain, &dir).to_string();
            assert!(
                e.contains("InternalError")
                    && e.contains("belongs to uid 65534")
                    && e.contains("root-path"),
                "{e}"
            );
        } else {
            eprintln!("the foreign-owner half of this test needs root (chown); not run");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn steps_other_than_the_expected_one_are_typed_errors() {
        assert!(check_step("s", 5, 5).is_ok());
        assert!(matches!(check_step("s", 5, 7), Err(StepError::Gap { .. })));
        assert!(matches!(
            check_step("s", 5, 4),
            Err(StepError::Duplicate { .. })
        ));
        assert!(matches!(
            check_step("s", 5, 1),
            Err(StepError::Stale { .. })
        ));
        assert!(matches!(check_step("s", 0, 3), Err(StepError::Gap { .. })));
    }

    #[test]
    fn a_gap_on_the_wire_is_rejected_not_used() {
        use crate::signals::Reference;
        let run = RunId::new(&format!("port-test-{}", std::process::id())).unwrap();
        let qos = Qos {
            max_publishers: 1,
            max_subscribers: 1,
            max_nodes: 2,
            max_buffer: 8,
            history: 0,
            safe_overflow: false,
        };
        let bus = Bus::<ipc::Service>::new(&run, "test").unwrap();
        let mut rx = bus.receiver::<Reference>("reference", &qos, 8, 0).unwrap();
        let tx = bus
            .sender::<Reference>("reference", &qos, Duration::from_secs(1))
            .unwrap();
        for step in [0, 1, 3] {
            tx.send(Reference {
                step,
                ..Default::default()
            })
            .unwrap();
        }
        assert_eq!(rx.try_next().unwrap().unwrap().step, 0);
        let sent = rx.try_next().unwrap().unwrap();
        assert!(sent.sent_ns > 0 && sent.sent_ns <= monotonic_ns());
        let err = rx.try_next().unwrap_err();
        assert!(
            matches!(
                err,
                BusError::Step(StepError::Gap {
                    expected: 2,
                    got: 3,
                    ..
                })
            ),
            "{err}"
        );
        assert!(rx.try_next().unwrap().is_none());
        drop((rx, tx));
        assert!(services_of_run::<ipc::Service>(&run).is_empty());
        assert_eq!(nodes_of_run::<ipc::Service>(&run).len(), 1);
        drop(bus);
        assert!(services_of_run::<ipc::Service>(&run).is_empty());
        assert!(nodes_of_run::<ipc::Service>(&run).is_empty());
    }

    #[test]
    fn wait_strategies_parse() {
        assert_eq!(WaitStrategy::parse("block"), Some(WaitStrategy::Block));
        assert_eq!(
            WaitStrategy::parse("spin:20"),
            Some(WaitStrategy::SpinThenBlock(Duration::from_micros(20)))
        );
        assert_eq!(WaitStrategy::parse("spin"), None);
    }
}

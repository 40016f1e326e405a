//! ECUs on several hosts (feature `hosts`): the signals that cross hosts travel over zenoh,
//! everything else stays on iceoryx2 shared memory. This module sits under the port seam of
//! [`crate::port`]: a [`Sender`](crate::port::Sender) also puts its samples to the hosts whose
//! ECUs read them, a [`Receiver`](crate::port::Receiver) of a signal written on another host
//! takes its samples from zenoh, and a [`Waker`](crate::port::Waker) of an inbox on another
//! host does nothing (the receiving side wakes its own inbox after queueing the sample, so a
//! wake-up can never overtake its sample). The lockstep and realtime loops are unchanged.
//!
//! Every process of a run gets the run's [`Placement`] (which host each ECU and the supervisor
//! is on) in its environment ([`ENV_PLACEMENT`], [`ENV_HOST`]) and opens one zenoh peer
//! session: no multicast scouting, TCP only, it connects to the supervisor ([`ENV_CONNECT`]) and
//! listens on its own host's address ([`ENV_LISTEN`], port 0); gossip through the supervisor
//! gives the direct ECU-to-ECU links (one TCP hop per crossing, no router; of two peers only
//! the one with the greater zenoh id connects). A 500 ms lease makes a silent link known
//! within about half a second. The run's sessions use zenoh's low-latency transport
//! ([`Transport::LowLatency`]): the publishing thread writes each put to its socket itself.
//!
//! Keys: `cosim/<run>/<from-host>/<to-host>/<signal>`, one publisher per destination host, so
//! [`wait_connected`] can check that every host that reads a signal has subscribed before the
//! ECU announces READY (a sample put before that would not reach it). Nothing is dropped: a
//! full socket blocks the writer (and `CongestionControl::Block` with `express` where a link
//! falls back to the universal transport). Receivers queue up to [`crate::lockstep::BUFFER`]
//! samples and then block zenoh's reader, which holds back the TCP stream and so the
//! publisher: the same backpressure as shared memory. Samples published ahead of need (the
//! lockstep disturbance window) cross many to a message ([`put_many`]).

use crate::names::RunId;
use crate::port::{BusError, Result};
use crate::signals::Stamped;
use iceoryx2::prelude::*;
use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// This process's host name in the placement.
pub const ENV_HOST: &str = "COSIM_HOST";
/// The placement: `name=host,...` over `plant`, `disturbance`, `controller/<i>`, `supervisor`.
pub const ENV_PLACEMENT: &str = "COSIM_PLACEMENT";
/// The zenoh endpoint to connect to (the supervisor's), e.g. `tcp/10.0.0.1:7447`.
pub const ENV_CONNECT: &str = "COSIM_ZENOH_CONNECT";
/// The zenoh endpoint this process listens on, e.g. `tcp/10.0.0.2:0`.
pub const ENV_LISTEN: &str = "COSIM_ZENOH_LISTEN";

/// zenoh's runtime configuration (read by zenoh from this variable when a process starts it).
pub const ENV_ZENOH_RUNTIME: &str = "ZENOH_RUNTIME";

/// The runtime configuration of a run's ECUs: zenoh's five runtimes (`app`, `acc`, `tx`,
/// `rx`, `net`) handed over to one, `net`, with two workers. By default a link's socket is
/// watched by the runtime that opened it (`net`, or `acc` for an accepted link) while its
/// reader task runs on `rx`: every sample crossed two thread hand-offs (and a third, a tokio
/// worker waking another to steal) before the subscriber's callback, each a wake-up of
/// another CPU (tens of us on this VM). With one runtime the worker that sees the socket
/// ready runs the reader itself. Two workers: a callback blocked on a full inbox
/// ([`Inflow`]) leaves the other to drive the sockets.
pub const ECU_RUNTIME: &str = "(app: (handover: net), acc: (handover: net), tx: (handover: net), rx: (handover: net), net: (worker_threads: 2))";

/// The [`ENV_ZENOH_RUNTIME`] an ECU of a run across hosts is started with: the starter's own
/// if it sets one (a user's override), else [`ECU_RUNTIME`].
pub fn ecu_runtime_env() -> (String, String) {
    let value = std::env::var(ENV_ZENOH_RUNTIME).unwrap_or_else(|_| ECU_RUNTIME.into());
    (ENV_ZENOH_RUNTIME.into(), value)
}

/// The SCHED_FIFO priority of this process's zenoh threads, once raised.
static TRANSPORT_PRIORITY: OnceLock<i32> = OnceLock::new();

/// Puts zenoh's threads of this ECU (every thread but the caller, the ECU's loop) under
/// SCHED_FIFO `priority`, above every ECU of the run (`rt_sched::SchedRequest`); again in
/// [`wait_connected`] for threads started while the links came up. Under SCHED_OTHER they
/// waited for the realtime ECUs that spin around t_k (the plant for the command, the active
/// controller for y(k)) to let go of both CPUs: 240 us plant -> controller on two
/// namespace-hosts (docs/hosts.md). `Ok(false)`: no session across hosts, nothing to do.
pub fn raise_transport_threads(run: &RunId, priority: i32) -> std::result::Result<bool, String> {
    if current(run).is_none() {
        return Ok(false);
    }
    let _ = TRANSPORT_PRIORITY.set(priority);
    crate::rt_sched::set_other_threads_fifo(priority)
        .map(|_| true)
        .map_err(|e| format!("zenoh threads: {e}"))
}

/// Lease of every zenoh link: a peer silent this long is gone (keep-alives every lease / 4).
pub const LEASE: Duration = Duration::from_millis(500);

fn net_err(what: &str, e: impl std::fmt::Display) -> BusError {
    BusError::Protocol(format!("zenoh {what}: {e}"))
}

/// Which host every endpoint of a run (ECU or supervisor) is on, and which host this is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    pub here: String,
    /// Endpoint name (`plant`, `disturbance`, `controller/<i>`, `supervisor`) -> host.
    pub hosts: BTreeMap<String, String>,
}

/// A host name: what a placement and a zenoh key may hold.
pub fn valid_host(h: &str) -> bool {
    !h.is_empty()
        && h.len() <= 64
        && h.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl Placement {
    /// Parses `name=host,...` (the form of [`ENV_PLACEMENT`]).
    pub fn parse(here: &str, text: &str) -> std::result::Result<Self, String> {
        let mut hosts = BTreeMap::new();
        for item in text.split(',').filter(|s| !s.is_empty()) {
            let (name, host) = item
                .split_once('=')
                .ok_or_else(|| format!("{ENV_PLACEMENT}: `{item}` is not NAME=HOST"))?;
            if !valid_host(host) {
                return Err(format!("{ENV_PLACEMENT}: bad host name `{host}`"));
            }
            hosts.insert(name.to_string(), host.to_string());
        }
        if !valid_host(here) {
            return Err(format!("{ENV_HOST}: bad host name `{here}`"));
        }
        Ok(Self {
            here: here.to_string(),
            hosts,
        })
    }

    /// The [`ENV_PLACEMENT`] text.
    pub fn to_env(&self) -> String {
        self.hosts
            .iter()
            .map(|(n, h)| format!("{n}={h}"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The host of endpoint `name`; endpoints not listed are on the supervisor's host.
    pub fn host_of(&self, name: &str) -> &str {
        self.hosts
            .get(name)
            .or_else(|| self.hosts.get("supervisor"))
            .map_or(self.here.as_str(), String::as_str)
    }

    /// True if some endpoint is on another host than this process.
    pub fn spans_hosts(&self) -> bool {
        self.hosts.values().any(|h| *h != self.here)
    }

    fn controllers(&self) -> impl Iterator<Item = &String> {
        self.hosts.keys().filter(|n| n.starts_with("controller/"))
    }

    /// The single writer of `signal`; `None` for heartbeats (every ECU writes them).
    pub fn writer_of(&self, signal: &str) -> Option<String> {
        Some(match signal {
            "plant_output" | "plant_energy" => "plant".into(),
            "reference" | "disturbance" => "disturbance".into(),
            "run_control" => "supervisor".into(),
            s if s.starts_with("command/") => s.replacen("command/", "controller/", 1),
            _ => return None,
        })
    }

    /// The endpoints that read `signal` (the lockstep protocol, `crate::lockstep`).
    pub fn readers_of(&self, signal: &str) -> Vec<String> {
        let mut r: Vec<String> = match signal {
            "plant_output" => self
                .controllers()
                .cloned()
                .chain(["disturbance".into()])
                .collect(),
            "reference" => self.controllers().cloned().collect(),
            "disturbance" => self
                .controllers()
                .cloned()
                .chain(["plant".into()])
                .collect(),
            "run_control" => self
                .hosts
                .keys()
                .filter(|n| *n != "supervisor")
                .cloned()
                .collect(),
            s if s.starts_with("command/") => vec!["plant".into()],
            _ => vec![],
        };
        if signal != "run_control" {
            r.push("supervisor".into());
        }
        r
    }

    /// Hosts other than this one that read `signal`, each once.
    pub fn remote_readers(&self, signal: &str) -> Vec<String> {
        let mut hosts: Vec<String> = self
            .readers_of(signal)
            .iter()
            .map(|r| self.host_of(r).to_string())
            .filter(|h| *h != self.here)
            .collect();
        hosts.sort();
        hosts.dedup();
        hosts
    }
}

/// The zenoh side of one process of a run.
pub struct Net {
    pub session: zenoh::Session,
    pub run: RunId,
    pub placement: Placement,
    /// Every net publisher of this process, for [`wait_connected`].
    publishers: Mutex<Vec<(String, Arc<zenoh::pubsub::Publisher<'static>>)>>,
}

static NET: OnceLock<Mutex<Option<Arc<Net>>>> = OnceLock::new();

fn slot() -> &'static Mutex<Option<Arc<Net>>> {
    NET.get_or_init(|| Mutex::new(None))
}

/// Which zenoh transport a session asks for. A link between the two kinds negotiates the
/// universal transport (zenoh: both ends must ask for low latency).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// A run's processes (ECUs, the supervisor): zenoh's low-latency transport. A put is
    /// written to its socket by the publishing thread itself, with no batching queue, TX task
    /// or priority lanes in between (QoS off: every sample of a run is equally urgent, and
    /// samples still never drop: a full socket blocks the writer). A message must fit one
    /// link MTU (about 64 KB); signals are about 100 bytes.
    LowLatency,
    /// An agent: the universal transport, which fragments large messages (a start request
    /// carries the ECU's whole configuration).
    Universal,
}

/// The zenoh configuration of a run's peers: TCP, no multicast scouting, gossip for the
/// direct links, the short lease, and `transport`.
pub fn peer_config(
    listen: &[String],
    connect: &[String],
    transport: Transport,
) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| net_err(&format!("config `{k}` = {v}"), e))
    };
    set(&mut c, "mode", r#""peer""#)?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "true")?;
    // Of two peers that learn of each other, only one connects: with both connecting at once
    // the low-latency transport rejects both links now and then (one run in four here), and
    // the pair never gets a link (READY then times out waiting for the remote readers).
    set(
        &mut c,
        "scouting/gossip/autoconnect_strategy",
        r#""greater-zid""#,
    )?;
    set(&mut c, "listen/endpoints", &json(listen))?;
    set(&mut c, "connect/endpoints", &json(connect))?;
    set(
        &mut c,
        "transport/link/tx/lease",
        &LEASE.as_millis().to_string(),
    )?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    set(&mut c, "timestamping/enabled", "false")?;
    if transport == Transport::LowLatency {
        set(&mut c, "transport/unicast/lowlatency", "true")?;
        set(&mut c, "transport/unicast/qos/enabled", "false")?;
    }
    Ok(c)
}

/// Opens the process's session and makes it the one every [`crate::port::Bus`] of `run` uses.
pub fn install(
    run: &RunId,
    placement: Placement,
    listen: &[String],
    connect: &[String],
) -> Result<Arc<Net>> {
    let session = zenoh::open(peer_config(listen, connect, Transport::LowLatency)?)
        .wait()
        .map_err(|e| {
            net_err(
                &format!("session (listen {listen:?}, connect {connect:?})"),
                e,
            )
        })?;
    let net = Arc::new(Net {
        session,
        run: run.clone(),
        placement,
        publishers: Mutex::new(Vec::new()),
    });
    *slot().lock().expect("net slot") = Some(net.clone());
    Ok(net)
}

/// Installs the session described by the process contract's environment, if any (an ECU
/// started for a multi-host run). Without [`ENV_PLACEMENT`] nothing happens.
pub fn install_from_env(run: &RunId) -> Result<Option<Arc<Net>>> {
    let Ok(text) = std::env::var(ENV_PLACEMENT) else {
        return Ok(None);
    };
    let here = std::env::var(ENV_HOST).unwrap_or_default();
    let placement = Placement::parse(&here, &text).map_err(BusError::Protocol)?;
    let list = |var: &str| -> Vec<String> {
        std::env::var(var)
            .unwrap_or_default()
            .split(',')
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect()
    };
    install(run, placement, &list(ENV_LISTEN), &list(ENV_CONNECT)).map(Some)
}

/// The installed session of `run`, if this process's run spans hosts.
pub fn current(run: &RunId) -> Option<Arc<Net>> {
    slot()
        .lock()
        .expect("net slot")
        .as_ref()
        .filter(|n| n.run == *run && n.placement.spans_hosts())
        .cloned()
}

/// How long closing a session may take. Flushing a healthy link takes far less; a cut one
/// would otherwise hold the close for as long as zenoh's reconnect attempt to a configured
/// peer lasts (seconds, until ARP gives up), and what it still holds is lost anyway.
pub const CLOSE_TIMEOUT: Duration = Duration::from_millis(250);

/// Closes `session` (flushing what is queued), waiting at most [`CLOSE_TIMEOUT`]: the close
/// goes on in a thread of its own that the process's exit ends. (zenoh's own close timeout is
/// behind its `unstable` and `internal` features.)
pub fn close_within_timeout(session: zenoh::Session) {
    let (done, closed) = std::sync::mpsc::channel();
    let closer = std::thread::Builder::new()
        .name("zenoh-close".into())
        .spawn(move || {
            let _ = session.close().wait();
            let _ = done.send(());
        });
    if closer.is_ok() {
        let _ = closed.recv_timeout(CLOSE_TIMEOUT);
    }
}

/// Closes the session (flushing what is queued, up to [`CLOSE_TIMEOUT`]); later buses are
/// local only.
pub fn shutdown() {
    let net = slot().lock().expect("net slot").take();
    if let Some(net) = net {
        net.publishers.lock().expect("publishers").clear();
        close_within_timeout(net.session.clone());
    }
}

impl Net {
    fn key(&self, from: &str, to: &str, signal: &str) -> String {
        format!("cosim/{}/{from}/{to}/{signal}", self.run)
    }

    /// Publishers of `signal` towards every other host that reads it.
    pub fn publishers(&self, signal: &str) -> Result<Vec<Arc<zenoh::pubsub::Publisher<'static>>>> {
        let here = &self.placement.here;
        let mut out = Vec::new();
        for to in self.placement.remote_readers(signal) {
            let key = self.key(here, &to, signal);
            let p = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true)
                .wait()
                .map_err(|e| net_err(&format!("publisher `{key}`"), e))?;
            let p = Arc::new(p);
            self.publishers
                .lock()
                .expect("publishers")
                .push((key, p.clone()));
            out.push(p);
        }
        Ok(out)
    }

    /// True if `signal`'s samples come from another host (all of them, or for heartbeats,
    /// which every ECU writes, some of them).
    pub fn receives_remote(&self, signal: &str) -> bool {
        let here = &self.placement.here;
        match self.placement.writer_of(signal) {
            Some(w) => self.placement.host_of(&w) != here,
            None => self.placement.hosts.values().any(|h| h != here),
        }
    }

    /// A subscriber of `signal`'s samples from other hosts, queueing up to `buffer` and then
    /// blocking; `wake` runs after a sample is queued into an empty queue.
    pub fn subscriber<T: Stamped + Send>(
        &self,
        signal: &str,
        buffer: usize,
        wake: Option<Arc<InboxWake>>,
    ) -> Result<NetRx<T>> {
        let here = &self.placement.here;
        let from = match self.placement.writer_of(signal) {
            Some(w) => self.placement.host_of(&w).to_string(),
            None => "*".into(),
        };
        let key = self.key(&from, here, signal);
        let queue = Arc::new(Inflow::new(buffer));
        let (name, inflow) = (key.clone(), queue.clone());
        let sub = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                // Blocks while the queue is full (backpressure). Only a sample into an empty
                // queue wakes the ECU: one already queued is still unread, and every ECU polls
                // all its receivers before it blocks again (`Inbox::wait_for`).
                for item in decode_many::<T>(&bytes, &name) {
                    let pushed = inflow.push(item);
                    if pushed == Some(true) {
                        if let Some(w) = &wake {
                            w.wake();
                        }
                    }
                    if pushed.is_none() {
                        break;
                    }
                }
            })
            .wait()
            .map_err(|e| net_err(&format!("subscriber `{key}`"), e))?;
        Ok(NetRx { queue, _sub: sub })
    }
}

/// The queue between a zenoh subscriber's callback and the ECU: bounded, blocking the
/// callback (and so zenoh's reader, TCP and the remote publisher) while full.
struct Inflow<T> {
    state: Mutex<InflowState<T>>,
    space: Condvar,
    capacity: usize,
}

struct InflowState<T> {
    items: VecDeque<std::result::Result<T, String>>,
    /// The receiving side is gone: samples are dropped, the callback never blocks.
    closed: bool,
}

impl<T> Inflow<T> {
    fn new(capacity: usize) -> Self {
        Self {
            state: Mutex::new(InflowState {
                items: VecDeque::with_capacity(capacity.min(64)),
                closed: false,
            }),
            space: Condvar::new(),
            capacity: capacity.max(1),
        }
    }

    /// Queues `item`, waiting for room: `Some(true)` if the queue was empty (the reader may be
    /// waiting for it), `Some(false)` if not, `None` once the reader is gone.
    fn push(&self, item: std::result::Result<T, String>) -> Option<bool> {
        let mut st = self.state.lock().expect("inflow");
        while st.items.len() >= self.capacity && !st.closed {
            st = self.space.wait(st).expect("inflow");
        }
        if st.closed {
            return None;
        }
        st.items.push_back(item);
        Some(st.items.len() == 1)
    }

    fn pop(&self) -> Option<std::result::Result<T, String>> {
        let mut st = self.state.lock().expect("inflow");
        let was_full = st.items.len() >= self.capacity;
        let item = st.items.pop_front();
        if was_full && item.is_some() {
            self.space.notify_one();
        }
        item
    }

    fn close(&self) {
        self.state.lock().expect("inflow").closed = true;
        self.space.notify_all();
    }
}

/// Samples of one signal from other hosts.
pub struct NetRx<T> {
    queue: Arc<Inflow<T>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl<T> NetRx<T> {
    /// The next queued sample, without blocking.
    pub fn try_next(&self) -> Result<Option<T>> {
        match self.queue.pop() {
            Some(Ok(v)) => Ok(Some(v)),
            Some(Err(e)) => Err(BusError::Protocol(e)),
            None => Ok(None),
        }
    }
}

impl<T> Drop for NetRx<T> {
    fn drop(&mut self) {
        // Unblocks a callback waiting for room before the subscriber is undeclared.
        self.queue.close();
    }
}

/// The raw bytes of a sample: signal types are `#[repr(C)]` with no padding
/// (`signals::tests`), so every byte is initialised and f64 bits travel exactly.
pub fn encode<T: Stamped>(v: &T) -> &[u8] {
    // SAFETY: T is a padding-free #[repr(C)] Copy type; reading its bytes is sound.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// The samples of one message: one, or several put together ([`put_many`]); a length that is
/// no multiple of the sample's size is one error item.
fn decode_many<T: Stamped>(bytes: &[u8], key: &str) -> Vec<std::result::Result<T, String>> {
    let size = std::mem::size_of::<T>();
    if bytes.is_empty() || !bytes.len().is_multiple_of(size) {
        return vec![Err(format!(
            "`{key}`: {} bytes, not a {} ({size} bytes) or several",
            bytes.len(),
            std::any::type_name::<T>()
        ))];
    }
    bytes
        .chunks_exact(size)
        .map(|b| decode::<T>(b).ok_or_else(|| format!("`{key}`: bad sample")))
        .collect()
}

fn decode<T: Stamped>(bytes: &[u8]) -> Option<T> {
    (bytes.len() == std::mem::size_of::<T>()).then(|| {
        // SAFETY: the length matches and every bit pattern of the fields (u64, u32, f64) is valid.
        unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
    })
}

/// Puts a sample to every publisher.
pub fn put_all<T: Stamped>(
    publishers: &[Arc<zenoh::pubsub::Publisher<'static>>],
    v: &T,
) -> Result<()> {
    for p in publishers {
        p.put(encode(v).to_vec())
            .wait()
            .map_err(|e| net_err(&format!("put on `{}`", p.key_expr()), e))?;
    }
    Ok(())
}

/// How many samples [`put_many`] puts in one message: well under one link MTU (about 64 KB,
/// the most the low-latency transport carries in a message).
pub fn samples_per_put<T>() -> usize {
    (16 * 1024 / std::mem::size_of::<T>().max(1)).max(1)
}

/// Puts `samples` to every publisher, [`samples_per_put`] to a message, in order.
pub fn put_many<T: Stamped>(
    publishers: &[Arc<zenoh::pubsub::Publisher<'static>>],
    samples: &[T],
) -> Result<()> {
    for chunk in samples.chunks(samples_per_put::<T>()) {
        let bytes: Vec<u8> = chunk
            .iter()
            .flat_map(|v| encode(v).iter().copied())
            .collect();
        for p in publishers {
            p.put(bytes.clone())
                .wait()
                .map_err(|e| net_err(&format!("put on `{}`", p.key_expr()), e))?;
        }
    }
    Ok(())
}

/// Waits until every net publisher of this process has its remote subscriber (so no sample
/// put from now on is lost), or fails naming the ones still unmatched.
pub fn wait_connected(run: &RunId, timeout: Duration) -> Result<()> {
    let Some(net) = current(run) else {
        return Ok(());
    };
    let deadline = Instant::now() + timeout;
    loop {
        let unmatched: Vec<String> = net
            .publishers
            .lock()
            .expect("publishers")
            .iter()
            .filter(|(_, p)| !p.matching_status().wait().is_ok_and(|m| m.matching()))
            .map(|(k, _)| k.clone())
            .collect();
        if unmatched.is_empty() {
            if let Some(&p) = TRANSPORT_PRIORITY.get() {
                // Refused at the first call already, if at all (reported there).
                let _ = crate::rt_sched::set_other_threads_fifo(p);
            }
            return Ok(());
        }
        if Instant::now() > deadline || crate::port::termination_requested() {
            return Err(BusError::Timeout(
                timeout,
                format!("the remote readers of {}", unmatched.join(", ")),
            ));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Wakes this process's inbox from zenoh's threads: a notifier of a thread-safe iceoryx2
/// node (the same shared-memory service as the inbox's `ipc` listener).
pub struct InboxWake {
    notifier: iceoryx2::port::notifier::Notifier<ipc_threadsafe::Service>,
    _node: Node<ipc_threadsafe::Service>,
}

impl InboxWake {
    pub fn open(run: &RunId, inbox: &str) -> Result<Arc<Self>> {
        let ice = |what: &str, e: &dyn std::fmt::Debug| {
            BusError::Protocol(format!("iceoryx2 {what} of `{inbox}` for zenoh: {e:?}"))
        };
        // Named in the run, so a dead process's leftovers are found and removed like its ports'.
        let node_name = run.service(&format!("{inbox}-net"));
        let node_name = NodeName::new(&node_name).map_err(|e| ice("node name", &e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc_threadsafe::Service>()
            .map_err(|e| ice("node", &e))?;
        let name = run.service(inbox);
        let sn = ServiceName::new(&name).map_err(|e| ice("name", &e))?;
        let f = node
            .service_builder(&sn)
            .event()
            .max_notifiers(16)
            .max_listeners(2)
            .max_nodes(20)
            .event_id_max_value(crate::port::WAKE_EVENT_MAX)
            .open_or_create()
            .map_err(|e| ice("event service", &e))?;
        let notifier = f
            .notifier_builder()
            .create()
            .map_err(|e| ice("notifier", &e))?;
        Ok(Arc::new(Self {
            notifier,
            _node: node,
        }))
    }

    pub fn wake(&self) {
        let _ = self.notifier.notify();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placement(here: &str) -> Placement {
        Placement::parse(
            here,
            "plant=a,disturbance=a,controller/0=b,controller/1=a,supervisor=a",
        )
        .unwrap()
    }

    #[test]
    fn only_signals_with_readers_on_other_hosts_cross() {
        let a = placement("a");
        assert_eq!(a.remote_readers("plant_output"), vec!["b"]);
        assert_eq!(a.remote_readers("reference"), vec!["b"]);
        // The energy ledger goes to the supervisor only (on host a, with the plant).
        assert!(a.remote_readers("plant_energy").is_empty());
        let remote_supervisor = Placement::parse("a", "plant=a,supervisor=b").unwrap();
        assert_eq!(remote_supervisor.remote_readers("plant_energy"), vec!["b"]);
        assert_eq!(a.writer_of("plant_energy").as_deref(), Some("plant"));
        assert!(a.remote_readers("command/1").is_empty());
        assert_eq!(a.remote_readers("run_control"), vec!["b"]);
        let b = placement("b");
        assert_eq!(b.remote_readers("command/0"), vec!["a"]);
        assert_eq!(b.remote_readers("heartbeat"), vec!["a"]);
        assert_eq!(b.writer_of("command/0").as_deref(), Some("controller/0"));
        assert_eq!(
            Placement::parse("a", &a.to_env()).unwrap(),
            a,
            "the environment form round-trips"
        );
        assert!(Placement::parse("a", "plant=x y").is_err());
        assert!(Placement::parse("a", "plant").is_err());
    }

    #[test]
    fn only_a_sample_into_an_empty_queue_wakes_and_a_full_queue_blocks() {
        let q = Arc::new(Inflow::<u32>::new(2));
        assert_eq!(
            q.push(Ok(1)),
            Some(true),
            "empty: the reader may be waiting"
        );
        assert_eq!(q.push(Ok(2)), Some(false), "1 is still unread");
        let pusher = {
            let q = q.clone();
            std::thread::spawn(move || q.push(Ok(3)))
        };
        std::thread::sleep(Duration::from_millis(20));
        assert!(!pusher.is_finished(), "a full queue blocks the callback");
        assert_eq!(q.pop(), Some(Ok(1)));
        assert_eq!(pusher.join().unwrap(), Some(false));
        assert_eq!(
            (q.pop(), q.pop(), q.pop()),
            (Some(Ok(2)), Some(Ok(3)), None)
        );
        assert_eq!(q.push(Ok(4)), Some(true), "drained: wakes again");
        q.push(Ok(5));
        let blocked = {
            let q = q.clone();
            std::thread::spawn(move || q.push(Ok(6)))
        };
        std::thread::sleep(Duration::from_millis(20));
        q.close();
        assert_eq!(
            blocked.join().unwrap(),
            None,
            "a gone reader unblocks the callback"
        );
    }

    #[test]
    fn samples_travel_as_their_exact_bytes() {
        let c = crate::signals::Command {
            step: 7,
            u_pct: -0.1 + 0.2,
            ..Default::default()
        };
        let back: crate::signals::Command = decode(encode(&c)).unwrap();
        assert_eq!(back.u_pct.to_bits(), c.u_pct.to_bits());
        assert_eq!(back.step, 7);
        assert!(decode::<crate::signals::Command>(&encode(&c)[1..]).is_none());
        let two: Vec<u8> = [encode(&c), encode(&c)].concat();
        let back = decode_many::<crate::signals::Command>(&two, "k");
        assert_eq!(back.len(), 2, "samples put together come apart in order");
        assert!(back.iter().all(|r| r.as_ref().is_ok_and(|v| v.step == 7)));
        let bad = decode_many::<crate::signals::Command>(&two[1..], "k");
        assert!(
            matches!(&bad[..], [Err(e)] if e.contains("127 bytes")),
            "{bad:?}"
        );
    }
}

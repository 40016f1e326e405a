//! ECUs on other hosts (feature `hosts`): the supervisor's side of a network that spans hosts.
//!
//! The run's [`Placement`] puts each ECU on the supervisor's host (`main`) or on the host of an
//! agent (`supervisor agent --listen ENDPOINT`, [`agent`]), named after its endpoint. The
//! supervisor opens its zenoh session (listening on `--listen`, connected to every agent),
//! asks each agent to start its ECUs (the same binary and roles, the same process contract
//! plus the placement), watches the agents' liveliness tokens (an agent killed or cut off is
//! named within the 500 ms lease) and their exit reports, and at the end asks each agent to
//! stop and clean up the run. The ECUs talk to each other directly (`bus::net`).

pub mod agent;
pub mod protocol;

use super::launch::{EcuCommand, EcuProcess, Exit, LaunchError, RemoteProcess};
use super::NetworkOptions;
use bus::lockstep::Role;
use bus::net::Placement;
use bus::rt_sched::{SchedOutcome, SchedRequest};
use bus::RunId;
use protocol::{agent_key, ExitReport, Reply, SignalRequest, StartRequest, StopRequest};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The host name of the supervisor's own host in a placement.
pub const MAIN_HOST: &str = "main";
/// How long a request to an agent may take.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(5);

/// Where the ECUs of a run go: `(ECU, agent endpoint)` pairs and the supervisor's endpoint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostsSpec {
    /// The endpoint this supervisor listens on, reachable from every agent's host.
    pub listen: Option<String>,
    /// ECU name (`plant`, `disturbance`, a controller instance name or `controller/<i>`) and
    /// the endpoint of the agent that runs it.
    pub ecus: Vec<(String, String)>,
}

#[derive(Debug, thiserror::Error)]
pub enum HostsError {
    #[error("--host {0}")]
    Spec(String),
    #[error("--listen {0}")]
    Listen(String),
    #[error("bus: {0}")]
    Bus(#[from] bus::BusError),
    #[error("no agent answers at {endpoint} (host {host}) within {timeout:?}: start `supervisor agent --listen {endpoint}` there")]
    NoAgent {
        endpoint: String,
        host: String,
        timeout: Duration,
    },
}

/// The role an ECU name of `--host` / `[hosts]` means.
pub fn role_of(name: &str, controllers: &[String]) -> Result<Role, HostsError> {
    match name {
        "plant" => return Ok(Role::Plant),
        "disturbance" => return Ok(Role::Disturbance),
        _ => {}
    }
    if let Some(i) = controllers.iter().position(|c| c == name) {
        return Ok(Role::Controller(i as u32));
    }
    if let Some(i) = name
        .strip_prefix("controller/")
        .and_then(|i| i.parse::<usize>().ok())
        .filter(|&i| i < controllers.len())
    {
        return Ok(Role::Controller(i as u32));
    }
    Err(HostsError::Spec(format!(
        "`{name}`: not an ECU of the scenario (plant, disturbance, or a controller: {})",
        controllers.join(", ")
    )))
}

/// What the callbacks of the session see.
#[derive(Default)]
struct Shared {
    /// Hosts whose agent's token disappeared, with when.
    lost: Vec<(String, Instant)>,
    ecus: HashMap<u32, Arc<RemoteEcu>>,
}

/// The supervisor's link to the agents of one run.
pub struct Hosts {
    net: Arc<bus::net::Net>,
    run: RunId,
    listen: String,
    /// Host name -> agent endpoint.
    endpoints: BTreeMap<String, String>,
    shared: Arc<Mutex<Shared>>,
    reported: Vec<String>,
    _token: zenoh::liveliness::LivelinessToken,
    _agents: zenoh::pubsub::Subscriber<()>,
    _exits: zenoh::pubsub::Subscriber<()>,
}

impl Hosts {
    /// Opens the session of a run placed by `spec` and waits for its agents (`timeout`).
    pub fn open(
        run: &RunId,
        spec: &HostsSpec,
        controllers: &[String],
        timeout: Duration,
    ) -> Result<Self, HostsError> {
        let listen = spec.listen.clone().ok_or_else(|| {
            HostsError::Spec(
                "needs --listen tcp/ADDRESS:PORT: where the other hosts reach this supervisor"
                    .into(),
            )
        })?;
        protocol::listen_on_host(&listen).map_err(HostsError::Listen)?;
        let mut hosts = BTreeMap::from([("supervisor".to_string(), MAIN_HOST.to_string())]);
        for r in [Role::Plant, Role::Disturbance] {
            hosts.insert(r.name(), MAIN_HOST.to_string());
        }
        for i in 0..controllers.len() as u32 {
            hosts.insert(Role::Controller(i).name(), MAIN_HOST.to_string());
        }
        let mut endpoints = BTreeMap::new();
        for (name, endpoint) in &spec.ecus {
            protocol::listen_on_host(endpoint).map_err(HostsError::Spec)?;
            let role = role_of(name, controllers)?;
            let host = protocol::host_name(endpoint);
            hosts.insert(role.name(), host.clone());
            endpoints.insert(host, endpoint.clone());
        }
        let placement = Placement {
            here: MAIN_HOST.into(),
            hosts,
        };
        let agents: Vec<String> = endpoints.values().cloned().collect();
        let net = bus::net::install(run, placement, std::slice::from_ref(&listen), &agents)?;
        let z = |what: &str, e: zenoh::Error| bus::BusError::Protocol(format!("zenoh {what}: {e}"));
        let _token = net
            .session
            .liveliness()
            .declare_token(format!("cosim/{run}/supervisor"))
            .wait()
            .map_err(|e| z("liveliness token", e))?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let s = shared.clone();
        let _agents = net
            .session
            .liveliness()
            .declare_subscriber("cosim/agent/*")
            .callback(move |sample| {
                if sample.kind() == zenoh::sample::SampleKind::Delete {
                    let host = sample.key_expr().as_str().rsplit('/').next().unwrap_or("");
                    s.lock()
                        .expect("hosts")
                        .lost
                        .push((host.to_string(), Instant::now()));
                }
            })
            .wait()
            .map_err(|e| z("liveliness subscriber", e))?;
        let s = shared.clone();
        let _exits = net
            .session
            .declare_subscriber(format!("cosim/{run}/exit/*"))
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                if let Ok(r) = serde_json::from_slice::<ExitReport>(&bytes) {
                    let ecu = s.lock().expect("hosts").ecus.get(&r.role_id).cloned();
                    if let Some(ecu) = ecu {
                        ecu.exited(&r);
                    }
                }
            })
            .wait()
            .map_err(|e| z("exit subscriber", e))?;
        let hosts = Self {
            net,
            run: run.clone(),
            listen,
            endpoints,
            shared,
            reported: Vec::new(),
            _token,
            _agents,
            _exits,
        };
        hosts.wait_for_agents(timeout)?;
        Ok(hosts)
    }

    fn wait_for_agents(&self, timeout: Duration) -> Result<(), HostsError> {
        let deadline = Instant::now() + timeout;
        for (host, endpoint) in &self.endpoints {
            loop {
                let alive = self
                    .net
                    .session
                    .liveliness()
                    .get(agent_key(host, ""))
                    .timeout(Duration::from_millis(200))
                    .wait()
                    .ok()
                    .and_then(|replies| replies.recv().ok())
                    .is_some_and(|r| r.result().is_ok());
                if alive {
                    break;
                }
                if Instant::now() > deadline || bus::port::termination_requested() {
                    return Err(HostsError::NoAgent {
                        endpoint: endpoint.clone(),
                        host: host.clone(),
                        timeout,
                    });
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        Ok(())
    }

    /// Waits until every remote ECU's subscriptions reach this supervisor's publishers.
    pub fn wait_connected(&self, timeout: Duration) -> Result<(), HostsError> {
        Ok(bus::net::wait_connected(&self.run, timeout)?)
    }

    fn host_of(&self, role: Role) -> &str {
        self.net.placement.host_of(&role.name())
    }

    /// True if `role` runs on another host.
    pub fn is_remote(&self, role: Role) -> bool {
        self.host_of(role) != MAIN_HOST
    }

    /// The environment every ECU of the run gets (its host, the placement, the endpoints,
    /// zenoh's runtime configuration).
    pub fn env_of(&self, role: Role) -> Vec<(String, String)> {
        let host = self.host_of(role).to_string();
        let on = self.endpoints.get(&host).unwrap_or(&self.listen);
        let listen = protocol::listen_on_host(on).expect("checked in open");
        vec![
            (bus::net::ENV_HOST.into(), host),
            (bus::net::ENV_PLACEMENT.into(), self.net.placement.to_env()),
            (bus::net::ENV_CONNECT.into(), self.listen.clone()),
            (bus::net::ENV_LISTEN.into(), listen),
            bus::net::ecu_runtime_env(),
        ]
    }

    fn request<T: serde::Serialize>(&self, host: &str, what: &str, body: &T) -> Reply {
        let payload = serde_json::to_vec(body).map_err(|e| e.to_string())?;
        let replies = self
            .net
            .session
            .get(agent_key(host, what))
            .payload(payload)
            .timeout(REQUEST_TIMEOUT)
            .wait()
            .map_err(|e| e.to_string())?;
        let reply = replies
            .recv()
            .map_err(|_| format!("no reply from the agent of host {host} to `{what}`"))?;
        let sample = reply.result().map_err(|e| format!("{e:?}"))?;
        serde_json::from_slice::<Reply>(&sample.payload().to_bytes())
            .map_err(|e| format!("bad reply from host {host}: {e}"))?
    }

    /// Starts `cmd` (a remote role) on its agent's host, with the run's `opts` (binary, wait
    /// strategy, connect timeout), the lockstep chain's `cpu` and the realtime `sched` request.
    pub fn start(
        &self,
        cmd: &EcuCommand,
        config: &Path,
        opts: &NetworkOptions,
        cpu: Option<usize>,
        sched: Option<&SchedRequest>,
    ) -> Result<EcuProcess, LaunchError> {
        let host = self.host_of(cmd.role).to_string();
        let endpoint = self.endpoints.get(&host).cloned().unwrap_or_default();
        let label = format!("{} on host {endpoint}", cmd.label);
        let fail = |msg: String| LaunchError::Spawn {
            label: label.clone(),
            program: cmd.program.display().to_string(),
            source: std::io::Error::other(msg),
        };
        let text = std::fs::read_to_string(config).map_err(|e| fail(e.to_string()))?;
        let req = StartRequest {
            run_id: self.run.to_string(),
            role_id: cmd.role.id(),
            label: cmd.label.clone(),
            program: (cmd.program != opts.exe).then(|| cmd.program.display().to_string()),
            args: cmd.args.clone(),
            config_file: config
                .file_name()
                .map_or("ecu.json".into(), |f| f.to_string_lossy().into_owned()),
            config: text,
            wait: opts.wait.to_string(),
            connect_timeout_ms: opts.connect_timeout.as_millis() as u64,
            env: cmd.env.clone(),
            cpu,
            sched: sched.cloned(),
            build: protocol::build_id(),
            wire: bus::wire_layout(),
        };
        let pid = self.request(&host, "start", &req).map_err(fail)? as i32;
        let remote = Arc::new(RemoteEcu {
            net: self.net.clone(),
            host: host.clone(),
            run: self.run.to_string(),
            role_id: cmd.role.id(),
            stats_path: bus::rt_link::stats_path(config),
            exit: Mutex::new(None),
            sched: Mutex::new(None),
        });
        self.shared
            .lock()
            .expect("hosts")
            .ecus
            .insert(cmd.role.id(), remote.clone());
        Ok(EcuProcess {
            label,
            role: cmd.role,
            pid,
            exit: None,
            cpu: Duration::ZERO,
            remote: Some(remote),
            sched: None,
            rss_start_kib: None,
            rss_end_kib: None,
        })
    }

    /// A host whose agent disappeared, once: (agent endpoint, roles it ran, when).
    pub fn lost(&mut self) -> Option<(String, Vec<Role>, Instant)> {
        let shared = self.shared.lock().expect("hosts");
        let (host, at) = shared
            .lost
            .iter()
            .find(|(h, _)| self.endpoints.contains_key(h) && !self.reported.contains(h))?
            .clone();
        let roles: Vec<Role> = shared
            .ecus
            .values()
            .filter(|e| e.host == host)
            .map(|e| Role::from_id(e.role_id))
            .collect();
        for e in shared.ecus.values().filter(|e| e.host == host) {
            e.set_exit(Exit::Lost, Duration::ZERO);
        }
        drop(shared);
        self.reported.push(host.clone());
        Some((self.endpoints[&host].clone(), roles, at))
    }

    /// Asks every agent to stop the run's ECUs and clean up; ECUs whose end nobody reported
    /// count as lost.
    pub fn stop(&self) {
        let req = StopRequest {
            run_id: self.run.to_string(),
        };
        for host in self.endpoints.keys().filter(|h| !self.reported.contains(h)) {
            if let Err(e) = self.request(host, "stop", &req) {
                tracing::warn!(host, "stopping the run on its agent: {e}");
            }
        }
        // The agent replies after its last exit report, which arrives on the same link.
        let deadline = Instant::now() + Duration::from_millis(500);
        let ecus: Vec<Arc<RemoteEcu>> = self
            .shared
            .lock()
            .expect("hosts")
            .ecus
            .values()
            .cloned()
            .collect();
        while Instant::now() < deadline && ecus.iter().any(|e| e.try_exit().is_none()) {
            std::thread::sleep(Duration::from_millis(2));
        }
        for e in &ecus {
            e.set_exit(Exit::Lost, Duration::ZERO);
        }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        bus::net::shutdown();
    }
}

/// An ECU started by an agent: its exit comes in an [`ExitReport`], signals go as requests.
pub struct RemoteEcu {
    net: Arc<bus::net::Net>,
    host: String,
    run: String,
    role_id: u32,
    /// Where the realtime statistics the agent sends back are written.
    stats_path: PathBuf,
    exit: Mutex<Option<(Exit, Instant, Duration)>>,
    sched: Mutex<Option<SchedOutcome>>,
}

impl RemoteEcu {
    fn exited(&self, r: &ExitReport) {
        if let Some(stats) = &r.stats {
            let _ = std::fs::write(&self.stats_path, stats);
        }
        if let Some(outcome) = r
            .sched
            .as_deref()
            .and_then(|t| serde_json::from_str(t).ok())
        {
            *self.sched.lock().expect("sched") = Some(outcome);
        }
        let exit = match (r.code, r.signal) {
            (_, Some(s)) => Exit::Signal(s),
            (Some(c), None) => Exit::Code(c),
            (None, None) => Exit::Lost,
        };
        self.set_exit(exit, Duration::from_nanos(r.cpu_ns));
    }

    /// Records the exit unless one is known already.
    fn set_exit(&self, exit: Exit, cpu: Duration) {
        let mut e = self.exit.lock().expect("exit");
        if e.is_none() {
            *e = Some((exit, Instant::now(), cpu));
        }
    }
}

impl RemoteProcess for RemoteEcu {
    fn try_exit(&self) -> Option<(Exit, Instant, Duration)> {
        *self.exit.lock().expect("exit")
    }

    fn sched(&self) -> Option<SchedOutcome> {
        self.sched.lock().expect("sched").clone()
    }

    fn signal(&self, sig: i32) {
        let req = SignalRequest {
            run_id: self.run.clone(),
            role_id: self.role_id,
            signal: sig,
        };
        let Ok(payload) = serde_json::to_vec(&req) else {
            return;
        };
        // Fire and forget: the reply only says the agent tried. A callback that drops it, not
        // the default channel: a channel dropped before the reply comes makes zenoh log an
        // ERROR ("sending on a closed channel") in a run that went fine.
        let _ = self
            .net
            .session
            .get(agent_key(&self.host, "signal"))
            .payload(payload)
            .timeout(REQUEST_TIMEOUT)
            .callback(|_reply| {})
            .wait();
    }
}

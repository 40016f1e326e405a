//! `supervisor agent --listen ENDPOINT`: runs the ECUs a supervisor on another host places
//! here. It starts them with the same process contract as a local run (the same binary and
//! roles, PR_SET_PDEATHSIG, their own process group), reports each exit, forwards signals
//! (injected faults), and stops and cleans up a run when its supervisor asks, or when the
//! supervisor disappears (its liveliness token goes). Killing the agent ends its ECUs
//! (PDEATHSIG), which drop their ports on SIGTERM.
//!
//! The configs of a run's ECUs live in `<private base>/agent-<pid>/<run>/` (the per-user 0700
//! directory of `safe_fs::private_base`), removed with the run. An agent starting up removes
//! what a killed one left: the directories of agents no longer alive, and the iceoryx2
//! resources of dead ECU nodes (ECUs SIGKILLed with their agent have nobody else to clean up).

use super::protocol::{self, ExitReport, Reply, SignalRequest, StartRequest, StopRequest};
use crate::run::network::launch::{self, EcuCommand, EcuProcess, Exit};
use bus::lockstep::Role;
use bus::{Ipc, RunId, WaitStrategy};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::query::Query;
use zenoh::Wait;

/// How long ECUs have to exit after STOP before they are killed.
const GRACE: Duration = Duration::from_millis(500);

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("agent --listen `{0}`: {1}")]
    Listen(String, String),
    #[error("agent: {0}")]
    Bus(#[from] bus::BusError),
    #[error("agent: zenoh {0}")]
    Zenoh(String),
    #[error("agent: {0}")]
    Fs(#[from] crate::safe_fs::SafeFsError),
}

enum Request {
    Start(Query),
    Signal(Query),
    Stop(Query),
    SupervisorGone(String),
}

struct RunOnHost {
    dir: PathBuf,
    ecus: Vec<(EcuProcess, PathBuf, bool)>,
    /// Set once stopping: SIGKILL what is left at this instant.
    kill_at: Option<Instant>,
    stop_queries: Vec<Query>,
}

/// The agent: serves until SIGINT/SIGTERM.
pub fn serve(listen: &str, exe: &Path) -> Result<(), AgentError> {
    protocol::listen_on_host(listen).map_err(|e| AgentError::Listen(listen.into(), e))?;
    let host = protocol::host_name(listen);
    let session = zenoh::open(bus::net::peer_config(
        &[listen.to_string()],
        &[],
        bus::net::Transport::Universal,
    )?)
    .wait()
    .map_err(|e| AgentError::Listen(listen.into(), e.to_string()))?;
    let z = |e: zenoh::Error| AgentError::Zenoh(e.to_string());
    let (tx, rx) = mpsc::channel::<Request>();
    let queryable = |what: &str, wrap: fn(Query) -> Request| {
        let tx = tx.clone();
        session
            .declare_queryable(protocol::agent_key(&host, what))
            .callback(move |q| {
                let _ = tx.send(wrap(q));
            })
            .wait()
    };
    let _start = queryable("start", Request::Start).map_err(z)?;
    let _signal = queryable("signal", Request::Signal).map_err(z)?;
    let _stop = queryable("stop", Request::Stop).map_err(z)?;
    let gone = tx.clone();
    let _supervisors = session
        .liveliness()
        .declare_subscriber("cosim/*/supervisor")
        .callback(move |s| {
            if s.kind() == zenoh::sample::SampleKind::Delete {
                let run = s.key_expr().as_str().split('/').nth(1).unwrap_or("");
                let _ = gone.send(Request::SupervisorGone(run.to_string()));
            }
        })
        .wait()
        .map_err(z)?;
    let _token = session
        .liveliness()
        .declare_token(protocol::agent_key(&host, ""))
        .wait()
        .map_err(z)?;
    let root = clean_up_after_dead_agents()?.join(format!("agent-{}", std::process::id()));
    let build = protocol::build_id();
    println!("agent {host}: listening on {listen}, build {build}");
    let mut agent = Agent {
        session: &session,
        exe,
        root,
        runs: HashMap::new(),
        build,
        wire: bus::wire_layout(),
    };
    while !bus::port::termination_requested() {
        match rx.recv_timeout(Duration::from_millis(5)) {
            Ok(r) => agent.handle(r),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        agent.reap();
    }
    let runs: Vec<String> = agent.runs.keys().cloned().collect();
    for run in runs {
        agent.begin_stop(&run, true);
    }
    while !agent.runs.is_empty() {
        agent.reap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = std::fs::remove_dir_all(&agent.root);
    bus::net::close_within_timeout(session);
    Ok(())
}

struct Agent<'a> {
    session: &'a zenoh::Session,
    exe: &'a Path,
    root: PathBuf,
    runs: HashMap<String, RunOnHost>,
    /// This binary's build and signal layout: a supervisor of another is refused.
    build: String,
    wire: String,
}

fn parse<T: serde::de::DeserializeOwned>(q: &Query) -> Result<T, String> {
    let bytes = q
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    serde_json::from_slice(&bytes).map_err(|e| format!("bad request: {e}"))
}

fn reply(q: &Query, r: &Reply) {
    if let Ok(bytes) = serde_json::to_vec(r) {
        let _ = q.reply(q.key_expr().clone(), bytes).wait();
    }
}

impl Agent<'_> {
    fn handle(&mut self, r: Request) {
        match r {
            Request::Start(q) => {
                let r = parse::<StartRequest>(&q).and_then(|s| self.start(&s));
                reply(&q, &r);
            }
            Request::Signal(q) => {
                let r = parse::<SignalRequest>(&q).map(|s| self.signal(&s));
                reply(&q, &r);
            }
            Request::Stop(q) => match parse::<StopRequest>(&q) {
                Ok(s) if self.runs.contains_key(&s.run_id) => {
                    self.begin_stop(&s.run_id, false);
                    if let Some(run) = self.runs.get_mut(&s.run_id) {
                        run.stop_queries.push(q);
                    }
                }
                Ok(_) => reply(&q, &Ok(0)),
                Err(e) => reply(&q, &Err(e)),
            },
            Request::SupervisorGone(run) => {
                if self.runs.contains_key(&run) {
                    tracing::warn!(run, "the supervisor is gone: stopping its ECUs here");
                    self.begin_stop(&run, true);
                }
            }
        }
    }

    fn start(&mut self, s: &StartRequest) -> Result<u64, String> {
        if let Some(why) = protocol::build_mismatch(s, &self.build, &self.wire) {
            tracing::warn!(run = s.run_id, ecu = s.label, "refused: {why}");
            return Err(why);
        }
        let run = RunId::new(&s.run_id).map_err(|e| e.to_string())?;
        let wait = WaitStrategy::parse(&s.wait).ok_or_else(|| format!("bad wait `{}`", s.wait))?;
        let dir = self.root.join(run.as_str());
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let name = Path::new(&s.config_file)
            .file_name()
            .ok_or_else(|| format!("bad config file name `{}`", s.config_file))?;
        let config = dir.join(name);
        std::fs::write(&config, &s.config).map_err(|e| format!("{}: {e}", config.display()))?;
        let cmd = EcuCommand {
            label: s.label.clone(),
            role: Role::from_id(s.role_id),
            program: s
                .program
                .as_ref()
                .map_or_else(|| self.exe.to_path_buf(), PathBuf::from),
            args: s.args.clone(),
            env: s.env.clone(),
        };
        let timeout = Duration::from_millis(s.connect_timeout_ms);
        let cpu = s.cpu.and_then(launch::cpu_on_this_host);
        let p = launch::spawn(&cmd, &run, &config, wait, timeout, cpu, s.sched.as_ref())
            .map_err(|e| e.to_string())?;
        let pid = p.pid as u64;
        tracing::info!(run = %run, ecu = s.label, pid, ?cpu, sched = ?s.sched, "started");
        let entry = self
            .runs
            .entry(s.run_id.clone())
            .or_insert_with(|| RunOnHost {
                dir,
                ecus: Vec::new(),
                kill_at: None,
                stop_queries: Vec::new(),
            });
        entry.ecus.push((p, config, false));
        Ok(pid)
    }

    fn signal(&mut self, s: &SignalRequest) -> u64 {
        let Some(run) = self.runs.get(&s.run_id) else {
            return 0;
        };
        run.ecus
            .iter()
            .filter(|(p, _, _)| p.role.id() == s.role_id)
            .map(|(p, _, _)| p.signal(s.signal))
            .count() as u64
    }

    /// Gives the run's ECUs [`GRACE`] to exit (after the supervisor's STOP, or after SIGTERM
    /// when the supervisor is gone), then kills the rest.
    fn begin_stop(&mut self, run: &str, terminate: bool) {
        if let Some(r) = self.runs.get_mut(run) {
            if terminate {
                r.ecus.iter().for_each(|(p, _, _)| p.signal(libc::SIGTERM));
            }
            r.kill_at.get_or_insert(Instant::now() + GRACE);
        }
    }

    /// Reaps exited ECUs and reports them; finishes runs whose ECUs are all gone.
    fn reap(&mut self) {
        let mut finished = Vec::new();
        for (id, run) in &mut self.runs {
            for (p, config, reported) in &mut run.ecus {
                if run.kill_at.is_some_and(|t| Instant::now() >= t) && p.exit.is_none() {
                    p.signal(libc::SIGKILL);
                }
                if !*reported && p.try_reap() {
                    *reported = true;
                    report_exit(self.session, id, p, config);
                }
            }
            if run.kill_at.is_some() && run.ecus.iter().all(|e| e.2) {
                finished.push(id.clone());
            }
        }
        for id in finished {
            let run = self.runs.remove(&id).expect("listed");
            if let Ok(rid) = RunId::new(&id) {
                bus::port::cleanup_dead_nodes_of_run::<Ipc>(&rid);
            }
            let _ = std::fs::remove_dir_all(&run.dir);
            for q in &run.stop_queries {
                reply(q, &Ok(run.ecus.len() as u64));
            }
            tracing::info!(run = id, "stopped and cleaned up");
        }
    }
}

/// Removes what agents killed on this host left behind; returns the per-user base directory.
fn clean_up_after_dead_agents() -> Result<PathBuf, AgentError> {
    let base = crate::safe_fs::private_base()?;
    let removed = bus::port::cleanup_dead_nodes_of_all_runs::<Ipc>();
    if removed > 0 {
        tracing::info!(removed, "removed stale iceoryx2 resources of dead ECUs");
    }
    let dead_agent = |name: &str| {
        name.strip_prefix("agent-")
            .and_then(|p| p.parse::<libc::pid_t>().ok())
            .is_some_and(|pid| {
                // SAFETY: kill with signal 0 only checks whether the process exists.
                let r = unsafe { libc::kill(pid, 0) };
                r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
            })
    };
    for entry in std::fs::read_dir(&base).into_iter().flatten().flatten() {
        let path = entry.path();
        if dead_agent(&entry.file_name().to_string_lossy()) && crate::safe_fs::is_own_dir(&path) {
            tracing::info!(dir = %path.display(), "removing a dead agent's directory");
            let _ = std::fs::remove_dir_all(&path);
        }
    }
    Ok(base)
}

fn report_exit(session: &zenoh::Session, run: &str, p: &EcuProcess, config: &Path) {
    let (code, signal) = match p.exit.map(|e| e.0) {
        Some(Exit::Code(c)) => (Some(c), None),
        Some(Exit::Signal(s)) => (None, Some(s)),
        _ => (None, None),
    };
    let report = ExitReport {
        role_id: p.role.id(),
        pid: p.pid,
        code,
        signal,
        cpu_ns: p.cpu.as_nanos() as u64,
        stats: std::fs::read_to_string(bus::rt_link::stats_path(config)).ok(),
        sched: std::fs::read_to_string(bus::rt_sched::outcome_path(config)).ok(),
    };
    if let Ok(bytes) = serde_json::to_vec(&report) {
        let key = format!("cosim/{run}/exit/{}", p.role.id());
        let _ = session
            .put(key, bytes)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait();
    }
}

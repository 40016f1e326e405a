//! Starting and stopping ECU processes.
//!
//! Each ECU is started with the process contract of `bus::process` (environment variables,
//! a JSON config file) and PR_SET_PDEATHSIG = SIGTERM, so it never outlives the supervisor.
//! A realtime ECU also gets its scheduling request (`bus::rt_sched`, policy by role in
//! `sched`). Exit status and CPU time are collected with `wait4`.

use bus::lockstep::Role;
use bus::process::{
    ENV_CONFIG, ENV_CONNECT_TIMEOUT_MS, ENV_CONTROLLER_INDEX, ENV_ROLE, ENV_RUN_ID, ENV_WAIT,
};
use bus::rt_sched::{SchedOutcome, SchedRequest};
use bus::{RunId, WaitStrategy};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("{label}: cannot start `{program}`: {source}")]
    Spawn {
        label: String,
        program: String,
        source: std::io::Error,
    },
}

/// How to start one ECU.
#[derive(Debug, Clone)]
pub struct EcuCommand {
    /// Human name, e.g. `plant` or `controller "pid"`.
    pub label: String,
    pub role: Role,
    pub program: PathBuf,
    pub args: Vec<String>,
    /// Extra environment on top of the process contract (a run across hosts: `bus::net`).
    pub env: Vec<(String, String)>,
}

/// How a child ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    Code(i32),
    Signal(i32),
    /// On another host that was lost (its agent killed or cut off): no exit status known.
    Lost,
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Exit::Code(c) => write!(f, "exited with status {c}"),
            Exit::Signal(s) => write!(f, "was killed by signal {s}{}", signal_name(*s)),
            Exit::Lost => f.write_str("was lost with its host"),
        }
    }
}

fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGKILL => " (SIGKILL)",
        libc::SIGTERM => " (SIGTERM)",
        libc::SIGSEGV => " (SIGSEGV)",
        libc::SIGABRT => " (SIGABRT)",
        libc::SIGINT => " (SIGINT)",
        _ => "",
    }
}

/// An ECU process on another host: its exit is reported, signals are sent by request.
pub trait RemoteProcess: Send + Sync {
    /// The exit, its time and the CPU time used, once known.
    fn try_exit(&self) -> Option<(Exit, Instant, Duration)>;
    /// What it ran with (realtime runs), once its exit is known.
    fn sched(&self) -> Option<SchedOutcome>;
    fn signal(&self, sig: i32);
}

/// A running (or reaped) ECU process.
pub struct EcuProcess {
    pub label: String,
    pub role: Role,
    /// On another host: that host's pid.
    pub pid: i32,
    pub exit: Option<(Exit, Instant)>,
    /// User + system CPU time, known once reaped.
    pub cpu: Duration,
    /// Set for an ECU started by an agent on another host.
    pub remote: Option<std::sync::Arc<dyn RemoteProcess>>,
    /// Realtime runs: what the ECU runs with, and its resident memory (VmRSS) right after the
    /// connect barrier and when the last sample was recorded (see `sched`).
    pub sched: Option<SchedOutcome>,
    pub rss_start_kib: Option<u64>,
    pub rss_end_kib: Option<u64>,
}

impl std::fmt::Debug for EcuProcess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EcuProcess")
            .field("label", &self.label)
            .field("pid", &self.pid)
            .field("exit", &self.exit)
            .field("remote", &self.remote.is_some())
            .finish()
    }
}

/// Starts `cmd` with the process contract.
pub fn spawn(
    cmd: &EcuCommand,
    run: &RunId,
    config: &Path,
    wait: WaitStrategy,
    connect_timeout: Duration,
    cpu: Option<usize>,
    sched: Option<&SchedRequest>,
) -> Result<EcuProcess, LaunchError> {
    let mut c = Command::new(&cmd.program);
    c.args(&cmd.args)
        .env(ENV_RUN_ID, run.as_str())
        .env(ENV_CONFIG, config)
        .env(ENV_WAIT, wait.to_string())
        .env(
            ENV_CONNECT_TIMEOUT_MS,
            connect_timeout.as_millis().to_string(),
        )
        .envs(cmd.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null());
    // The ECU applies its scheduling itself (memory locks do not survive exec).
    for (key, value) in sched.map(SchedRequest::env).unwrap_or_default() {
        c.env(key, value);
    }
    match cmd.role {
        Role::Plant => c.env(ENV_ROLE, "plant"),
        Role::Disturbance => c.env(ENV_ROLE, "disturbance"),
        Role::Controller(i) => c
            .env(ENV_ROLE, "controller")
            .env(ENV_CONTROLLER_INDEX, i.to_string()),
    };
    // ECUs must not write on the supervisor's stdout (it carries results): send theirs to stderr.
    if let Ok(fd) = std::os::fd::AsFd::as_fd(&std::io::stderr()).try_clone_to_owned() {
        c.stdout(Stdio::from(fd));
    }
    // Its own process group: stopping the ECU stops whatever it started too (a shell wrapper,
    // `uv run ...`), and a Ctrl-C in the terminal reaches only the supervisor, which stops it.
    c.process_group(0);
    let parent = std::process::id() as libc::pid_t;
    let affinity = cpu.map(|c| cpu_set(&[c]));
    // SAFETY: the closure only makes system calls (prctl, sched_setaffinity, getppid, _exit).
    unsafe {
        c.pre_exec(move || {
            if let Some(set) = &affinity {
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set);
            }
            libc::prctl(
                libc::PR_SET_PDEATHSIG,
                libc::SIGTERM as libc::c_ulong,
                0,
                0,
                0,
            );
            // The parent may have died before prctl took effect.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let child = c.spawn().map_err(|source| LaunchError::Spawn {
        label: cmd.label.clone(),
        program: std::iter::once(cmd.program.display().to_string())
            .chain(cmd.args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" "),
        source,
    })?;
    let pid = child.id() as i32;
    // We reap with wait4 ourselves; the Child handle is not needed (dropping it does not kill).
    drop(child);
    Ok(EcuProcess {
        label: cmd.label.clone(),
        role: cmd.role,
        pid,
        exit: None,
        cpu: Duration::ZERO,
        remote: None,
        sched: None,
        rss_start_kib: None,
        rss_end_kib: None,
    })
}

/// The CPU set of `cpus`; numbers beyond what a `cpu_set_t` holds are left out (CPU_SET would
/// index out of bounds).
pub fn cpu_set(cpus: &[usize]) -> libc::cpu_set_t {
    let capacity = 8 * std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: cpu_set_t is plain data; CPU_SET writes one bit of it, within bounds.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus.iter().filter(|&&c| c < capacity) {
            libc::CPU_SET(cpu, &mut set);
        }
        set
    }
}

/// The CPUs this process may run on.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: sched_getaffinity fills the set we own.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// The CPU of this host for an ECU whose run pins its chain to `wanted` on the supervisor's
/// host: the same number when this host has it (namespace-hosts on one machine then share the
/// chain's CPU: a cross-CPU wake-up per crossing halves the lockstep rate), else one of ours.
pub fn cpu_on_this_host(wanted: usize) -> Option<usize> {
    let cpus = allowed_cpus();
    if cpus.contains(&wanted) {
        Some(wanted)
    } else {
        pick_cpu(std::process::id())
    }
}

/// Where to put the per-step chain (plant and controllers) of a lockstep run: one CPU of the
/// allowed set, chosen by `seed` (the supervisor's pid) so parallel runs spread over the CPUs.
pub fn pick_cpu(seed: u32) -> Option<usize> {
    let cpus = allowed_cpus();
    (cpus.len() > 1).then(|| cpus[seed as usize % cpus.len()])
}

impl EcuProcess {
    /// Reaps the process if it has exited; returns true if it has (now or before).
    pub fn try_reap(&mut self) -> bool {
        if self.exit.is_some() {
            return true;
        }
        if let Some(r) = &self.remote {
            let Some((exit, at, cpu)) = r.try_exit() else {
                return false;
            };
            self.exit = Some((exit, at));
            self.cpu = cpu;
            self.sched = r.sched();
            return true;
        }
        let mut status = 0;
        // SAFETY: rusage is plain data written by the kernel.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: wait4 on our own child with valid out-pointers.
        let r = unsafe { libc::wait4(self.pid, &mut status, libc::WNOHANG, &mut ru) };
        if r != self.pid {
            return false;
        }
        let exit = if libc::WIFSIGNALED(status) {
            Exit::Signal(libc::WTERMSIG(status))
        } else {
            Exit::Code(libc::WEXITSTATUS(status))
        };
        let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
        self.cpu = tv(ru.ru_utime) + tv(ru.ru_stime);
        self.exit = Some((exit, Instant::now()));
        true
    }

    /// Sends `sig` to the ECU's process group (the ECU and anything it started).
    pub fn signal(&self, sig: i32) {
        if let Some(r) = &self.remote {
            if self.exit.is_none() {
                r.signal(sig);
            }
            return;
        }
        if self.exit.is_none() {
            // SAFETY: kill on the group of our own unreaped child (its pid, which is also the
            // group id, cannot have been reused).
            unsafe { libc::kill(-self.pid, sig) };
        }
    }
}

/// Waits up to `grace` for every process to exit, then SIGKILLs and reaps the rest.
pub fn stop_all(procs: &mut [EcuProcess], grace: Duration) {
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        if procs.iter_mut().all(|p| p.try_reap()) {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    for p in procs.iter_mut() {
        if !p.try_reap() {
            p.signal(libc::SIGKILL);
        }
    }
    for p in procs.iter_mut() {
        while !p.try_reap() {
            std::thread::sleep(Duration::from_millis(1));
        }
        // Whatever the ECU started may outlive it in its group: end that too (a remote ECU's
        // agent does that on its host).
        if p.remote.is_none() {
            // SAFETY: kill on a process group id that was our child's; ESRCH when empty.
            unsafe { libc::kill(-p.pid, libc::SIGKILL) };
        }
    }
}

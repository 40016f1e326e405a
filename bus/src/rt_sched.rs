//! Real-time set-up of an ECU process, done by the process itself before START: a scheduling
//! policy and priority (SCHED_FIFO for a realtime run), a CPU set, and memory locked
//! (`mlockall(MCL_CURRENT | MCL_FUTURE)`) with the stack pre-faulted, so no page fault or
//! time-sharing neighbour lands inside a period; and, as `cyclictest` does, a PM QoS request of
//! zero wake-up latency (`/dev/cpu_dma_latency` held at 0 while the process lives), so an idle
//! CPU polls instead of halting: waking a halted virtual CPU goes through the hypervisor.
//!
//! The supervisor asks through the process contract ([`ENV_SCHED`], [`ENV_CPUS`]); what the
//! kernel refuses is not an error: the ECU goes on under the normal scheduler, and
//! [`SchedOutcome::refused`] says what was refused and how to allow it. The outcome is written
//! beside the ECU's config ([`outcome_path`]) for the supervisor's `timing.json` and its one
//! warning line; [`observe`] reads the same facts of any process from `/proc`.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// `fifo:<priority>` or `other`.
pub const ENV_SCHED: &str = "COSIM_SCHED";
/// Comma-separated CPU numbers (optional; default: every CPU the process may use).
pub const ENV_CPUS: &str = "COSIM_CPUS";
/// SCHED_FIFO priority of the process's transport threads (zenoh's, in a run across hosts;
/// optional, with `fifo` only): see [`SchedRequest::transport_priority`].
pub const ENV_TRANSPORT_PRIORITY: &str = "COSIM_TRANSPORT_PRIORITY";

/// Stack the ECU touches before START (its loops use far less; the kernel then has every page).
const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// The PM QoS device: while a process keeps it open with a value written, no CPU idles in a
/// state whose exit latency (us) exceeds it.
const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";
/// The open request; the kernel drops it when the process exits.
static WAKEUP_LATENCY: OnceLock<std::fs::File> = OnceLock::new();

const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// Scheduling policy of an ECU process.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SchedPolicy {
    /// SCHED_FIFO: runs until it blocks or a higher priority preempts it.
    #[default]
    Fifo,
    /// SCHED_OTHER: the normal time-sharing scheduler.
    Other,
}

impl SchedPolicy {
    pub fn name(self) -> &'static str {
        match self {
            Self::Fifo => "fifo",
            Self::Other => "other",
        }
    }
}

/// CPU sets by role (`None`: every CPU the supervisor may use).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoleCpus {
    pub plant: Option<Vec<usize>>,
    /// The controller active at the start.
    pub active: Option<Vec<usize>>,
    pub standby: Option<Vec<usize>>,
    pub disturbance: Option<Vec<usize>>,
}

/// The scheduling of a realtime run's ECUs as a scenario states it (`[timing] scheduler`,
/// `priority`, `cpus`); the supervisor turns it into a [`SchedRequest`] per role.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchedSpec {
    pub policy: SchedPolicy,
    /// Base SCHED_FIFO priority: the lowest role's (the supervisor adds per role, at most 3).
    pub priority: i32,
    pub cpus: RoleCpus,
}

/// Default base priority: the middle of the range, as ros2_control's controller manager uses.
pub const DEFAULT_PRIORITY: i32 = 50;

impl Default for SchedSpec {
    fn default() -> Self {
        Self {
            policy: SchedPolicy::Fifo,
            priority: DEFAULT_PRIORITY,
            cpus: RoleCpus::default(),
        }
    }
}

/// What an ECU is asked to run with.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchedRequest {
    pub policy: SchedPolicy,
    /// SCHED_FIFO priority, 1..=99 (ignored for `other`).
    pub priority: i32,
    /// CPUs to run on; `None`: leave the inherited set.
    pub cpus: Option<Vec<usize>>,
    /// SCHED_FIFO priority of the threads that carry the ECU's samples between hosts (zenoh's
    /// runtime), above every ECU of the run: they deliver what a spinning ECU waits for, and
    /// below an ECU's priority they wait until every spinner on their CPU lets go.
    #[serde(default)]
    pub transport_priority: Option<i32>,
}

impl SchedRequest {
    /// The process-contract variables of this request.
    pub fn env(&self) -> Vec<(&'static str, String)> {
        let sched = match self.policy {
            SchedPolicy::Fifo => format!("fifo:{}", self.priority),
            SchedPolicy::Other => "other".into(),
        };
        let mut env = vec![(ENV_SCHED, sched)];
        if let Some(cpus) = &self.cpus {
            let list: Vec<String> = cpus.iter().map(usize::to_string).collect();
            env.push((ENV_CPUS, list.join(",")));
        }
        if let (SchedPolicy::Fifo, Some(p)) = (self.policy, self.transport_priority) {
            env.push((ENV_TRANSPORT_PRIORITY, p.to_string()));
        }
        env
    }

    /// Parses the variables' values (`sched` = `fifo:<1..99>` or `other`; `cpus` = `0,1`).
    pub fn parse(sched: &str, cpus: Option<&str>) -> Result<Self, String> {
        let (policy, priority) = match sched.split_once(':') {
            None if sched == "other" => (SchedPolicy::Other, 0),
            Some(("fifo", p)) => match p.parse::<i32>() {
                Ok(p) if (1..=99).contains(&p) => (SchedPolicy::Fifo, p),
                _ => return Err(format!("{ENV_SCHED} = `{sched}`: priority must be 1..=99")),
            },
            _ => {
                return Err(format!(
                    "{ENV_SCHED} = `{sched}`: expected `fifo:<1..99>` or `other`"
                ))
            }
        };
        let cpus = cpus
            .map(|list| {
                list.split(',')
                    .map(|c| c.trim().parse::<usize>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| format!("{ENV_CPUS} = `{list}`: expected CPU numbers like `0,1`"))
            })
            .transpose()?;
        Ok(Self {
            policy,
            priority,
            cpus,
            transport_priority: None,
        })
    }

    /// Adds the transport threads' priority (`transport` = `1..99`), for a `fifo` request.
    pub fn with_transport(mut self, transport: Option<&str>) -> Result<Self, String> {
        let Some(text) = transport.filter(|_| self.policy == SchedPolicy::Fifo) else {
            return Ok(self);
        };
        match text.trim().parse::<i32>() {
            Ok(p) if (1..=99).contains(&p) => self.transport_priority = Some(p),
            _ => {
                return Err(format!(
                    "{ENV_TRANSPORT_PRIORITY} = `{text}`: priority must be 1..=99"
                ))
            }
        }
        Ok(self)
    }

    /// The request in this process's environment, if any.
    pub fn from_env() -> Result<Option<Self>, String> {
        let Ok(sched) = std::env::var(ENV_SCHED) else {
            return Ok(None);
        };
        let cpus = std::env::var(ENV_CPUS).ok();
        let transport = std::env::var(ENV_TRANSPORT_PRIORITY).ok();
        Self::parse(&sched, cpus.as_deref())?
            .with_transport(transport.as_deref())
            .map(Some)
    }
}

/// What a process actually runs with.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchedOutcome {
    /// `fifo`, `rr`, `other`, `batch`, `idle` or `unknown`.
    pub policy: String,
    pub priority: i32,
    /// Locked memory (VmLck) in KiB; 0 when nothing is locked.
    pub locked_kib: u64,
    /// True once `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
    /// True if the process holds a zero wake-up latency request (`/dev/cpu_dma_latency`).
    #[serde(default)]
    pub zero_wakeup_latency: bool,
    pub cpus: Vec<usize>,
    /// What the kernel refused, each with how to allow it.
    #[serde(default)]
    pub refused: Vec<String>,
    /// SCHED_FIFO priority the process's transport threads (zenoh's) were set to, in a run
    /// across hosts ([`SchedRequest::transport_priority`]); `None`: left as started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transport_priority: Option<i32>,
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies `req` to this process (call it in the main thread before any other thread starts,
/// so every thread inherits it) and reports what it got. Never fails: refusals are listed.
pub fn apply(req: &SchedRequest) -> SchedOutcome {
    let mut refused = Vec::new();
    if let Some(cpus) = &req.cpus {
        let set = cpu_set(cpus);
        // SAFETY: sched_setaffinity reads the set we own.
        if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0
        {
            refused.push(format!("CPU set {cpus:?}: {}", errno_text()));
        }
    }
    let mut memory_locked = false;
    if req.policy == SchedPolicy::Fifo {
        match lock_memory() {
            Ok(()) => memory_locked = true,
            Err(why) => refused.push(why),
        }
        if let Err(why) = set_fifo(req.priority) {
            refused.push(why);
        }
        if let Err(why) = hold_zero_wakeup_latency() {
            refused.push(why);
        }
    } else {
        // SAFETY: sched_param is plain data; SCHED_OTHER takes priority 0.
        let param = libc::sched_param { sched_priority: 0 };
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    }
    let mut got = observe(std::process::id() as i32).unwrap_or_default();
    got.memory_locked = memory_locked;
    got.zero_wakeup_latency = WAKEUP_LATENCY.get().is_some();
    got.refused = refused;
    got
}

fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler reads the param we own; 0 is this thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        return Ok(());
    }
    let err = errno_text();
    let rtprio = rlimit(libc::RLIMIT_RTPRIO);
    Err(format!(
        "SCHED_FIFO priority {priority}: {err} (RLIMIT_RTPRIO {}, CAP_SYS_NICE {}; allow with \
         root or CAP_SYS_NICE, or `ulimit -r {priority}` / `rtprio {priority}` in \
         /etc/security/limits.conf)",
        rtprio.map_or("unlimited".into(), |r| r.to_string()),
        if has_capability(CAP_SYS_NICE) {
            "yes"
        } else {
            "no"
        },
    ))
}

/// Asks that no CPU idles in a state slower to leave than 0 us, for as long as this process
/// lives. A kernel without PM QoS (no device) is not a refusal: there is nothing to ask.
fn hold_zero_wakeup_latency() -> Result<(), String> {
    if WAKEUP_LATENCY.get().is_some() {
        return Ok(());
    }
    let opened = std::fs::OpenOptions::new()
        .write(true)
        .open(CPU_DMA_LATENCY);
    let mut file = match opened {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(format!(
                "{CPU_DMA_LATENCY}: {e}, idle CPUs may halt (allow with root)"
            ))
        }
    };
    file.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("{CPU_DMA_LATENCY}: {e}, idle CPUs may halt"))?;
    let _ = WAKEUP_LATENCY.set(file);
    Ok(())
}

/// Locks current and future memory and pre-faults the stack. With a finite RLIMIT_MEMLOCK and
/// no CAP_IPC_LOCK it does not try: MCL_FUTURE would make later mappings (shared memory, heap)
/// fail once the limit is reached, which is worse than page faults.
fn lock_memory() -> Result<(), String> {
    let limit = rlimit(libc::RLIMIT_MEMLOCK);
    if let Some(kib) = limit
        .filter(|_| !has_capability(CAP_IPC_LOCK))
        .map(|b| b / 1024)
    {
        return Err(format!(
            "mlockall: RLIMIT_MEMLOCK is {kib} KiB and no CAP_IPC_LOCK, memory not locked \
             (allow with root or CAP_IPC_LOCK, or `ulimit -l unlimited`)"
        ));
    }
    // SAFETY: mlockall has no memory-safety preconditions.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(format!(
            "mlockall: {} (allow with CAP_IPC_LOCK or `ulimit -l unlimited`)",
            errno_text()
        ));
    }
    prefault_stack();
    Ok(())
}

#[inline(never)]
fn prefault_stack() {
    let mut stack = [0u8; PREFAULT_STACK_BYTES];
    // Touch one byte per page; black_box keeps the writes.
    for i in (0..stack.len()).step_by(4096) {
        stack[i] = 1;
    }
    std::hint::black_box(&mut stack);
}

/// The soft limit of `resource`; `None` when unlimited.
fn rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit fills the struct we own.
    unsafe { libc::getrlimit(resource, &mut r) };
    (r.rlim_cur != libc::RLIM_INFINITY).then_some(r.rlim_cur)
}

/// True if this process has capability `cap` in its effective set.
fn has_capability(cap: u32) -> bool {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status_field(&status, "CapEff:")
        .and_then(|hex| u64::from_str_radix(hex, 16).ok())
        .is_some_and(|eff| eff & (1 << cap) != 0)
}

fn status_field<'a>(status: &'a str, key: &str) -> Option<&'a str> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .map(str::trim)
}

/// The CPU set of `cpus` (numbers beyond a `cpu_set_t` are left out).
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

/// Puts the calling thread behind a run's ECUs and its recording loop: nice `nice` (19 is the
/// time-sharing scheduler's lowest weight), and off the CPUs in `avoid` (those a run pins its
/// chain to) if its CPU set keeps another. For the supervisor's helper threads (the MCAP writer,
/// the live dashboard). Best effort: what the kernel refuses leaves the thread as it was.
pub fn lower_this_thread(nice: i32, avoid: &[usize]) {
    let capacity = 8 * std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: setpriority and sched_{get,set}affinity on this thread only (gettid, 0) with a
    // cpu_set_t we own; CPU_CLR touches bits within it (cpu < capacity is checked).
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, nice);
        if avoid.is_empty() {
            return;
        }
        let size = std::mem::size_of::<libc::cpu_set_t>();
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return;
        }
        for &cpu in avoid.iter().filter(|&&c| c < capacity) {
            libc::CPU_CLR(cpu, &mut set);
        }
        if libc::CPU_COUNT(&set) > 0 {
            libc::sched_setaffinity(0, size, &set);
        }
    }
}

/// Policy, priority, locked memory and CPU set of process `pid`, from `/proc` (any process,
/// also one that does not report itself); `None` if it is gone.
pub fn observe(pid: i32) -> Option<SchedOutcome> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    // Fields after the command name (which may hold spaces): state is field 3; rt_priority 40,
    // policy 41 (proc(5)).
    let rest: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let field = |n: usize| rest.get(n - 3).and_then(|f| f.parse::<i64>().ok());
    let policy = match field(41)? as i32 {
        libc::SCHED_OTHER => "other",
        libc::SCHED_FIFO => "fifo",
        libc::SCHED_RR => "rr",
        libc::SCHED_BATCH => "batch",
        libc::SCHED_IDLE => "idle",
        _ => "unknown",
    };
    let locked_kib = status_field(&status, "VmLck:")
        .and_then(|v| v.trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0);
    let cpus = status_field(&status, "Cpus_allowed_list:")
        .map(parse_cpu_list)
        .unwrap_or_default();
    Some(SchedOutcome {
        policy: policy.into(),
        priority: field(40)? as i32,
        locked_kib,
        memory_locked: locked_kib > 0,
        // Not visible in /proc; only the process's own report knows.
        zero_wakeup_latency: false,
        cpus,
        refused: Vec::new(),
        transport_priority: None,
    })
}

/// `0-2,5` -> [0, 1, 2, 5].
pub fn parse_cpu_list(list: &str) -> Vec<usize> {
    list.split(',')
        .filter_map(|part| match part.trim().split_once('-') {
            Some((a, b)) => Some((a.parse().ok()?..=b.parse().ok()?).collect::<Vec<_>>()),
            None => part.trim().parse().ok().map(|c| vec![c]),
        })
        .flatten()
        .collect()
}

/// Where an ECU writes its [`SchedOutcome`]: `<config>.sched.json`.
pub fn outcome_path(config: &Path) -> PathBuf {
    let mut p = config.as_os_str().to_owned();
    p.push(".sched.json");
    p.into()
}

/// Puts every thread of this process but the calling one under SCHED_FIFO `priority` (the
/// threads a library started, e.g. zenoh's runtime; threads they start later inherit it).
/// Returns how many threads it set; the first refusal is an error naming the thread.
pub fn set_other_threads_fifo(priority: i32) -> Result<usize, String> {
    // SAFETY: gettid has no preconditions.
    let me = unsafe { libc::gettid() };
    let tasks =
        std::fs::read_dir("/proc/self/task").map_err(|e| format!("/proc/self/task: {e}"))?;
    let mut set = 0;
    for tid in tasks.filter_map(|t| t.ok()?.file_name().to_str()?.parse::<libc::pid_t>().ok()) {
        if tid == me {
            continue;
        }
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: sched_setscheduler reads the param we own; a thread that ended meanwhile
        // gives ESRCH, which is skipped.
        if unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) } == 0 {
            set += 1;
        } else if std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH) {
            let name =
                std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).unwrap_or_default();
            return Err(format!(
                "SCHED_FIFO priority {priority} for thread {tid} ({}): {}",
                name.trim(),
                errno_text()
            ));
        }
    }
    Ok(set)
}

/// True if this thread runs under a real-time policy (FIFO or RR): there `sched_yield` only
/// lets equal priorities run, so a poll loop must sleep to let a lower-priority peer in.
pub fn this_thread_is_realtime() -> bool {
    // SAFETY: sched_getscheduler has no preconditions.
    let p = unsafe { libc::sched_getscheduler(0) };
    p == libc::SCHED_FIFO || p == libc::SCHED_RR
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_lowered_thread_is_nice_and_off_the_avoided_cpu_when_another_remains() {
        let (nice, cpus) = std::thread::spawn(|| {
            lower_this_thread(19, &[0]);
            // SAFETY: getpriority reads this thread's nice value.
            let nice = unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as _) };
            (nice, observe_thread_cpus())
        })
        .join()
        .unwrap();
        assert_eq!(nice, 19);
        let all = observe(std::process::id() as i32).unwrap().cpus;
        if all.len() > 1 {
            assert!(!cpus.contains(&0), "CPU 0 avoided: {cpus:?}");
            assert_eq!(cpus.len(), all.len() - 1);
        } else {
            assert_eq!(cpus, all, "the only CPU is kept");
        }
    }

    fn observe_thread_cpus() -> Vec<usize> {
        // SAFETY: sched_getaffinity fills the set we own; CPU_ISSET reads within it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect()
        }
    }
    use super::*;

    #[test]
    fn requests_round_trip_through_the_environment_format() {
        let r = SchedRequest {
            policy: SchedPolicy::Fifo,
            priority: 53,
            cpus: Some(vec![0, 1]),
            transport_priority: Some(54),
        };
        let env = r.env();
        assert_eq!(env[0], (ENV_SCHED, "fifo:53".to_string()));
        assert_eq!(env[2], (ENV_TRANSPORT_PRIORITY, "54".to_string()));
        let back = SchedRequest::parse(&env[0].1, Some(&env[1].1))
            .and_then(|b| b.with_transport(Some(&env[2].1)));
        assert_eq!(back, Ok(r));
        let bad = SchedRequest::parse("fifo:53", None).and_then(|b| b.with_transport(Some("0")));
        assert!(bad.unwrap_err().contains(ENV_TRANSPORT_PRIORITY));
        let other = SchedRequest::parse("other", None).and_then(|b| b.with_transport(Some("54")));
        assert_eq!(other.unwrap().transport_priority, None, "fifo only");
        let other = SchedRequest::parse("other", None).unwrap();
        assert_eq!((other.policy, other.cpus), (SchedPolicy::Other, None));
        for bad in ["fifo:0", "fifo:100", "fifo", "rr:5", ""] {
            let e = SchedRequest::parse(bad, None).unwrap_err();
            assert!(e.contains(ENV_SCHED), "{e}");
        }
        assert!(SchedRequest::parse("other", Some("0,x")).is_err());
    }

    #[test]
    fn cpu_lists_parse_like_the_kernel_prints_them() {
        assert_eq!(parse_cpu_list("0-2,5"), vec![0, 1, 2, 5]);
        assert_eq!(parse_cpu_list("1"), vec![1]);
    }

    #[test]
    fn this_process_is_observed_as_it_runs() {
        let me = observe(std::process::id() as i32).unwrap();
        // SAFETY: sched_getscheduler has no preconditions.
        let policy = unsafe { libc::sched_getscheduler(0) };
        let expected = if policy == libc::SCHED_FIFO {
            "fifo"
        } else {
            "other"
        };
        assert_eq!(me.policy, expected);
        assert!(!me.cpus.is_empty());
    }
}

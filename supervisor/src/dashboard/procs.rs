//! CPU share and scheduler of the ECU processes, read from /proc and sched_getscheduler by the
//! dashboard's thread (never by the recording loop).

use crate::run::live::EcuStatus;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// How often CPU times are sampled (a share needs a span of time).
const PERIOD: Duration = Duration::from_secs(1);

/// Per pid: CPU share of one core over the last period, and the scheduler.
#[derive(Default)]
pub struct ProcStats {
    last: HashMap<i32, (u64, Instant)>,
    pub cpu_pct: HashMap<i32, f64>,
    pub sched: HashMap<i32, String>,
    sampled: Option<Instant>,
}

/// utime + stime of `pid` in clock ticks.
fn cpu_ticks(pid: i32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) in parentheses.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // rest starts at field 3 (state): utime is field 14, stime 15.
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// `other`, `fifo 50`, ... for `pid`.
fn scheduler(pid: i32) -> String {
    // SAFETY: sched_getscheduler/sched_getparam only read the scheduling of `pid`.
    let policy = unsafe { libc::sched_getscheduler(pid) };
    let mut param = libc::sched_param { sched_priority: 0 };
    let prio = match unsafe { libc::sched_getparam(pid, &mut param) } {
        0 => param.sched_priority,
        _ => 0,
    };
    match policy {
        libc::SCHED_OTHER => "other".into(),
        libc::SCHED_FIFO => format!("fifo {prio}"),
        libc::SCHED_RR => format!("rr {prio}"),
        libc::SCHED_BATCH => "batch".into(),
        libc::SCHED_IDLE => "idle".into(),
        -1 => "-".into(),
        p => format!("policy {p}"),
    }
}

impl ProcStats {
    /// Samples the running ECUs of `ecus` once a [`PERIOD`]; true when it did.
    pub fn refresh(&mut self, ecus: &[EcuStatus]) -> bool {
        if self.sampled.is_some_and(|t| t.elapsed() < PERIOD) {
            return false;
        }
        self.sampled = Some(Instant::now());
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
        for e in ecus.iter().filter(|e| e.exit.is_none()) {
            let now = Instant::now();
            let Some(ticks) = cpu_ticks(e.pid) else {
                continue;
            };
            if let Some((t0, at)) = self.last.insert(e.pid, (ticks, now)) {
                let wall = now.duration_since(at).as_secs_f64();
                if wall > 0.0 {
                    let share = ticks.saturating_sub(t0) as f64 / hz / wall * 100.0;
                    self.cpu_pct.insert(e.pid, share);
                }
            }
            self.sched.insert(e.pid, scheduler(e.pid));
        }
        true
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn this_process_has_cpu_ticks_and_a_scheduler() {
        let pid = std::process::id() as i32;
        assert!(super::cpu_ticks(pid).is_some());
        let s = super::scheduler(pid);
        assert!(
            ["other", "fifo", "rr", "batch", "idle"]
                .iter()
                .any(|p| s.starts_with(p)),
            "{s}"
        );
    }
}

//! Real-time scheduling policy of a realtime run: which ECU asks for which priority and CPU
//! set (the ECU applies it itself, `bus::rt_sched`), and what each one actually got.
//!
//! Priorities by role, from the `[timing] priority` base P: plant P+3 (it keeps the clock of
//! the loop), the scenario's active controller P+2, standbys P+1, the disturbance ECU P (it
//! publishes half a sample ahead, so it can wait); an ECU's transport threads (zenoh's, when
//! signals cross hosts) P+4, above them all. The supervisor and its recorder stay
//! time-sharing: they are off the per-sample path.

use super::launch::{EcuCommand, EcuProcess};
use bus::lockstep::Role;
use bus::rt_sched::{RoleCpus, SchedOutcome, SchedPolicy, SchedRequest, SchedSpec};
use std::path::{Path, PathBuf};

use crate::scenario::{Scenario, TimeMode};

/// Priority above the base of each role.
fn priority_offset(role: Role, active: usize) -> i32 {
    match role {
        Role::Plant => 3,
        Role::Controller(i) if i as usize == active => 2,
        Role::Controller(_) => 1,
        Role::Disturbance => 0,
    }
}

fn role_cpus(cpus: &RoleCpus, role: Role, active: usize) -> Option<Vec<usize>> {
    match role {
        Role::Plant => cpus.plant.clone(),
        Role::Controller(i) if i as usize == active => cpus.active.clone(),
        Role::Controller(_) => cpus.standby.clone(),
        Role::Disturbance => cpus.disturbance.clone(),
    }
}

/// What the ECU of `role` is asked for.
pub fn request(spec: &SchedSpec, role: Role, active: usize) -> SchedRequest {
    SchedRequest {
        policy: spec.policy,
        priority: match spec.policy {
            SchedPolicy::Fifo => spec.priority + priority_offset(role, active),
            SchedPolicy::Other => 0,
        },
        cpus: role_cpus(&spec.cpus, role, active),
        transport_priority: (spec.policy == SchedPolicy::Fifo)
            .then(|| (spec.priority + TRANSPORT_OFFSET).min(MAX_PRIORITY)),
    }
}

/// The transport threads (zenoh's, in a run across hosts) run above every role: one above
/// the plant's P+3 (`bus::rt_sched::SchedRequest::transport_priority`).
const TRANSPORT_OFFSET: i32 = 4;
const MAX_PRIORITY: i32 = 99;

/// The CPUs a network run of `sc` pins its chain to: a lockstep run's `--pin` CPU, a realtime
/// run's `[timing.cpus]` lists together; empty when nothing is pinned. The supervisor's helper
/// threads (the MCAP writer, the live dashboard) keep off them.
pub fn chain_cpus(sc: &Scenario, pin: Option<usize>) -> Vec<usize> {
    let mut cpus: Vec<usize> = match sc.timing.mode {
        TimeMode::Lockstep => pin.into_iter().collect(),
        TimeMode::Realtime => {
            let c = sc.sched().cpus;
            [c.plant, c.active, c.standby, c.disturbance]
                .into_iter()
                .flatten()
                .flatten()
                .collect()
        }
    };
    cpus.sort_unstable();
    cpus.dedup();
    cpus
}

/// What the ECU with `config` and `pid` runs with: its own report (which names what was
/// refused) if it wrote one, else what `/proc` shows (an external ECU that does not report).
pub(super) fn outcome(config: &Path, pid: i32) -> Option<SchedOutcome> {
    let path = bus::rt_sched::outcome_path(config);
    if let Some(own) = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
    {
        return Some(own);
    }
    let seen = bus::rt_sched::observe(pid)?;
    if let Ok(text) = serde_json::to_string(&seen) {
        let _ = std::fs::write(&path, text);
    }
    Some(seen)
}

/// Records in `procs` what each ECU of `plan` (started as `procs`, in the same order) runs
/// with; an outcome only `/proc` showed is also written beside the config, as a built-in ECU
/// writes its own.
pub(super) fn observe_sched(plan: &[(EcuCommand, PathBuf)], procs: &mut [EcuProcess]) {
    // An ECU on another host has no /proc here; its agent's host is not observed.
    for ((_, config), p) in plan.iter().zip(procs).filter(|(_, p)| p.remote.is_none()) {
        p.sched = outcome(config, p.pid);
    }
}

/// Samples resident memory [`RSS_MARGIN_S`] into a run and as long before its end: an ECU
/// sets up its loop state after START and tears it down after its last sample (measured: the
/// plant grows by about 16 MB within its first second, then stays flat), so growth is
/// counted between two instants of the steady state.
pub(super) struct RssProbe {
    start_step: u64,
    end_step: u64,
    taken: u8,
}

/// Seconds after the start and before the end of a run at which resident memory is sampled.
pub const RSS_MARGIN_S: f64 = 1.0;

impl RssProbe {
    pub fn new(ts_s: f64, steps: u64) -> Self {
        let margin = ((RSS_MARGIN_S / ts_s).ceil() as u64).min(steps / 4);
        Self {
            start_step: margin,
            end_step: steps - margin,
            taken: 0,
        }
    }

    /// Takes the start and the end sample once `recorded` samples are in.
    pub fn poll(&mut self, recorded: u64, procs: &mut [EcuProcess]) {
        if self.taken == 0 && recorded >= self.start_step {
            self.taken = 1;
            for p in procs
                .iter_mut()
                .filter(|p| p.exit.is_none() && p.remote.is_none())
            {
                p.rss_start_kib = rss_kib(p.pid);
            }
        }
        if self.taken == 1 && recorded >= self.end_step {
            self.taken = 2;
            for p in procs
                .iter_mut()
                .filter(|p| p.exit.is_none() && p.remote.is_none())
            {
                p.rss_end_kib = rss_kib(p.pid);
            }
        }
    }
}

/// Resident memory (VmRSS) of process `pid` in KiB.
pub fn rss_kib(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// True if two refusals say the same, up to the SCHED_FIFO priority they name.
fn same_reason(a: &str, b: &str) -> bool {
    let fifo = "SCHED_FIFO priority";
    if a.starts_with(fifo) && b.starts_with(fifo) {
        let no_digits = |s: &str| s.replace(|c: char| c.is_ascii_digit(), "");
        no_digits(a) == no_digits(b)
    } else {
        a == b
    }
}

/// The one warning line of a run whose ECUs did not all get what they asked for, or `None`.
pub(super) fn refusal_warning<'a>(
    spec: &SchedSpec,
    procs: impl IntoIterator<Item = &'a EcuProcess>,
) -> Option<String> {
    let procs: Vec<&EcuProcess> = procs.into_iter().collect();
    let wanted = spec.policy.name();
    let short: Vec<&str> = procs
        .iter()
        .filter(|p| p.sched.as_ref().is_some_and(|o| o.policy != wanted))
        .map(|p| p.label.as_str())
        .collect();
    let refused: Vec<&str> = procs
        .iter()
        .filter_map(|p| p.sched.as_ref())
        .flat_map(|o| o.refused.iter().map(String::as_str))
        .collect();
    if short.is_empty() && refused.is_empty() {
        return None;
    }
    // Every ECU is refused for the same reason as a rule: name each reason once. Priority
    // refusals differ only in the priority; the first is the plant's, the highest, whose
    // `ulimit -r` allows them all.
    let mut reasons: Vec<&str> = Vec::new();
    for r in refused {
        if !reasons.iter().any(|seen| same_reason(seen, r)) {
            reasons.push(r);
        }
    }
    let under = if short.is_empty() {
        String::new()
    } else {
        format!("{} run(s) under the normal scheduler; ", short.join(", "))
    };
    Some(format!(
        "realtime set-up refused, the run goes on: {under}{}",
        reasons.join("; ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn priorities_follow_the_roles() {
        let spec = SchedSpec {
            policy: SchedPolicy::Fifo,
            priority: 50,
            cpus: RoleCpus {
                standby: Some(vec![1]),
                ..RoleCpus::default()
            },
        };
        let p = |role| request(&spec, role, 1).priority;
        assert_eq!(p(Role::Plant), 53);
        assert_eq!(p(Role::Controller(1)), 52);
        assert_eq!(p(Role::Controller(0)), 51);
        assert_eq!(p(Role::Disturbance), 50);
        assert_eq!(request(&spec, Role::Controller(0), 1).cpus, Some(vec![1]));
        assert_eq!(request(&spec, Role::Plant, 1).cpus, None);
        let other = SchedSpec {
            policy: SchedPolicy::Other,
            ..spec
        };
        assert_eq!(request(&other, Role::Plant, 0).priority, 0);
    }

    #[test]
    fn one_warning_names_who_and_why_once() {
        let spec = SchedSpec::default();
        let refused = |p: &str, prio: i32| SchedOutcome {
            policy: p.into(),
            refused: vec![format!(
                "SCHED_FIFO priority {prio}: Operation not permitted (`ulimit -r {prio}`)"
            )],
            ..SchedOutcome::default()
        };
        let proc_with = |label: &str, sched: SchedOutcome| EcuProcess {
            label: label.into(),
            role: Role::Plant,
            pid: 0,
            exit: None,
            cpu: std::time::Duration::ZERO,
            remote: None,
            sched: Some(sched),
            rss_start_kib: None,
            rss_end_kib: None,
        };
        let got = vec![
            proc_with("plant", refused("other", 53)),
            proc_with("disturbance", refused("other", 50)),
        ];
        let w = refusal_warning(&spec, &got).unwrap();
        assert!(
            w.contains("plant, disturbance run(s) under the normal scheduler"),
            "{w}"
        );
        assert_eq!(w.matches("Operation not permitted").count(), 1, "{w}");
        assert!(
            w.contains("`ulimit -r 53`"),
            "the plant's, highest, priority: {w}"
        );
        let fine = SchedOutcome {
            policy: "fifo".into(),
            ..SchedOutcome::default()
        };
        assert_eq!(refusal_warning(&spec, &[proc_with("plant", fine)]), None);
    }
}

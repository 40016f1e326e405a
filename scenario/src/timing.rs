//! Time: the sample time and plant substep (the time base of every run), and `[timing]`, how
//! time passes in a run (lockstep or realtime, with the realtime periods and deadline policy).

use crate::error::{ScenarioError, Source};
use bus::rt_sched::{RoleCpus, SchedPolicy, SchedSpec};
use serde::{Deserialize, Serialize};

/// How time passes in a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeMode {
    /// Deterministic, as fast as possible (default).
    #[default]
    Lockstep,
    /// Every ECU on its own wall-clock period.
    Realtime,
}

/// What to do when a command misses its deadline (realtime).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeadlinePolicy {
    /// Keep the last command.
    #[default]
    Hold,
    /// Switch to the standby controller.
    Failover,
    /// Brake to a stop.
    SafeStop,
    /// End the run with an error.
    Abort,
}

/// `[timing]`. The realtime keys are ignored in lockstep (which has no wall-clock periods).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingSpec {
    pub mode: TimeMode,
    pub deadline_policy: DeadlinePolicy,
    /// Realtime plant tick = integration substep (default `plant.substep_s`); divides Ts.
    pub plant_period_ms: Option<f64>,
    /// Period of the wind/slope signal (default 100 ms); a multiple of Ts.
    pub disturbance_period_ms: Option<f64>,
    /// A command for sample k must arrive by t_k + deadline (default Ts); in (0, Ts].
    pub deadline_ms: Option<f64>,
    /// Receivers wake this long before a sample is due, then poll (default 50 us).
    pub spin_margin_us: Option<f64>,
    /// Longest poll of the plant for the active command after y(k) (default 1000 us).
    pub spin_max_us: Option<f64>,
    /// Poll without yielding the CPU until this long past the due time (default 100 us under
    /// fifo, 0 under other); then a FIFO controller blocks, the others let go between polls.
    pub bare_spin_us: Option<f64>,
    /// Run a bounded CPU load (`supervisor::stress`) during the run.
    pub stress: bool,
    /// Stress threads (default: one per CPU).
    pub stress_workers: Option<usize>,
    /// Lockstep: stop the run when no step completes for this long, naming the ECU the plant
    /// waits for (default [`DEFAULT_PROGRESS_TIMEOUT_S`]).
    pub progress_timeout_s: Option<f64>,
    /// Realtime ECUs' scheduling policy: `fifo` (default) or `other` (time-sharing).
    pub scheduler: SchedPolicy,
    /// Base SCHED_FIFO priority (default 50): disturbance ECU P, standbys P+1, the active
    /// controller P+2, the plant P+3; 1 to 96.
    pub priority: Option<i32>,
    /// `[timing.cpus]`: CPUs per role (`plant`, `active`, `standby`, `disturbance`); a role not
    /// named runs on every CPU.
    pub cpus: RoleCpus,
}

pub const DEFAULT_PROGRESS_TIMEOUT_S: f64 = 10.0;
/// Finest plant substep.
pub const MIN_SUBSTEP_S: f64 = 1e-5;

impl TimingSpec {
    /// The progress watchdog's timeout, default filled in.
    pub fn progress_timeout(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(
            self.progress_timeout_s
                .unwrap_or(DEFAULT_PROGRESS_TIMEOUT_S),
        )
    }
}

/// The range of `progress_timeout_s` (a CLI override is checked against it too).
pub fn check_progress_timeout_s(v: f64) -> Result<f64, String> {
    if v.is_finite() && (0.1..=86_400.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v}: expected 0.1 to 86400 s"))
    }
}

/// Highest base priority: the plant runs 3 above it, at most 99.
pub const MAX_BASE_PRIORITY: i32 = 96;

pub const DEFAULT_DISTURBANCE_PERIOD_MS: f64 = 100.0;
pub const DEFAULT_SPIN_MARGIN_US: f64 = 50.0;
pub const DEFAULT_SPIN_MAX_US: f64 = 1000.0;
/// Under `scheduler = "fifo"`: covers the plant's usual tick lateness (p99 55 to 95 us on the
/// 2-vCPU VM), so y(k) is almost always seen by a poll, not a wake-up.
pub const DEFAULT_BARE_SPIN_US: f64 = 100.0;
/// Under `scheduler = "other"` a bare spin can keep a peer woken on the same CPU off it until
/// the next scheduler tick, so time-sharing receivers yield between polls from the start.
pub const DEFAULT_BARE_SPIN_OTHER_US: f64 = 0.0;

impl From<DeadlinePolicy> for bus::realtime::Policy {
    fn from(p: DeadlinePolicy) -> Self {
        match p {
            DeadlinePolicy::Hold => Self::Hold,
            DeadlinePolicy::Failover => Self::Failover,
            DeadlinePolicy::SafeStop => Self::SafeStop,
            DeadlinePolicy::Abort => Self::Abort,
        }
    }
}

/// `sample_time_s` and `plant.substep_s`: both in range, the substep dividing the sample time.
pub(crate) fn resolve_time_base(
    src: &Source,
    ts_s: f64,
    substep_s: f64,
) -> Result<(f64, f64), ScenarioError> {
    if !(ts_s.is_finite() && (1e-4..=1.0).contains(&ts_s)) {
        return Err(src.invalid(
            "sample_time_s",
            ts_s.to_string(),
            "expected a sample time in [0.0001, 1] s",
        ));
    }
    if !(substep_s.is_finite() && substep_s > 0.0 && substep_s <= ts_s) {
        return Err(src.invalid(
            "plant.substep_s",
            substep_s.to_string(),
            "expected a substep in (0, sample_time_s]",
        ));
    }
    // A finer substep multiplies the plant's work per sample (1e-9 s: 1e7 substeps a sample).
    if substep_s < MIN_SUBSTEP_S {
        return Err(src.invalid(
            "plant.substep_s",
            substep_s.to_string(),
            "expected a substep of at least 0.00001 s (10 us)",
        ));
    }
    let ratio = ts_s / substep_s;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio {
        return Err(src.invalid(
            "plant.substep_s",
            format!("{substep_s} (default 0.001)"),
            &format!("expected a substep that divides sample_time_s = {ts_s}: change one of them"),
        ));
    }
    Ok((ts_s, substep_s))
}

/// Checks the `[timing]` keys against the sample time and the number of controllers.
pub(crate) fn validate(
    src: &Source,
    t: &TimingSpec,
    ts_s: f64,
    controllers: usize,
) -> Result<(), ScenarioError> {
    validate_periods(src, t, ts_s * 1e3)?;
    validate_spins(src, t, ts_s * 1e3)?;
    if let Some(v) = t.progress_timeout_s {
        check_progress_timeout_s(v).map_err(|_| {
            src.invalid(
                "timing.progress_timeout_s",
                v.to_string(),
                "expected 0.1 to 86400 s",
            )
        })?;
    }
    validate_sched(src, t)?;
    if let Some(w) = t.stress_workers {
        if !(1..=64).contains(&w) {
            return Err(src.invalid(
                "timing.stress_workers",
                w.to_string(),
                "expected 1 to 64 threads",
            ));
        }
    }
    if t.deadline_policy == DeadlinePolicy::Failover && controllers < 2 {
        return Err(src.invalid(
            "timing.deadline_policy",
            "\"failover\"".into(),
            "expected a standby controller to fail over to (define a second [controllers.NAME])",
        ));
    }
    Ok(())
}

/// The plant and disturbance periods and the deadline, against Ts in ms.
fn validate_periods(src: &Source, t: &TimingSpec, ts_ms: f64) -> Result<(), ScenarioError> {
    // Whether `a` divides `b` a whole number (>= 1) of times.
    let divides = |a: f64, b: f64| {
        let r = b / a;
        (r - r.round()).abs() <= 1e-9 * r.max(1.0) && r.round() >= 1.0
    };
    if let Some(p) = t.plant_period_ms {
        if !(p.is_finite() && p >= 0.1 && divides(p, ts_ms)) {
            return Err(src.invalid(
                "timing.plant_period_ms",
                p.to_string(),
                "expected a period of at least 0.1 ms that divides sample_time_s",
            ));
        }
    }
    if let Some(d) = t.disturbance_period_ms {
        if !(d.is_finite() && d > 0.0 && divides(ts_ms, d)) {
            return Err(src.invalid(
                "timing.disturbance_period_ms",
                d.to_string(),
                "expected a positive multiple of sample_time_s",
            ));
        }
    }
    if let Some(d) = t.deadline_ms {
        if !(d.is_finite() && d > 0.0 && d <= ts_ms + 1e-9) {
            return Err(src.invalid(
                "timing.deadline_ms",
                d.to_string(),
                "expected a deadline in (0, sample_time_s]",
            ));
        }
    }
    Ok(())
}

/// The receivers' spin margins: each from 0 to one sample time.
fn validate_spins(src: &Source, t: &TimingSpec, ts_ms: f64) -> Result<(), ScenarioError> {
    for (key, v) in [
        ("timing.spin_margin_us", t.spin_margin_us),
        ("timing.spin_max_us", t.spin_max_us),
        ("timing.bare_spin_us", t.bare_spin_us),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && (0.0..=ts_ms * 1e3).contains(&v)) {
                return Err(src.invalid(key, v.to_string(), "expected 0 to one sample time in us"));
            }
        }
    }
    Ok(())
}

/// The base priority and the CPU lists (non-empty, each CPU within a `cpu_set_t`). Whether
/// the host has those CPUs is the ECU's to find out: a refused CPU set is a warning, not an
/// error, as a refused priority is.
fn validate_sched(src: &Source, t: &TimingSpec) -> Result<(), ScenarioError> {
    if let Some(p) = t.priority {
        if !(1..=MAX_BASE_PRIORITY).contains(&p) {
            return Err(src.invalid(
                "timing.priority",
                p.to_string(),
                &format!("expected a base priority of 1 to {MAX_BASE_PRIORITY} (the plant runs 3 above it, at most 99)"),
            ));
        }
    }
    let c = &t.cpus;
    let roles = [
        ("plant", &c.plant),
        ("active", &c.active),
        ("standby", &c.standby),
        ("disturbance", &c.disturbance),
    ];
    let capacity = 8 * std::mem::size_of::<libc::cpu_set_t>();
    for (role, cpus) in roles {
        let Some(cpus) = cpus else { continue };
        if cpus.is_empty() || cpus.iter().any(|&cpu| cpu >= capacity) {
            return Err(src.invalid(
                &format!("timing.cpus.{role}"),
                format!("{cpus:?}"),
                &format!("expected a non-empty list of CPU numbers below {capacity}"),
            ));
        }
    }
    Ok(())
}

/// The realtime ECUs' scheduling, defaults filled in.
pub(crate) fn sched_spec(t: &TimingSpec) -> SchedSpec {
    SchedSpec {
        policy: t.scheduler,
        priority: t.priority.unwrap_or(bus::rt_sched::DEFAULT_PRIORITY),
        cpus: t.cpus.clone(),
    }
}

/// The realtime periods and policy in integer nanoseconds, defaults filled in.
pub(crate) fn rt_timing(t: &TimingSpec, ts_s: f64, substep_s: f64) -> bus::realtime::RtTiming {
    let ns = |ms: f64| (ms * 1e6).round() as u64;
    let ts_ns = ns(ts_s * 1e3);
    bus::realtime::RtTiming {
        ts_ns,
        plant_period_ns: ns(t.plant_period_ms.unwrap_or(substep_s * 1e3)),
        disturbance_period_ns: ns(t
            .disturbance_period_ms
            .unwrap_or(default_disturbance_ms(ts_s))),
        deadline_ns: t.deadline_ms.map_or(ts_ns, ns),
        policy: t.deadline_policy.into(),
        spin_margin_ns: ns(t.spin_margin_us.unwrap_or(DEFAULT_SPIN_MARGIN_US) * 1e-3),
        spin_max_ns: ns(t.spin_max_us.unwrap_or(DEFAULT_SPIN_MAX_US) * 1e-3),
        bare_spin_ns: ns(t.bare_spin_us.unwrap_or(match t.scheduler {
            SchedPolicy::Fifo => DEFAULT_BARE_SPIN_US,
            SchedPolicy::Other => DEFAULT_BARE_SPIN_OTHER_US,
        }) * 1e-3),
    }
}

/// 100 ms, or the sample time if that is longer.
fn default_disturbance_ms(ts_s: f64) -> f64 {
    let ts_ms = ts_s * 1e3;
    (DEFAULT_DISTURBANCE_PERIOD_MS / ts_ms).round().max(1.0) * ts_ms
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::source;

    fn time_base_err(ts_s: f64, substep_s: f64) -> String {
        resolve_time_base(&source(), ts_s, substep_s)
            .unwrap_err()
            .to_string()
    }

    fn timing_err(t: TimingSpec, controllers: usize) -> String {
        validate(&source(), &t, 0.01, controllers)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn time_base_accepts_dividing_substeps() {
        assert_eq!(
            resolve_time_base(&source(), 0.01, 0.001).unwrap(),
            (0.01, 0.001)
        );
        assert_eq!(resolve_time_base(&source(), 1.0, 1.0).unwrap(), (1.0, 1.0));
        assert_eq!(
            resolve_time_base(&source(), 1e-4, 1e-5).unwrap(),
            (1e-4, 1e-5)
        );
    }

    #[test]
    fn time_base_errors_name_key_and_value() {
        for ts_s in [0.0, -1.0, 2.0, f64::NAN, 5e-5] {
            let err = time_base_err(ts_s, 1e-5);
            assert!(
                err.starts_with("scenarios/test.toml: `sample_time_s` = "),
                "{err}"
            );
        }
        assert_eq!(
            time_base_err(0.01, 0.02),
            "scenarios/test.toml: `plant.substep_s` = 0.02: expected a substep in (0, sample_time_s]"
        );
        assert!(time_base_err(0.01, 0.0).contains("`plant.substep_s` = 0:"));
        assert_eq!(
            time_base_err(0.01, 0.003),
            "scenarios/test.toml: `plant.substep_s` = 0.003 (default 0.001): expected a substep \
             that divides sample_time_s = 0.01: change one of them"
        );
    }

    #[test]
    fn timing_defaults_are_valid_and_fill_the_realtime_periods() {
        validate(&source(), &TimingSpec::default(), 0.01, 1).unwrap();
        let t = rt_timing(&TimingSpec::default(), 0.01, 0.001);
        assert_eq!(t.ts_ns, 10_000_000);
        assert_eq!(t.plant_period_ns, 1_000_000);
        assert_eq!(t.disturbance_period_ns, 100_000_000);
        assert_eq!(t.deadline_ns, t.ts_ns);
        assert_eq!(
            (t.spin_margin_ns, t.spin_max_ns, t.bare_spin_ns),
            (50_000, 1_000_000, 100_000)
        );
        let other = TimingSpec {
            scheduler: SchedPolicy::Other,
            ..Default::default()
        };
        assert_eq!(rt_timing(&other, 0.01, 0.001).bare_spin_ns, 0);
        assert_eq!(t.policy, bus::realtime::Policy::Hold);
        // A sample time above 100 ms is its own disturbance period.
        assert_eq!(
            rt_timing(&TimingSpec::default(), 0.3, 0.001).disturbance_period_ns,
            300_000_000
        );
    }

    #[test]
    fn timing_values_given_are_kept() {
        let t = TimingSpec {
            plant_period_ms: Some(2.0),
            disturbance_period_ms: Some(50.0),
            deadline_ms: Some(5.0),
            spin_margin_us: Some(10.0),
            bare_spin_us: Some(50.0),
            deadline_policy: DeadlinePolicy::Failover,
            stress_workers: Some(4),
            ..Default::default()
        };
        validate(&source(), &t, 0.01, 2).unwrap();
        let rt = rt_timing(&t, 0.01, 0.001);
        assert_eq!(rt.plant_period_ns, 2_000_000);
        assert_eq!(rt.disturbance_period_ns, 50_000_000);
        assert_eq!(rt.deadline_ns, 5_000_000);
        assert_eq!((rt.spin_margin_ns, rt.bare_spin_ns), (10_000, 50_000));
        assert_eq!(rt.policy, bus::realtime::Policy::Failover);
    }

    #[test]
    fn each_timing_key_out_of_range_is_named() {
        let cases: [(TimingSpec, &str); 8] = [
            (
                TimingSpec {
                    plant_period_ms: Some(3.0),
                    ..Default::default()
                },
                "`timing.plant_period_ms` = 3:",
            ),
            (
                TimingSpec {
                    plant_period_ms: Some(0.05),
                    ..Default::default()
                },
                "`timing.plant_period_ms` = 0.05:",
            ),
            (
                TimingSpec {
                    disturbance_period_ms: Some(15.0),
                    ..Default::default()
                },
                "`timing.disturbance_period_ms` = 15:",
            ),
            (
                TimingSpec {
                    deadline_ms: Some(20.0),
                    ..Default::default()
                },
                "`timing.deadline_ms` = 20:",
            ),
            (
                TimingSpec {
                    spin_margin_us: Some(-1.0),
                    ..Default::default()
                },
                "`timing.spin_margin_us` = -1:",
            ),
            (
                TimingSpec {
                    spin_max_us: Some(20_000.0),
                    ..Default::default()
                },
                "`timing.spin_max_us` = 20000:",
            ),
            (
                TimingSpec {
                    bare_spin_us: Some(f64::NAN),
                    ..Default::default()
                },
                "`timing.bare_spin_us` = NaN:",
            ),
            (
                TimingSpec {
                    stress_workers: Some(0),
                    ..Default::default()
                },
                "`timing.stress_workers` = 0:",
            ),
        ];
        for (t, expected) in cases {
            let err = timing_err(t, 1);
            assert!(err.contains(expected), "{expected} not in {err}");
        }
    }

    #[test]
    fn scheduling_defaults_to_fifo_50_and_its_keys_are_validated() {
        let d = sched_spec(&TimingSpec::default());
        assert_eq!((d.policy, d.priority), (SchedPolicy::Fifo, 50));
        assert_eq!(d.cpus, RoleCpus::default());
        let t = TimingSpec {
            scheduler: SchedPolicy::Other,
            priority: Some(10),
            cpus: RoleCpus {
                plant: Some(vec![1]),
                ..Default::default()
            },
            ..Default::default()
        };
        validate(&source(), &t, 0.01, 1).unwrap();
        let s = sched_spec(&t);
        assert_eq!((s.policy, s.priority), (SchedPolicy::Other, 10));
        assert_eq!(s.cpus.plant, Some(vec![1]));
        for p in [0, 97] {
            let err = timing_err(
                TimingSpec {
                    priority: Some(p),
                    ..Default::default()
                },
                1,
            );
            assert!(
                err.contains(&format!(
                    "`timing.priority` = {p}: expected a base priority of 1 to 96"
                )),
                "{err}"
            );
        }
        for bad in [vec![], vec![0, 5000]] {
            let err = timing_err(
                TimingSpec {
                    cpus: RoleCpus {
                        standby: Some(bad.clone()),
                        ..Default::default()
                    },
                    ..Default::default()
                },
                1,
            );
            assert!(
                err.contains(&format!(
                    "`timing.cpus.standby` = {bad:?}: expected a non-empty list"
                )),
                "{err}"
            );
        }
    }

    #[test]
    fn failover_needs_a_standby() {
        let t = TimingSpec {
            deadline_policy: DeadlinePolicy::Failover,
            ..Default::default()
        };
        assert!(timing_err(t.clone(), 1)
            .contains("`timing.deadline_policy` = \"failover\": expected a standby"));
        validate(&source(), &t, 0.01, 2).unwrap();
    }
}

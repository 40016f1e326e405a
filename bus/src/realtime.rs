//! Realtime time: absolute periodic timers, period-jitter statistics, the sleep-then-spin
//! receive, and the deadline arbiter of the plant.
//!
//! Every ECU of a realtime run wakes at absolute instants `t0 + j * period` on CLOCK_MONOTONIC
//! (`clock_nanosleep(TIMER_ABSTIME)`, never `sleep(period)`, so errors do not accumulate); `t0`
//! is the instant of step 0, chosen by the supervisor and sent with `START`
//! ([`RunControl::swap_at_step`](crate::RunControl) carries it).
//!
//! The arrival of every periodic sample is known in advance, so a receiver sleeps until just
//! before it ([`RtTiming::spin_margin_ns`]) and then polls ([`spin_receive`]) for at most
//! [`RtTiming::spin_max_ns`] before falling back to a blocking wait: a blocking iceoryx2 wait
//! costs a wake-up of a halted (virtual) CPU per message, a timer wake-up that is early by the
//! margin does not show in the latency.

use crate::port::termination_requested;
use crate::signals::{monotonic_ns, plant_status, Command, NO_CONTROLLER};
use serde::{Deserialize, Serialize};

/// What to do when the active controller's command for a sample misses its deadline or is
/// rejected (NaN, infinite, out of range).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Keep the last applied command.
    #[default]
    Hold,
    /// Apply the standby controller's command for the same sample and make it active.
    Failover,
    /// Full brake until the end of the run.
    SafeStop,
    /// End the run with an error (hard real-time).
    Abort,
}

/// The realtime periods of a run, in integer nanoseconds, shared by every ECU's config.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtTiming {
    /// Sample time Ts: plant outputs, controllers and the reference.
    pub ts_ns: u64,
    /// Plant tick: one integration substep per tick; divides `ts_ns`.
    pub plant_period_ns: u64,
    /// Disturbance (wind, slope) publication period; a multiple of `ts_ns`.
    pub disturbance_period_ns: u64,
    /// A command for sample k must have arrived by `t_k + deadline_ns` (at most `ts_ns`).
    pub deadline_ns: u64,
    pub policy: Policy,
    /// A receiver wakes this long before a sample is due, then polls.
    pub spin_margin_ns: u64,
    /// Longest poll of the plant for the active command after y(k) before it ticks on.
    pub spin_max_ns: u64,
    /// Polls without yielding the CPU until this long past the due time (then a controller
    /// blocks, the plant lets go between polls).
    #[serde(default)]
    pub bare_spin_ns: u64,
}

impl RtTiming {
    /// How early reference and disturbance are published before the instant they belong to
    /// (they depend only on time; half a sample keeps them ahead of every reader).
    pub fn lead_ns(&self) -> u64 {
        self.ts_ns / 2
    }
}

/// Sleeps until `deadline_ns` on CLOCK_MONOTONIC (absolute); returns early only when
/// termination is requested.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: clock_nanosleep reads the timespec we own; no remainder is requested.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR || termination_requested() {
            return;
        }
    }
}

/// Asks the kernel for exact timer wake-ups (the default slack of a normal thread is 50 us).
pub fn tighten_timer_slack() {
    // SAFETY: prctl(PR_SET_TIMERSLACK) only changes this thread's timer slack.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
}

/// A histogram of durations: 1-us buckets below 1024 us, then one bucket per power of two
/// (exact max). Used for wake-up lateness (period jitter) and polled-link latency.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JitterStats {
    pub wakeups: u64,
    /// Counts per bucket (see the type's doc).
    pub buckets: Vec<u64>,
    pub max_late_ns: u64,
    pub sum_late_ns: u64,
    /// Values of a whole period or more (the ECU overran).
    pub overruns: u64,
}

const LINEAR_US: u64 = 1024;

impl JitterStats {
    /// An empty histogram with room for every bucket up to an hour, so recording never
    /// allocates inside a period.
    pub fn preallocated() -> Self {
        Self {
            buckets: Vec::with_capacity(LINEAR_US as usize + 32),
            ..Self::default()
        }
    }

    fn bucket(us: u64) -> usize {
        if us < LINEAR_US {
            us as usize
        } else {
            (LINEAR_US + u64::from(u64::BITS - (us / LINEAR_US).leading_zeros())) as usize
        }
    }

    /// Upper bound (us) of bucket `b`.
    fn upper_us(b: usize) -> f64 {
        let b = b as u64;
        if b < LINEAR_US {
            (b + 1) as f64
        } else {
            (LINEAR_US << (b - LINEAR_US)) as f64
        }
    }

    pub fn record(&mut self, late_ns: u64, period_ns: u64) {
        let b = Self::bucket(late_ns / 1000);
        if self.buckets.len() <= b {
            self.buckets.resize(b + 1, 0);
        }
        self.buckets[b] += 1;
        self.wakeups += 1;
        self.max_late_ns = self.max_late_ns.max(late_ns);
        self.sum_late_ns += late_ns;
        self.overruns += u64::from(late_ns >= period_ns);
    }

    /// Adds every value of `other` (e.g. the same timer on another CPU).
    pub fn merge(&mut self, other: &JitterStats) {
        if self.buckets.len() < other.buckets.len() {
            self.buckets.resize(other.buckets.len(), 0);
        }
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a += b;
        }
        self.wakeups += other.wakeups;
        self.max_late_ns = self.max_late_ns.max(other.max_late_ns);
        self.sum_late_ns += other.sum_late_ns;
        self.overruns += other.overruns;
    }

    /// Upper bound (us) of the bucket holding quantile `q` (never above the max).
    pub fn quantile_us(&self, q: f64) -> f64 {
        let max_us = self.max_late_ns as f64 / 1000.0;
        let target = (q * self.wakeups as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= target {
                return Self::upper_us(i).min(max_us);
            }
        }
        max_us
    }

    /// (lower bound us, upper bound us, count) of every non-empty bucket, for plots.
    pub fn histogram(&self) -> Vec<(f64, f64, u64)> {
        self.buckets
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(i, n)| {
                let lo = if i == 0 { 0.0 } else { Self::upper_us(i - 1) };
                (lo, Self::upper_us(i), *n)
            })
            .collect()
    }
}

/// An absolute periodic timer: tick j is due at `t0 + j * period`.
#[derive(Debug, Clone)]
pub struct PeriodicTimer {
    t0_ns: u64,
    period_ns: u64,
    pub jitter: JitterStats,
}

impl PeriodicTimer {
    pub fn new(t0_ns: u64, period_ns: u64) -> Self {
        Self {
            t0_ns,
            period_ns,
            jitter: JitterStats::preallocated(),
        }
    }

    pub fn due(&self, tick: u64) -> u64 {
        self.t0_ns + tick * self.period_ns
    }

    /// Sleeps until tick `tick` is due (at once if it already is) and records the lateness;
    /// returns the wake-up instant.
    pub fn wait(&mut self, tick: u64) -> u64 {
        let due = self.due(tick);
        sleep_until(due);
        let now = monotonic_ns();
        self.jitter.record(now.saturating_sub(due), self.period_ns);
        now
    }
}

/// How long a poll loop under a real-time policy first sleeps between polls once its bare spin
/// is over; each further sleep doubles, up to [`RT_POLL_SLEEP_MAX_NS`]. A peer on another CPU
/// is seen within the first short sleeps; one on the same CPU, at a lower priority, needs the
/// longer ones: every wake-up of the poller costs a timer interrupt and two context switches
/// (measured on one vCPU with fixed 10-us sleeps: the controller got so little of the CPU
/// between them that its command came only after the plant gave up, 1 ms later).
pub const RT_POLL_SLEEP_NS: u64 = 10_000;
pub const RT_POLL_SLEEP_MAX_NS: u64 = 160_000;

/// Receives a sample due at `due_ns`: sleeps until `due_ns - margin_ns`, polls (bare until
/// `bare_ns` past the due time, then letting others run between polls) until
/// `due_ns + spin_max_ns`, then returns `None` (the caller blocks). `poll` returns the sample.
///
/// Every spin is bounded: bare polling ends `bare_ns` past the due time, and after it a thread
/// under SCHED_OTHER yields between polls, one under SCHED_FIFO sleeps [`RT_POLL_SLEEP_NS`],
/// doubling (there `sched_yield` lets only equal priorities run, so a spinning plant would starve the
/// very controller it waits for when they share a CPU).
pub fn spin_receive<T, E>(
    due_ns: u64,
    margin_ns: u64,
    bare_ns: u64,
    spin_max_ns: u64,
    mut poll: impl FnMut() -> Result<Option<T>, E>,
) -> Result<Option<T>, E> {
    if let Some(v) = poll()? {
        return Ok(Some(v));
    }
    sleep_until(due_ns.saturating_sub(margin_ns));
    let give_up = due_ns + spin_max_ns;
    let realtime = crate::rt_sched::this_thread_is_realtime();
    let mut nap_ns = RT_POLL_SLEEP_NS;
    loop {
        if let Some(v) = poll()? {
            return Ok(Some(v));
        }
        let now = monotonic_ns();
        if now > give_up || termination_requested() {
            return Ok(None);
        }
        if now < due_ns + bare_ns {
            std::hint::spin_loop();
        } else if realtime {
            sleep_until((now + nap_ns).min(give_up));
            nap_ns = (2 * nap_ns).min(RT_POLL_SLEEP_MAX_NS);
        } else {
            // Yield: if the peer was woken on this CPU (2 CPUs, 4+ processes) it runs at
            // once instead of waiting for a scheduler tick (measured: a p99 mode of 1.1 ms
            // plant-to-controller with a bare spin throughout).
            // SAFETY: sched_yield has no preconditions.
            unsafe { libc::sched_yield() };
        }
    }
}

/// Largest command magnitude a controller may send (percent of full pedal).
pub const U_LIMIT_PCT: f64 = 100.0;

/// A command the plant refused to apply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejected {
    pub step: u64,
    pub controller: u32,
    pub u_pct: f64,
}

/// What the plant applies, decided per sample by the [`Arbiter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    pub u_pct: f64,
    pub controller: u32,
    pub recv_ns: u64,
}

/// The abort policy ended the run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("deadline policy `abort`: {0}")]
pub struct Abort(pub String);

/// The plant's deadline logic, pure (no clock, no bus): which command is applied for each
/// sample, given the commands that arrived and the deadline. `status()` gives the
/// [`plant_status`] flags of the sample just closed (reported on the next plant output).
#[derive(Debug, Clone)]
pub struct Arbiter {
    policy: Policy,
    active: u32,
    controllers: u32,
    /// The sample whose commands are awaited.
    sample: u64,
    decided: bool,
    /// Valid commands for `sample` per controller (standby ones wait here for a failover).
    pending: Vec<Option<(Command, u64)>>,
    pub applied: Applied,
    safe_stop: bool,
    /// A failover already happened in the open sample.
    failed_over: bool,
    status: u32,
    pub rejected: Vec<Rejected>,
    pub misses: Vec<u64>,
}

/// True if `u` may be applied.
pub fn valid_command(u: f64) -> bool {
    u.is_finite() && u.abs() <= U_LIMIT_PCT
}

impl Arbiter {
    pub fn new(policy: Policy, controllers: u32, active: u32) -> Self {
        Self {
            policy,
            active,
            controllers,
            sample: 0,
            decided: false,
            pending: vec![None; controllers as usize],
            applied: Applied {
                u_pct: 0.0,
                controller: NO_CONTROLLER,
                recv_ns: 0,
            },
            safe_stop: false,
            failed_over: false,
            status: 0,
            rejected: Vec::new(),
            misses: Vec::new(),
        }
    }

    pub fn active(&self) -> u32 {
        self.active
    }

    /// Opens sample `k`; `swap_to` is a swap scheduled at `k` (`user` true when it came from
    /// run control at run time). Returns the status flags of the previous sample.
    pub fn begin(&mut self, k: u64, swap_to: Option<u32>, user: bool) -> u32 {
        let status = std::mem::take(&mut self.status);
        if let Some(to) = swap_to.filter(|&to| to != self.active && to < self.controllers) {
            if !self.safe_stop {
                self.active = to;
                if user {
                    self.status |= plant_status::USER_SWAP;
                }
            }
        }
        self.sample = k;
        self.decided = false;
        self.failed_over = false;
        self.pending.iter_mut().for_each(|p| *p = None);
        if self.safe_stop {
            self.decided = true;
            self.status |= plant_status::SAFE_STOP;
        }
        status
    }

    /// A command arrived at `recv_ns`. Returns `Err` only under the abort policy.
    pub fn offer(&mut self, c: Command, recv_ns: u64) -> Result<(), Abort> {
        if c.step != self.sample || c.controller >= self.controllers {
            return Ok(()); // late (after its deadline) or not for this sample: never used
        }
        if !valid_command(c.u_pct) {
            self.rejected.push(Rejected {
                step: c.step,
                controller: c.controller,
                u_pct: c.u_pct,
            });
            if c.controller == self.active && !self.decided {
                self.status |= plant_status::REJECTED;
                return self.act(&format!(
                    "controller {} sent u = {} for step {}",
                    c.controller, c.u_pct, c.step
                ));
            }
            return Ok(());
        }
        self.pending[c.controller as usize] = Some((c, recv_ns));
        if c.controller == self.active && !self.decided {
            self.apply(c, recv_ns);
        }
        Ok(())
    }

    fn apply(&mut self, c: Command, recv_ns: u64) {
        self.applied = Applied {
            u_pct: c.u_pct,
            controller: c.controller,
            recv_ns,
        };
        self.decided = true;
    }

    /// The deadline of the open sample has passed: a missing active command is a miss.
    pub fn deadline(&mut self) -> Result<(), Abort> {
        if self.decided {
            return Ok(());
        }
        if self.failed_over {
            // The new active controller has not answered this sample either: hold.
            self.misses.push(self.sample);
            self.status |= plant_status::MISSED | plant_status::HELD;
            self.decided = true;
            return Ok(());
        }
        self.misses.push(self.sample);
        self.status |= plant_status::MISSED;
        self.act(&format!(
            "controller {} missed the deadline of step {}",
            self.active, self.sample
        ))
    }

    /// The policy's answer to a missing or rejected active command.
    fn act(&mut self, why: &str) -> Result<(), Abort> {
        match self.policy {
            Policy::Hold => {
                self.status |= plant_status::HELD;
                self.decided = true;
            }
            Policy::Failover => {
                let standby = (1..self.controllers)
                    .map(|d| (self.active + d) % self.controllers)
                    .find_map(|i| self.pending[i as usize].map(|p| (i, p)));
                match standby {
                    Some((i, (c, recv))) => {
                        self.failed_over = true;
                        self.active = i;
                        self.status |= plant_status::FAILOVER;
                        self.apply(c, recv);
                    }
                    // No standby answered (yet): make the next one active and take its
                    // command for this sample if it comes before the deadline, else hold.
                    // Once per sample: a standby that is merely late is not failed over again.
                    None if !self.failed_over => {
                        self.failed_over = true;
                        if let Some(i) = (1..self.controllers)
                            .map(|d| (self.active + d) % self.controllers)
                            .next()
                        {
                            self.active = i;
                            self.status |= plant_status::FAILOVER;
                        }
                    }
                    None => {
                        self.status |= plant_status::HELD;
                        self.decided = true;
                    }
                }
            }
            Policy::SafeStop => {
                self.safe_stop = true;
                self.status |= plant_status::SAFE_STOP;
                self.decided = true;
                self.applied = Applied {
                    u_pct: -U_LIMIT_PCT,
                    controller: NO_CONTROLLER,
                    recv_ns: 0,
                };
            }
            Policy::Abort => return Err(Abort(why.to_string())),
        }
        Ok(())
    }

    /// Status flags gathered so far for the open sample.
    pub fn status(&self) -> u32 {
        self.status
    }

    /// True once the open sample's command is decided (applied, held or replaced).
    pub fn decided(&self) -> bool {
        self.decided
    }

    pub fn in_safe_stop(&self) -> bool {
        self.safe_stop
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(step: u64, controller: u32, u_pct: f64) -> Command {
        Command {
            step,
            controller,
            u_pct,
            ..Default::default()
        }
    }

    #[test]
    fn an_active_command_in_time_is_applied() {
        let mut a = Arbiter::new(Policy::Hold, 2, 0);
        a.begin(0, None, false);
        a.offer(cmd(0, 1, 9.0), 5).unwrap();
        assert_eq!(
            a.applied.controller, NO_CONTROLLER,
            "standby is not applied"
        );
        a.offer(cmd(0, 0, 3.0), 7).unwrap();
        a.deadline().unwrap();
        assert_eq!((a.applied.u_pct, a.applied.controller), (3.0, 0));
        assert_eq!(a.begin(1, None, false), 0);
    }

    #[test]
    fn hold_keeps_the_last_command_and_counts_the_miss() {
        let mut a = Arbiter::new(Policy::Hold, 1, 0);
        a.begin(0, None, false);
        a.offer(cmd(0, 0, 4.0), 1).unwrap();
        a.begin(1, None, false);
        a.deadline().unwrap();
        assert_eq!(a.applied.u_pct, 4.0);
        let s = a.begin(2, None, false);
        assert!(s & plant_status::HELD != 0 && s & plant_status::MISSED != 0);
        assert_eq!(a.misses, vec![1]);
        // The late command of step 1 is never used.
        a.offer(cmd(1, 0, 50.0), 9).unwrap();
        assert_eq!(a.applied.u_pct, 4.0);
    }

    #[test]
    fn failover_applies_the_standby_command_of_the_same_sample() {
        let mut a = Arbiter::new(Policy::Failover, 2, 0);
        a.begin(5, None, false);
        a.offer(cmd(5, 1, -2.0), 3).unwrap();
        a.deadline().unwrap();
        assert_eq!(
            (a.applied.u_pct, a.applied.controller, a.active()),
            (-2.0, 1, 1)
        );
        let s = a.begin(6, None, false);
        assert!(s & plant_status::FAILOVER != 0 && s & plant_status::MISSED != 0);
    }

    #[test]
    fn a_rejected_command_fails_over_to_a_standby_that_answers_later() {
        let mut a = Arbiter::new(Policy::Failover, 2, 0);
        a.begin(7, None, false);
        a.offer(cmd(7, 0, f64::NAN), 1).unwrap();
        assert!(!a.decided(), "waits for the standby");
        assert_eq!(a.active(), 1);
        a.offer(cmd(7, 1, 12.0), 2).unwrap();
        a.deadline().unwrap();
        assert_eq!((a.applied.u_pct, a.applied.controller), (12.0, 1));
        let s = a.begin(8, None, false);
        assert!(s & plant_status::FAILOVER != 0 && s & plant_status::MISSED == 0);
        // The faulty one keeps sending NaN: it is no longer active, nothing happens.
        a.offer(cmd(8, 0, f64::NAN), 3).unwrap();
        assert_eq!(a.active(), 1);
        // A standby that is late too: held, and it stays active (no flip-flop).
        let mut b = Arbiter::new(Policy::Failover, 2, 0);
        b.begin(3, None, false);
        b.offer(cmd(3, 0, f64::INFINITY), 1).unwrap();
        b.deadline().unwrap();
        assert_eq!(b.active(), 1);
        assert!(b.begin(4, None, false) & plant_status::HELD != 0);
    }

    #[test]
    fn a_nan_is_rejected_and_safe_stop_brakes_for_good() {
        let mut a = Arbiter::new(Policy::SafeStop, 1, 0);
        a.begin(0, None, false);
        a.offer(cmd(0, 0, f64::NAN), 1).unwrap();
        assert_eq!(a.applied.u_pct, -100.0);
        assert_eq!(a.rejected.len(), 1);
        let s = a.begin(1, None, false);
        assert!(s & plant_status::REJECTED != 0 && s & plant_status::SAFE_STOP != 0);
        a.offer(cmd(1, 0, 20.0), 2).unwrap();
        assert_eq!(a.applied.u_pct, -100.0);
        for bad in [f64::INFINITY, 100.5, -101.0] {
            assert!(!valid_command(bad));
        }
        assert!(valid_command(-100.0));
    }

    #[test]
    fn abort_is_an_error() {
        let mut a = Arbiter::new(Policy::Abort, 1, 0);
        a.begin(3, None, false);
        let e = a.deadline().unwrap_err();
        assert!(e.0.contains("step 3"), "{e}");
    }

    #[test]
    fn jitter_quantiles_bound_the_samples() {
        let mut j = JitterStats::default();
        for us in [0u64, 3, 3, 3, 3, 3, 3, 3, 3, 900, 5000] {
            j.record(us * 1000 + 500, 1_000_000);
        }
        assert_eq!(j.wakeups, 11);
        // 3.5 us lies in [3, 4); 900.5 us in [900, 901); 5000.5 us in [4096, 8192) -> max.
        assert_eq!(j.quantile_us(0.5), 4.0);
        assert_eq!(j.quantile_us(10.0 / 11.0), 901.0);
        assert_eq!(j.quantile_us(1.0), 5000.5);
        assert_eq!(j.overruns, 1);
        let mut both = JitterStats::default();
        both.record(2_000_500, 1_000_000);
        both.merge(&j);
        assert_eq!((both.wakeups, both.overruns), (12, 2));
        assert_eq!(both.quantile_us(11.0 / 12.0), 2048.0);
        assert_eq!(both.quantile_us(1.0), 5000.5);
    }

    #[test]
    fn the_timer_wakes_at_absolute_instants() {
        let t0 = monotonic_ns() + 1_000_000;
        let mut t = PeriodicTimer::new(t0, 2_000_000);
        for tick in 0..5 {
            let woke = t.wait(tick);
            assert!(woke >= t0 + tick * 2_000_000);
        }
        assert_eq!(t.jitter.wakeups, 5);
    }
}

//! Deterministic link faults: delay, jitter and drops on one link, in integer nanoseconds.
//!
//! A [`DelayLine`] models what the receiver of a link sees: a sample sent at `sent_ns` arrives at
//! `sent_ns + delay + jitter` (jitter uniform in `[0, jitter]`, drawn from the link's seed), or
//! never (dropped with probability `drop_rate`). The receiver uses the newest sample that has
//! arrived; a sample overtaken by a newer one (jitter can reorder) is stale and discarded,
//! never used. The same model runs in the in-process loop and in the plant ECU, so lockstep runs
//! with injected faults stay bit-identical across the two.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Fault parameters of one link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkFault {
    /// Fixed transport delay added to every sample.
    pub delay_ms: f64,
    /// Extra delay, uniform in [0, jitter_ms].
    pub jitter_ms: f64,
    /// Probability that a sample is lost, in [0, 1).
    pub drop_rate: f64,
    /// Seed of the jitter and drop draws.
    pub seed: u64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("link fault `{field}` = {value}: expected {expected}")]
pub struct LinkFaultError {
    pub field: &'static str,
    pub value: f64,
    pub expected: &'static str,
}

impl LinkFault {
    pub fn validate(&self) -> Result<(), LinkFaultError> {
        let check = |field, value: f64, ok: bool, expected| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(LinkFaultError {
                    field,
                    value,
                    expected,
                })
            }
        };
        check(
            "delay_ms",
            self.delay_ms,
            (0.0..=10_000.0).contains(&self.delay_ms),
            "a delay in [0, 10000] ms",
        )?;
        check(
            "jitter_ms",
            self.jitter_ms,
            (0.0..=10_000.0).contains(&self.jitter_ms),
            "a jitter in [0, 10000] ms",
        )?;
        check(
            "drop_rate",
            self.drop_rate,
            (0.0..1.0).contains(&self.drop_rate),
            "a probability in [0, 1)",
        )
    }

    pub fn is_ideal(&self) -> bool {
        self.delay_ms == 0.0 && self.jitter_ms == 0.0 && self.drop_rate == 0.0
    }
}

/// Counters of what happened on a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkStats {
    pub sent: u64,
    pub dropped: u64,
    pub stale: u64,
    pub delivered: u64,
}

/// What became of a sent sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    Dropped,
    ArrivesAt(u64),
}

/// The receiving end of a faulty link.
#[derive(Debug, Clone)]
pub struct DelayLine<T: Copy> {
    delay_ns: u64,
    jitter_ns: u64,
    drop_rate: f64,
    rng: ChaCha8Rng,
    /// (arrival_ns, step, value), sorted by arrival then step.
    in_flight: Vec<(u64, u64, T)>,
    current: (Option<u64>, T),
    stats: LinkStats,
}

fn ms_to_ns(ms: f64) -> u64 {
    (ms * 1e6).round() as u64
}

impl<T: Copy> DelayLine<T> {
    /// A link with `fault`; `initial` is in effect until the first sample arrives.
    pub fn new(fault: &LinkFault, initial: T) -> Self {
        Self {
            delay_ns: ms_to_ns(fault.delay_ms),
            jitter_ns: ms_to_ns(fault.jitter_ms),
            drop_rate: fault.drop_rate,
            rng: ChaCha8Rng::seed_from_u64(fault.seed),
            in_flight: Vec::new(),
            current: (None, initial),
            stats: LinkStats::default(),
        }
    }

    /// Sends the sample of `step` at `sent_ns`. Draws are made for every sample in order, so the
    /// fault pattern depends only on the seed and the sample sequence.
    pub fn send(&mut self, step: u64, sent_ns: u64, value: T) -> Delivery {
        self.stats.sent += 1;
        let dropped = self.drop_rate > 0.0 && self.rng.random::<f64>() < self.drop_rate;
        let jitter = if self.jitter_ns > 0 {
            self.rng.random_range(0..=self.jitter_ns)
        } else {
            0
        };
        if dropped {
            self.stats.dropped += 1;
            return Delivery::Dropped;
        }
        let arrival = sent_ns + self.delay_ns + jitter;
        let at = self
            .in_flight
            .partition_point(|&(a, s, _)| (a, s) <= (arrival, step));
        self.in_flight.insert(at, (arrival, step, value));
        Delivery::ArrivesAt(arrival)
    }

    /// The value in effect at `now_ns` and the step it belongs to (`None` for the initial value),
    /// after applying every arrival up to `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> (Option<u64>, T) {
        let arrived = self.in_flight.partition_point(|&(a, _, _)| a <= now_ns);
        for (_, step, value) in self.in_flight.drain(..arrived) {
            if self.current.0.is_some_and(|cur| step <= cur) {
                self.stats.stale += 1;
            } else {
                self.stats.delivered += 1;
                self.current = (Some(step), value);
            }
        }
        self.current
    }

    /// Arrival time of the next sample in flight.
    pub fn next_arrival_ns(&self) -> Option<u64> {
        self.in_flight.first().map(|&(a, _, _)| a)
    }

    pub fn stats(&self) -> LinkStats {
        self.stats
    }
}

/// Drives one sample of `substeps` substeps of `substep_ns` starting at `start_ns` through the
/// link: `apply(value, count)` is called for each run of substeps during which one value is in
/// effect, in order. Used identically by the in-process loop and the plant ECU.
pub fn drive_sample<T: Copy, E>(
    line: &mut DelayLine<T>,
    start_ns: u64,
    substeps: u64,
    substep_ns: u64,
    mut apply: impl FnMut(T, u64) -> Result<(), E>,
) -> Result<(), E> {
    let end_ns = start_ns + substeps * substep_ns;
    let mut i = 0;
    while i < substeps {
        let now = start_ns + i * substep_ns;
        let (_, value) = line.poll(now);
        // A change takes effect at the first substep boundary at or after its arrival.
        let j = match line.next_arrival_ns() {
            Some(a) if a < end_ns => (a - start_ns).div_ceil(substep_ns).max(i + 1),
            _ => substeps,
        };
        apply(value, j - i)?;
        i = j;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(delay_ms: f64, jitter_ms: f64, drop_rate: f64) -> LinkFault {
        LinkFault {
            delay_ms,
            jitter_ms,
            drop_rate,
            seed: 7,
        }
    }

    #[test]
    fn ideal_link_delivers_at_once() {
        let mut l = DelayLine::new(&LinkFault::default(), 0.0);
        assert_eq!(l.send(0, 1000, 5.0), Delivery::ArrivesAt(1000));
        assert_eq!(l.poll(999), (None, 0.0));
        assert_eq!(l.poll(1000), (Some(0), 5.0));
    }

    #[test]
    fn fixed_delay_shifts_the_command_by_whole_substeps() {
        // 10 ms samples of 10 substeps, 3 ms delay: value k applies from substep 3 of sample k.
        let mut l = DelayLine::new(&fault(3.0, 0.0, 0.0), -1.0);
        let mut applied = Vec::new();
        for k in 0..3u64 {
            l.send(k, k * 10_000_000, k as f64);
            drive_sample(&mut l, k * 10_000_000, 10, 1_000_000, |v, n| {
                applied.push((v, n));
                Ok::<(), ()>(())
            })
            .unwrap();
        }
        assert_eq!(
            applied,
            vec![(-1.0, 3), (0.0, 7), (0.0, 3), (1.0, 7), (1.0, 3), (2.0, 7)]
        );
    }

    #[test]
    fn delay_longer_than_a_sample_queues() {
        let mut l = DelayLine::new(&fault(25.0, 0.0, 0.0), 0.0);
        let mut per_sample = Vec::new();
        for k in 0..5u64 {
            l.send(k, k * 10_000_000, k as f64 + 1.0);
            per_sample.push(l.poll(k * 10_000_000 + 9_000_000).1);
        }
        // Read 9 ms into sample k, a 25 ms delay shows the value sent in sample k-2.
        assert_eq!(per_sample, vec![0.0, 0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn drops_follow_the_seed_and_rate() {
        let mut a = DelayLine::new(&fault(0.0, 0.0, 0.2), 0u32);
        let mut b = DelayLine::new(&fault(0.0, 0.0, 0.2), 0u32);
        let da: Vec<_> = (0..10_000).map(|k| a.send(k, k, 0)).collect();
        let db: Vec<_> = (0..10_000).map(|k| b.send(k, k, 0)).collect();
        assert_eq!(da, db);
        let dropped = a.stats().dropped as f64 / 10_000.0;
        assert!((dropped - 0.2).abs() < 0.02, "drop fraction {dropped}");
    }

    #[test]
    fn reordered_samples_are_stale_not_used() {
        let mut l = DelayLine::new(&fault(0.0, 50.0, 0.0), 0u64);
        for k in 0..2_000u64 {
            l.send(k, k * 1_000_000, k);
        }
        let mut last = None;
        for t in 0..2_100u64 {
            let (step, v) = l.poll(t * 1_000_000);
            if let Some(s) = step {
                assert_eq!(s, v);
                assert!(
                    last.is_none_or(|p| s >= p),
                    "went back from {last:?} to {s}"
                );
                last = Some(s);
            }
        }
        let st = l.stats();
        assert!(st.stale > 0, "50 ms jitter at 1 ms period must reorder");
        assert_eq!(st.stale + st.delivered, st.sent);
    }

    #[test]
    fn validation_names_the_field() {
        let err = fault(-1.0, 0.0, 0.0).validate().unwrap_err();
        assert_eq!(err.field, "delay_ms");
        assert!(fault(0.0, 0.0, 1.0).validate().is_err());
        assert!(fault(5.0, 1.0, 0.1).validate().is_ok());
    }
}

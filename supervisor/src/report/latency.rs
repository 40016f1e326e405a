//! Latency distributions measured from the messages' own CLOCK_MONOTONIC stamps (`sent_ns`,
//! `input_recv_ns`, `command_recv_ns`): the collectors of `run` fill them, `timing` and
//! `realtime` report them.

use hdrhistogram::Histogram;
use serde::Serialize;

/// A latency distribution in nanoseconds (1 ns to 100 s, 3 significant digits).
pub struct Latency(Histogram<u64>);

impl Default for Latency {
    fn default() -> Self {
        Self(Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds"))
    }
}

/// Percentiles in microseconds.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Percentiles {
    pub samples: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

impl Latency {
    /// Records `later - earlier` (ns); a pair out of order (clock misuse) counts as 0.
    pub fn record_span(&mut self, earlier_ns: u64, later_ns: u64) {
        self.record(later_ns.saturating_sub(earlier_ns));
    }

    pub fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    /// Empties the distribution, keeping its storage (no new allocation).
    pub fn reset(&mut self) {
        self.0.reset();
    }

    /// (lower edge us, upper edge us, count) of log-spaced bins (4 per octave) with samples.
    pub fn histogram_us(&self) -> Vec<(f64, f64, u64)> {
        let mut out = Vec::new();
        for v in self.0.iter_log(500, 2f64.powf(0.25)) {
            let n = v.count_since_last_iteration();
            if n > 0 {
                let hi = v.value_iterated_to() as f64 / 1000.0;
                out.push((hi / 2f64.powf(0.25), hi, n));
            }
        }
        out
    }

    pub fn percentiles(&self) -> Percentiles {
        let h = &self.0;
        if h.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            samples: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            mean_us: h.mean() / 1000.0,
        }
    }
}

/// The latencies a lockstep run measures.
#[derive(Default)]
pub struct LinkLatencies {
    /// y(k) sent -> y(k+1) sent: the wall time of one lockstep step.
    pub step: Latency,
    /// y(k) sent -> received by the active controller.
    pub plant_to_controller: Latency,
    /// u(k) sent -> received by the plant.
    pub controller_to_plant: Latency,
    /// y(k) sent -> u(k) received by the plant (sensor to actuator).
    pub sensor_to_actuator: Latency,
    /// How far ahead of y(k) the disturbance d(k) was sent (lead, not delay).
    pub disturbance_lead: Latency,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut l = Latency::default();
        for us in 1..=1000u64 {
            l.record(us * 1000);
        }
        let p = l.percentiles();
        assert_eq!(p.samples, 1000);
        // 3 significant digits: within 0.1 % of the exact order statistics.
        assert!((p.p50_us - 500.0).abs() <= 0.5, "{p:?}");
        assert!((p.p99_us - 990.0).abs() <= 1.0, "{p:?}");
        assert!((p.max_us - 1000.0).abs() <= 1.0, "{p:?}");
        assert!((p.mean_us - 500.5).abs() <= 0.5, "{p:?}");
    }

    #[test]
    fn out_of_order_stamps_do_not_underflow() {
        let mut l = Latency::default();
        l.record_span(10, 5);
        assert_eq!(l.percentiles().samples, 1);
    }
}

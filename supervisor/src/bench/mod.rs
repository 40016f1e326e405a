//! The `bench` subcommands: each prints a table and a last machine-readable `key=value` line.
//!
//! - `plant`: plant substeps per second and the in-process WLTC.
//! - `lockstep`: the multi-process lockstep step against a bare iceoryx2 ping-pong (and the
//!   `pong` ECU role it starts).
//! - `hosts` (feature `hosts`): the controller local vs on another namespace-host (`netns`).
//! - `realtime`: realtime runs idle and under stress: link latency, jitter, deadline misses,
//!   each beside the host's floor (`floor`: a bare cyclic timer, and the `floor` ECU role).
//! - `soak`: a long realtime run under stress bursts: misses, memory growth, drift.
//! - `tail_sources`: the host's known latency-tail sources, read before `realtime` and `soak`.
//! - `mcap` (`observe`), `live` (`live`): what trace.mcap and the live dashboard cost a run.
//! - `tune`: `tune` on Sc1 and the whole `tune-table` at their defaults.
//!
//! Not here: the code measured (`run`, `experiments`); benchmarks only drive it.

pub mod floor;
#[cfg(feature = "hosts")]
pub mod hosts;
pub mod live;
pub mod lockstep;
#[cfg(feature = "hosts")]
pub mod netns;
pub mod observe;
pub mod plant;
pub mod realtime;
pub mod soak;
pub mod tail_sources;
pub mod tune;

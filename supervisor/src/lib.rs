//! The supervisor: scenario files, the in-process closed loop, the recorder, and (in the
//! binary) the CLI users run.

pub mod bench_lockstep;
pub mod bench_realtime;
pub mod collect;
pub mod inject;
pub mod launch;
pub mod network;
pub mod paper;
pub mod record;
pub mod report;
pub mod rt_collect;
pub mod rt_report;
pub mod scenario;
pub mod sim;
pub mod stress;
pub mod swap;
pub mod sweep;
pub mod timing;
pub mod tune;
pub mod tune_cmd;
pub mod watch;

pub use scenario::Scenario;

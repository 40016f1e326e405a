//! The `timing.json` of a network run, from the collector's latencies, the ECUs' process facts
//! and, in realtime, the statistics each ECU wrote beside its config.

use super::collect::Collect;
use super::launch::EcuCommand;
use super::watch::Watch;
use super::{NetworkError, NetworkOptions};
use crate::report::realtime::{write_latency_svg, RealtimeReport};
use crate::report::timing::{EcuReport, LinkReport, TimingReport};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// How the run's signals travel: on one host shared memory only; across hosts also zenoh, for
/// the signals that cross (which ECU is where is in `ecus[].name`).
fn transport(opts: &NetworkOptions) -> String {
    const IPC: &str = "iceoryx2 ipc (shared memory + event)";
    if opts.hosts.ecus.is_empty() {
        return IPC.into();
    }
    let placed: Vec<String> = (opts.hosts.ecus.iter())
        .map(|(ecu, endpoint)| format!("{ecu} on {endpoint}"))
        .collect();
    format!(
        "{IPC} on each host, zenoh tcp between hosts ({})",
        placed.join(", ")
    )
}

pub(super) fn lockstep_timing(
    sc: &Scenario,
    opts: &NetworkOptions,
    col: &dyn Collect,
    watch: &Watch,
    wall_s: f64,
) -> TimingReport {
    let l = col.latency();
    let stepping_s = col.stepping_ns() as f64 * 1e-9;
    TimingReport {
        mode: "lockstep".into(),
        transport: transport(opts),
        wait: match opts.pin {
            Some(cpu) => format!("{} pinned:{cpu}", opts.wait),
            None => opts.wait.to_string(),
        },
        steps: sc.steps,
        wall_s,
        step_wall_us: l.step.percentiles(),
        steps_per_s: if stepping_s > 0.0 {
            sc.steps as f64 / stepping_s
        } else {
            0.0
        },
        links: Some(LinkReport {
            plant_to_controller: l.plant_to_controller.percentiles(),
            controller_to_plant: l.controller_to_plant.percentiles(),
            sensor_to_actuator: l.sensor_to_actuator.percentiles(),
            disturbance_lead: l.disturbance_lead.percentiles(),
        }),
        ecus: watch
            .procs
            .iter()
            .map(|p| EcuReport {
                name: p.label.clone(),
                pid: p.pid,
                exit: p.exit.map_or("running".into(), |(e, _)| e.to_string()),
                cpu_s: p.cpu.as_secs_f64(),
                sched: p.sched.clone(),
                rss_start_kib: p.rss_start_kib,
                rss_end_kib: p.rss_end_kib,
            })
            .collect(),
        deadline_misses: 0,
        realtime: None,
    }
}

/// Adds the realtime part (periods, jitter, misses, CPU) to `timing` and writes `latency.svg`
/// into `out`. Call after [`lockstep_timing`] (it reads the run's `wall_s`).
pub(super) fn add_realtime(
    timing: &mut TimingReport,
    sc: &Scenario,
    plan: &[(EcuCommand, PathBuf)],
    watch: &Watch,
    col: &dyn Collect,
    out: &Path,
    stress_workers: usize,
) -> Result<(), NetworkError> {
    let stats: Vec<_> = plan
        .iter()
        .zip(&watch.procs)
        .map(|((_, config), p)| {
            let st = std::fs::read_to_string(bus::rt_link::stats_path(config))
                .ok()
                .and_then(|t| serde_json::from_str::<bus::rt_link::RtStats>(&t).ok());
            (p.label.clone(), st, p.cpu.as_secs_f64())
        })
        .collect();
    let misses = stats
        .first()
        .and_then(|s| s.1.as_ref())
        .map_or_else(Vec::new, |s| s.deadline_misses.clone());
    timing.mode = "realtime".into();
    timing.wait = format!(
        "sleep-then-spin (margin {} us)",
        sc.rt_timing().spin_margin_ns / 1000
    );
    timing.deadline_misses = misses.len() as u64;
    let lat = col.latency();
    write_latency_svg(
        &out.join("latency.svg"),
        lat,
        stats.first().and_then(|s| s.1.as_ref()),
    )
    .map_err(|e| NetworkError::Config(e.to_string()))?;
    timing.realtime = Some(RealtimeReport::new(
        sc.rt_timing(),
        lat,
        &stats,
        &misses,
        timing.wall_s,
        stress_workers,
    ));
    Ok(())
}

//! `bench soak`: one long realtime run (default 600 s) with an active and a standby controller
//! under periodic stress bursts (two CPU hogs for [`BURST_ON`] of every [`BURST_EVERY`]).
//! Reports deadline misses, p99 / p99.9 / max per link, every ECU's resident memory after the
//! first and before the last second, and the plant's ticks executed against ticks due on the
//! wall clock; fails if an ECU grew by more than [`MAX_RSS_GROWTH_KIB`], missed a deadline, or
//! the plant's loop drifted.
//!
//! The host's floor runs beside the whole soak, one bare 1 ms timer pinned to each CPU
//! (`floor`: at the plant's scheduler and priority, through the same bursts), and every
//! deadline miss is set against them: a miss while a bare timer stalled too is the machine's
//! (the hypervisor or the kernel held that virtual CPU, or all of them), one without is ours.

use super::floor::{self, FloorReport};
use super::realtime::{one, scenario};
use super::tail_sources;
use crate::report::latency::Percentiles;
use crate::report::realtime::Quantiles;
use crate::report::realtime::{RealtimeReport, TickCount};
use crate::report::timing::TimingReport;
use crate::run::network::sched;
use crate::run::stress::{Stress, StressSpec};
use bus::lockstep::Role;
use bus::rt_sched::{SchedPolicy, SchedRequest};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub const BURST_EVERY: Duration = Duration::from_secs(30);
pub const BURST_ON: Duration = Duration::from_secs(10);
pub const MAX_RSS_GROWTH_KIB: i64 = 1024;
/// The floor starts before the run and ends after it: the run's start-up is under 2 s.
const FLOOR_EXTRA_S: f64 = 5.0;

/// Stress bursts on a thread until `stop`: off for the first part of every period, then on.
fn bursts(stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u32> {
    std::thread::spawn(move || {
        let mut n = 0;
        let start = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let in_period = start.elapsed().as_secs_f64() % BURST_EVERY.as_secs_f64();
            if in_period >= (BURST_EVERY - BURST_ON).as_secs_f64() {
                let load = Stress::start(StressSpec::default());
                let until = Instant::now()
                    + BURST_ON.mul_f64(
                        1.0 - (in_period - (BURST_EVERY - BURST_ON).as_secs_f64())
                            / BURST_ON.as_secs_f64(),
                    );
                while Instant::now() < until && !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(50));
                }
                load.stop();
                n += 1;
            } else {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        n
    })
}

fn p(q: &Percentiles) -> String {
    format!("{:.1} / {:.1} / {:.0}", q.p99_us, q.p999_us, q.max_us)
}

fn print_links(rt: &RealtimeReport, floors: &[FloorReport]) {
    let l = &rt.links;
    println!("| link | p99 / p99.9 / max (us) |\n|---|---|");
    for (cpu, floor) in floors.iter().enumerate() {
        let f = floor.lateness();
        println!(
            "| floor, CPU {cpu} (bare 1 ms timer beside the run) | {:.1} / {:.1} / {:.0} |",
            f.p99_us, f.p999_us, f.max_us
        );
    }
    let ticks = rt.ecus.first().map(|e| e.period_jitter).unwrap_or_default();
    println!(
        "| plant tick lateness | {:.1} / {:.1} / {:.0} |",
        ticks.p99_us, ticks.p999_us, ticks.max_us
    );
    println!("| plant->controller | {} |", p(&l.plant_to_controller));
    println!("| controller->plant | {} |", p(&l.controller_to_plant));
    println!("| sensor->actuator | {} |", p(&l.sensor_to_actuator));
    let d = &l.disturbance_to_plant;
    println!(
        "| disturbance->plant | {:.0} / {:.0} / {:.0} |",
        d.p99_us, d.p999_us, d.max_us
    );
}

/// Prints every ECU's resident memory; returns the largest growth (KiB).
fn print_rss(t: &TimingReport) -> anyhow::Result<i64> {
    println!("\n| ECU | scheduler | RSS start (KiB) | RSS end (KiB) | growth (KiB) |\n|---|---|---:|---:|---:|");
    let mut max_growth = i64::MIN;
    for e in &t.ecus {
        let growth = match (e.rss_start_kib, e.rss_end_kib) {
            (Some(a), Some(b)) => b as i64 - a as i64,
            _ => anyhow::bail!(
                "soak: no resident memory of ECU {} (it exited early?)",
                e.name
            ),
        };
        max_growth = max_growth.max(growth);
        let s = e
            .sched
            .as_ref()
            .map_or("?".into(), |s| format!("{} {}", s.policy, s.priority));
        println!(
            "| {} | {s} | {} | {} | {growth} |",
            e.name,
            e.rss_start_kib.unwrap_or(0),
            e.rss_end_kib.unwrap_or(0)
        );
    }
    Ok(max_growth)
}

/// Prints each deadline miss against the floors (one per CPU); returns how many a bare timer
/// stalled at too.
fn print_misses(rt: &RealtimeReport, floors: &[FloorReport]) -> usize {
    let ts = rt.timing.ts_ns;
    let mut machine = 0;
    for &k in &rt.deadline_miss_steps {
        // Sample k's command was due from y(k) at t_k until t_k + deadline.
        let due = rt.t0_ns + k * ts;
        let t_s = (k * ts) as f64 * 1e-9;
        let stalled: Vec<String> = floors
            .iter()
            .enumerate()
            .filter_map(|(cpu, f)| {
                let s = f.stall_within(due, due + rt.timing.deadline_ns)?;
                Some(format!(
                    "CPU {cpu} {:.1} ms from t = {:.3} s",
                    s.late_ns as f64 * 1e-6,
                    s.due_ns.saturating_sub(rt.t0_ns) as f64 * 1e-9
                ))
            })
            .collect();
        if stalled.is_empty() {
            println!("deadline miss at step {k} (t = {t_s:.2} s): no bare timer stalled");
        } else {
            machine += 1;
            println!(
                "deadline miss at step {k} (t = {t_s:.2} s): the bare timers stalled too: {}",
                stalled.join(", ")
            );
        }
    }
    machine
}

/// The online CPUs (one floor timer is pinned to each).
fn online_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// Runs the soak for `duration_s` under `scheduler`.
pub fn run(exe: &Path, duration_s: f64, scheduler: SchedPolicy) -> anyhow::Result<()> {
    let sc = scenario(duration_s, false, None, scheduler)?;
    let host = tail_sources::check();
    print!("{}", tail_sources::table(&host));
    println!(
        "soak: realtime run of {duration_s} s, active + standby PID, scheduler {}, stress bursts of {} s every {} s, the floor beside it",
        scheduler.name(),
        BURST_ON.as_secs(),
        BURST_EVERY.as_secs()
    );
    let req = sched::request(&sc.sched(), Role::Plant, sc.active);
    let period_us = sc.rt_timing().plant_period_ns / 1000;
    let floors = (0..online_cpus())
        .map(|cpu| {
            let pinned = SchedRequest {
                cpus: Some(vec![cpu]),
                ..req.clone()
            };
            floor::start(exe, &pinned, duration_s + FLOOR_EXTRA_S, period_us, None)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let stop = Arc::new(AtomicBool::new(false));
    let load = bursts(stop.clone());
    let t = one(exe, &sc, "soak");
    stop.store(true, Ordering::Relaxed);
    let n_bursts = load.join().unwrap_or(0);
    let floors = floors
        .into_iter()
        .map(|f| f.finish())
        .collect::<anyhow::Result<Vec<_>>>()?;
    let t = t?;
    let rt = t.realtime.as_ref().expect("a realtime run");
    println!("stress bursts: {n_bursts}");
    print_links(rt, &floors);
    let max_growth = print_rss(&t)?;
    let ticks = rt.ecus.first().and_then(|e| e.ticks).unwrap_or(TickCount {
        executed: 0,
        due: 1,
    });
    println!(
        "\nplant ticks executed {} of {} due; deadline misses {}; floor stalls of {} ms or more: {}",
        ticks.executed,
        ticks.due,
        rt.deadline_misses,
        floor::STALL_NS / 1_000_000,
        floors.iter().map(|f| f.stalls.len()).sum::<usize>()
    );
    let machine = print_misses(rt, &floors);
    let pass =
        rt.deadline_misses == 0 && max_growth <= MAX_RSS_GROWTH_KIB && ticks.executed == ticks.due;
    let l = &rt.links.plant_to_controller;
    // The floor's quantiles over every CPU's timer together.
    let mut all = floors[0].jitter.clone();
    floors[1..].iter().for_each(|f| all.merge(&f.jitter));
    let f = Quantiles::from(&all);
    println!(
        "soak_s={duration_s} misses={} misses_floor_stalled={machine} max_rss_growth_kib={max_growth} ticks_executed={} ticks_due={} p2c_p99_us={:.1} p2c_p999_us={:.1} p2c_max_us={:.1} floor_p99_us={:.1} floor_p999_us={:.1} floor_max_us={:.1} floor_stalls={} sched={} tail_sources={} pass={pass}",
        rt.deadline_misses,
        ticks.executed,
        ticks.due,
        l.p99_us,
        l.p999_us,
        l.max_us,
        f.p99_us,
        f.p999_us,
        f.max_us,
        floors.iter().map(|f| f.stalls.len()).sum::<usize>(),
        scheduler.name(),
        tail_sources::active_keys(&host)
    );
    anyhow::ensure!(pass, "soak failed: misses {} ({machine} while a bare timer stalled too), RSS growth {max_growth} KiB (limit {MAX_RSS_GROWTH_KIB}), ticks {} of {}", rt.deadline_misses, ticks.executed, ticks.due);
    Ok(())
}

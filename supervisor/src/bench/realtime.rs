//! `bench realtime`: a realtime run at the default periods (plant 1 ms, Ts = 10 ms, disturbance
//! 100 ms) with an active and a standby PID controller, under `--stress` and idle, each run
//! preceded by the host's floor under the same load (`floor`: a bare cyclic timer at the
//! plant's scheduler and priority). Prints the per-link latency table, the plant's tick
//! lateness, each as a ratio to its floor, and a last `key=value` line.

use super::floor::{self, FloorReport};
use crate::report::realtime::Quantiles;
use crate::report::timing::TimingReport;
use crate::report::Recorder;
use crate::run::network::registry::unique_run_id;
use crate::run::network::{self, sched, NetworkOptions};
use crate::run::stress::StressSpec;
use crate::scenario::Scenario;
use bus::lockstep::Role;
use bus::rt_sched::SchedPolicy;
use std::path::Path;
use std::time::Duration;

/// What `bench realtime` measures with.
#[derive(Debug, Clone)]
pub struct RealtimeBench {
    pub duration_s: f64,
    /// Seconds of each floor run.
    pub floor_s: f64,
    pub idle_only: bool,
    pub margins_us: Vec<f64>,
    pub scheduler: SchedPolicy,
}

/// The benchmark's scenario: an active and a standby PID on a speed profile with gusts.
pub(super) fn scenario(
    duration_s: f64,
    stress: bool,
    margin_us: Option<f64>,
    scheduler: SchedPolicy,
) -> anyhow::Result<Scenario> {
    let text = format!(
        "name = \"bench-realtime\"\nduration_s = {duration_s}\nactive = \"main\"\n[reference]\nkind = \"points\"\npoints = [[0.0, 0.0], [{a}, 20.0], [{b}, 5.0], [{duration_s}, 15.0]]\n[[wind_mps]]\nkind = \"gusts\"\nseed = 1\namplitude = 3.0\nmean_interval_s = 10.0\n[controllers.main]\nkind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n[controllers.standby]\nkind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n[timing]\nmode = \"realtime\"\nstress = {stress}\nscheduler = \"{sched}\"\n{margin}",
        a = duration_s * 0.3,
        b = duration_s * 0.6,
        sched = scheduler.name(),
        margin = margin_us.map_or(String::new(), |m| format!("spin_margin_us = {m}\n")),
    );
    Ok(Scenario::parse(&text, Path::new("bench-realtime.toml"))?)
}

/// One realtime network run of `sc` (its output in a temporary directory, removed after).
pub(super) fn one(exe: &Path, sc: &Scenario, tag: &str) -> anyhow::Result<TimingReport> {
    let run_id = unique_run_id(&format!("bench-rt-{tag}-"));
    let tmp = tempfile::Builder::new()
        .prefix("cosim-bench-rt-")
        .tempdir()?;
    let out = tmp.path().to_path_buf();
    let mut rec = Recorder::create(&out, sc)?;
    let opts = NetworkOptions {
        exe: exe.to_path_buf(),
        run_id,
        wait: bus::process::DEFAULT_WAIT,
        connect_timeout: Duration::from_secs(10),
        pin: None,
        hosts: Default::default(),
        progress_timeout: sc.timing.progress_timeout(),
    };
    let t = network::run(sc, &opts, &mut rec);
    let finished = t.is_ok() && rec.finish(sc).is_ok();
    let _ = std::fs::remove_dir_all(&out);
    let t = t?;
    anyhow::ensure!(finished, "writing the results of the {tag} run");
    Ok(t)
}

/// The floor under the scheduling the plant of `sc` gets, with `sc`'s stress if any.
fn floor_of(exe: &Path, sc: &Scenario, floor_s: f64) -> anyhow::Result<FloorReport> {
    let req = sched::request(&sc.sched(), Role::Plant, sc.active);
    let stress = sc.timing.stress.then(|| {
        let mut spec = StressSpec::default();
        if let Some(w) = sc.timing.stress_workers {
            spec.workers = w;
        }
        spec
    });
    let period_us = sc.rt_timing().plant_period_ns / 1000;
    floor::measure(exe, &req, floor_s, period_us, stress)
}

fn q4(p50: f64, p99: f64, p999: f64, max: f64) -> String {
    format!("{p50:.1} / {p99:.1} / {p999:.1} / {max:.0}")
}

fn quantiles(q: &Quantiles) -> String {
    q4(q.p50_us, q.p99_us, q.p999_us, q.max_us)
}

/// A measured run: its floor and its timing.
struct Measured {
    name: String,
    floor: Quantiles,
    timing: TimingReport,
}

impl Measured {
    fn plant_ticks(&self) -> Quantiles {
        let rt = self.timing.realtime.as_ref().expect("a realtime run");
        rt.ecus.first().map(|e| e.period_jitter).unwrap_or_default()
    }

    fn row(&self) -> String {
        let rt = self.timing.realtime.as_ref().expect("a realtime run");
        let l = &rt.links;
        let p =
            |p: &crate::report::latency::Percentiles| q4(p.p50_us, p.p99_us, p.p999_us, p.max_us);
        format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            self.name,
            quantiles(&self.floor),
            quantiles(&self.plant_ticks()),
            p(&l.plant_to_controller),
            p(&l.controller_to_plant),
            p(&l.sensor_to_actuator),
            quantiles(&l.disturbance_to_plant),
            rt.deadline_misses
        )
    }

    /// p99 and p99.9 of the plant's tick lateness and of plant->controller over the floor's.
    fn ratios(&self) -> String {
        let rt = self.timing.realtime.as_ref().expect("a realtime run");
        let (f, t, l) = (
            &self.floor,
            self.plant_ticks(),
            &rt.links.plant_to_controller,
        );
        let r = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
        format!(
            "{}: plant tick lateness {:.2} / {:.2}, plant->controller {:.2} / {:.2} x the floor (p99 / p99.9)",
            self.name,
            r(t.p99_us, f.p99_us),
            r(t.p999_us, f.p999_us),
            r(l.p99_us, f.p99_us),
            r(l.p999_us, f.p999_us),
        )
    }
}

fn measure(
    exe: &Path,
    b: &RealtimeBench,
    name: &str,
    sc: &Scenario,
    tag: &str,
) -> anyhow::Result<Measured> {
    let floor = floor_of(exe, sc, b.floor_s)?.lateness();
    let timing = one(exe, sc, tag)?;
    Ok(Measured {
        name: name.into(),
        floor,
        timing,
    })
}

/// Runs the benchmark: floor then run, under stress (unless `idle_only`) and idle.
pub fn run(exe: &Path, b: &RealtimeBench) -> anyhow::Result<()> {
    let sched = b.scheduler.name();
    print!(
        "{}",
        super::tail_sources::table(&super::tail_sources::check())
    );
    println!(
        "realtime runs of {} s (floor: {} s before each, same load) at plant 1 ms, Ts 10 ms, disturbance 100 ms, scheduler {sched}; p50 / p99 / p99.9 / max (us)",
        b.duration_s, b.floor_s
    );
    println!("| run | floor (bare 1 ms timer) | plant tick lateness | plant->controller | controller->plant | sensor->actuator | disturbance->plant | deadline misses |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut done = Vec::new();
    for &m in &b.margins_us {
        let sc = scenario(b.duration_s, false, Some(m), b.scheduler)?;
        let r = measure(exe, b, &format!("idle, spin margin {m} us"), &sc, "margin")?;
        println!("{}", r.row());
        done.push(r);
    }
    let stress = if b.idle_only {
        None
    } else {
        let sc = scenario(b.duration_s, true, None, b.scheduler)?;
        let r = measure(exe, b, "--stress", &sc, "stress")?;
        println!("{}", r.row());
        Some(r)
    };
    let sc = scenario(b.duration_s, false, None, b.scheduler)?;
    let idle = measure(exe, b, "idle", &sc, "idle")?;
    println!("{}", idle.row());
    println!();
    for r in done.iter().chain(&stress).chain(std::iter::once(&idle)) {
        println!("{}", r.ratios());
    }
    for line in idle
        .timing
        .realtime
        .as_ref()
        .expect("realtime")
        .summary()
        .lines()
        .skip(5)
    {
        println!("{}", line.trim_start());
    }
    println!("{}", last_line(stress.as_ref(), &idle, sched));
    Ok(())
}

fn last_line(stress: Option<&Measured>, idle: &Measured, sched: &str) -> String {
    let part = |prefix: &str, m: &Measured, with_max: bool| {
        let rt = m.timing.realtime.as_ref().expect("realtime");
        let p = &rt.links.plant_to_controller;
        let mut s = format!(
            "{prefix}_p99_us={:.1} {prefix}_p999_us={:.1} ",
            p.p99_us, p.p999_us
        );
        if with_max {
            s += &format!(
                "{prefix}_max_us={:.1} {prefix}_misses={} ",
                p.max_us, rt.deadline_misses
            );
        }
        s + &format!(
            "{prefix}_floor_p99_us={:.1} {prefix}_floor_p999_us={:.1} ",
            m.floor.p99_us, m.floor.p999_us
        )
    };
    let mut line = stress.map_or(String::new(), |s| part("stress", s, true));
    line += &part("idle", idle, false);
    line + &format!("sched={sched}")
}

//! A run recorded into its output directory, one entry point per mode: create the recorder,
//! run, finish it (or mark it failed, keeping the trace up to the failure), write
//! `timing.json`, print the summary line. The CLI calls these; experiments that need no files
//! call `in_process::run` directly.

use super::in_process;
use super::live::LiveHandle;
use super::network::{self, NetworkOptions, Observe};
use super::Interrupted;
use crate::report::latency::Latency;
use crate::report::mcap::{McapTrace, MCAP_FILE};
use crate::report::timing::TimingReport;
use crate::report::{write_json, Metrics, Recorder};
use crate::scenario::{Scenario, TimeMode};
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;

/// The one-line result of a run: tracking, energy, simulated and wall time.
fn print_summary(sc: &Scenario, m: &Metrics, wall_s: f64, mode: &str, out: &Path) {
    let sim_s = sc.steps as f64 * sc.ts_s;
    println!(
        "{}: mse={:.4} iae={:.2} energy={:.3} kWh ({}{}) sim={sim_s:.1} s wall={wall_s:.2} s ({:.0}x realtime) mode={mode} out={}",
        sc.name,
        m.mse,
        m.iae,
        m.energy_kwh,
        m.wh_per_km.map_or("-".into(), |w| format!("{w:.1} Wh/km")),
        m.energy.as_ref().map_or(", no energy audit".into(), |e| format!(
            ", friction {:.1} % of braking",
            100.0 * e.run.friction_share_of_braking
        )),
        sim_s / wall_s,
        out.display()
    );
}

/// What a recorded run writes besides the standard files, and who watches it.
pub struct RecordOptions {
    /// `trace.mcap` as rows arrive (`run --no-mcap` turns it off).
    pub mcap: bool,
    /// Network lockstep runs: pace at this real-time factor (`run --rtf`).
    pub rtf: Option<f64>,
    /// A live view (`run --live`), fed by the recorder and the supervision loop.
    pub live: Option<LiveHandle>,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            mcap: true,
            rtf: None,
            live: None,
        }
    }
}

/// `chain_cpus`: the CPUs a network run pins its chain to (the MCAP writer stays off them).
fn create_recorder(
    sc: &Scenario,
    out: &Path,
    ro: &RecordOptions,
    chain_cpus: &[usize],
) -> Result<Recorder> {
    let mut rec = Recorder::create(out, sc)
        .with_context(|| format!("creating output directory {}", out.display()))?;
    if ro.mcap {
        let mcap = McapTrace::create(out, sc, chain_cpus)
            .with_context(|| format!("creating {}", out.join(MCAP_FILE).display()))?;
        rec.add_sink(Box::new(mcap));
    }
    if let Some(live) = &ro.live {
        rec.add_sink(Box::new(live.feed()));
    }
    Ok(rec)
}

/// What needs ECU processes cannot be honoured in one process: say so rather than ignore it.
fn check_in_process(sc: &Scenario) -> Result<()> {
    if !sc.process_faults.is_empty() {
        anyhow::bail!(
            "{}: [[faults]] of kind kill or stall act on ECU processes; run without --in-process",
            sc.file.display()
        );
    }
    let fmu_controller = sc
        .controllers
        .iter()
        .find(|c| matches!(c.spec, controller::ControllerSpec::Fmu(_)));
    if sc.plant_fmu.is_some() || fmu_controller.is_some() {
        anyhow::bail!(
            "{}: an FMU ([plant.fmu] or kind = \"fmu\") runs as its own ECU process; run without --in-process",
            sc.file.display()
        );
    }
    if sc.timing.mode != TimeMode::Lockstep {
        anyhow::bail!(
            "{}: timing.mode = \"realtime\" runs ECUs on wall-clock periods; run without --in-process",
            sc.file.display()
        );
    }
    Ok(())
}

/// `run --in-process`: the closed loop in this process, streamed into `out` row by row (memory
/// stays flat in the run length), with a progress line on a terminal. SIGINT/SIGTERM stop it
/// after a whole row: trace kept, metrics of the part that ran, status `interrupted`.
pub fn in_process(sc: &Scenario, out: &Path, ro: &RecordOptions) -> Result<()> {
    check_in_process(sc)?;
    bus::port::install_termination_handler();
    let started = Instant::now();
    let mut rec = create_recorder(sc, out, ro, &[])?;
    let mut io_error = None;
    let mut steps = Latency::default();
    let mut last = Instant::now();
    let mut progress = ProgressLine::new(sc);
    let result = in_process::run_while(sc, |s| {
        let now = Instant::now();
        if s.step > 0 {
            steps.record((now - last).as_nanos() as u64);
        }
        last = now;
        io_error = rec.add(s).err();
        progress.update(s.step);
        io_error.is_none() && !bus::port::termination_requested()
    });
    progress.clear();
    if let Some(e) = io_error {
        let msg = format!("writing the trace into {}: {e}", out.display());
        let _ = rec.fail(&msg);
        return Err(e).context(format!("writing the trace into {}", out.display()));
    }
    let completed = match result {
        Ok(completed) => completed,
        Err(e) => {
            let msg = e.to_string();
            rec.fail(&msg)?;
            return Err(e).context(format!("running {}", sc.file.display()));
        }
    };
    if !completed {
        rec.interrupt(sc, "interrupted (SIGINT/SIGTERM)")
            .with_context(|| format!("writing results to {}", out.display()))?;
        return Err(Interrupted.into());
    }
    let m = rec
        .finish(sc)
        .with_context(|| format!("writing results to {}", out.display()))?;
    let wall_s = started.elapsed().as_secs_f64();
    let timing = TimingReport {
        mode: "in-process".into(),
        transport: "none".into(),
        wait: "none".into(),
        steps: sc.steps,
        wall_s,
        step_wall_us: steps.percentiles(),
        steps_per_s: sc.steps as f64 / wall_s,
        links: None,
        ecus: Vec::new(),
        deadline_misses: 0,
        realtime: None,
    };
    write_json(&out.join("timing.json"), &timing)?;
    print_summary(sc, &m, wall_s, "in-process", out);
    Ok(())
}

/// A one-line progress display on stderr, for terminals only and only once a run has taken
/// a couple of seconds (short runs print nothing but their summary).
struct ProgressLine {
    bar: Option<indicatif::ProgressBar>,
    started: Instant,
    steps: u64,
    terminal: bool,
}

impl ProgressLine {
    const SHOW_AFTER: std::time::Duration = std::time::Duration::from_secs(2);

    fn new(sc: &Scenario) -> Self {
        use std::io::IsTerminal;
        Self {
            bar: None,
            started: Instant::now(),
            steps: sc.steps,
            terminal: std::io::stderr().is_terminal(),
        }
    }

    fn update(&mut self, step: u64) {
        // Looked at every 4096 steps: a clock read per step would cost more than the display.
        if !self.terminal || step & 4095 != 0 {
            return;
        }
        if self.bar.is_none() && self.started.elapsed() >= Self::SHOW_AFTER {
            let bar = indicatif::ProgressBar::new(self.steps);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:30}] {percent:>3}% step {pos}/{len}, {per_sec}, eta {eta}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            bar.set_message("in-process");
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(step);
        }
    }

    fn clear(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// Printed first by a realtime run, so a second terminal can `swap --run ID --to NAME`.
fn print_realtime_banner(sc: &Scenario, opts: &NetworkOptions) {
    println!(
        "run id {} (realtime, {:.1} s; controllers: {})",
        opts.run_id,
        sc.steps as f64 * sc.ts_s,
        sc.controllers
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
}

/// `run` without `--in-process`: every ECU its own process, recorded into `out`.
pub fn network(
    sc: &Scenario,
    opts: &NetworkOptions,
    out: &Path,
    mut ro: RecordOptions,
) -> Result<()> {
    // Checked before the output directory exists: nothing is left of a run refused outright.
    let max = bus::lockstep::MAX_CONTROLLERS;
    if sc.controllers.len() > max {
        anyhow::bail!(
            "{}: {} controllers, but a network run has room for at most {max} (bus::lockstep::MAX_CONTROLLERS); run with --in-process or define fewer",
            sc.file.display(),
            sc.controllers.len()
        );
    }
    // Before anything is created or started: a broken FMU fails here with its own message.
    crate::fmi::import::preflight(sc).map_err(anyhow::Error::msg)?;
    if sc.timing.mode == TimeMode::Realtime && ro.live.is_none() {
        print_realtime_banner(sc, opts);
    }
    let started = Instant::now();
    let chain_cpus = network::sched::chain_cpus(sc, opts.pin);
    let mut rec = create_recorder(sc, out, &ro, &chain_cpus)?;
    let observe = Observe {
        rtf: ro.rtf,
        live: ro.live.as_ref(),
    };
    let timing = match network::run_observed(sc, opts, &mut rec, observe) {
        Ok(t) => t,
        Err(e) => {
            use network::NetworkError::{Interrupted, StoppedByUser};
            if matches!(e, Interrupted | StoppedByUser) {
                let _ = rec.interrupt(sc, &e.to_string());
            } else {
                let _ = rec.fail(&e.to_string());
            }
            if let Some(live) = &mut ro.live {
                live.close_view();
            }
            if matches!(e, Interrupted | StoppedByUser) {
                return Err(e.into());
            }
            // Failures while the network is set up (an agent that never answers, an ECU that
            // never connects) leave an empty trace: say so rather than point at it.
            use network::NetworkError::{Claim, Hosts, Launch, NotConnected};
            let kept = if matches!(e, Claim(_) | Hosts(_) | Launch(_) | NotConnected { .. }) {
                format!(
                    "no step ran (status in {})",
                    out.join("status.json").display()
                )
            } else {
                format!(
                    "trace up to the failure in {}",
                    out.join("trace.csv").display()
                )
            };
            return Err(e).context(format!(
                "running {} as ECU network (run {}); {kept}",
                sc.file.display(),
                opts.run_id,
            ));
        }
    };
    let m = rec
        .finish(sc)
        .with_context(|| format!("writing results to {}", out.display()));
    if let Some(live) = &mut ro.live {
        live.close_view();
    }
    let m = m?;
    write_json(&out.join("timing.json"), &timing)?;
    let wall_s = started.elapsed().as_secs_f64();
    print_summary(sc, &m, wall_s, "multi-process", out);
    println!("{}", timing.summary());
    Ok(())
}

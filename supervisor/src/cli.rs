//! Command-line interface.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use supervisor::record::Recorder;
use supervisor::{sim, Scenario};

#[derive(Parser)]
#[command(
    name = "supervisor",
    version,
    about = "Co-simulated ECU network for longitudinal speed control: run scenarios, tune and compare controllers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write trace.csv, metrics.json (and timing.json) to --out.
    Run(RunArgs),
    /// Control quality against injected controller-to-plant delay, per controller.
    SweepDelay(SweepArgs),
    /// GA-tune a PID on a scenario (fitness = 1 / MSE of the closed loop) and write the gains.
    Tune(supervisor::tune_cmd::TuneArgs),
    /// GA-tune the Sc3 gain table over (v_ref, slope, wind) operating points.
    TuneTable(supervisor::tune_cmd::TuneTableArgs),
    /// Fit a FOPDT model to an open-loop pedal step of the plant (for the SIMC baseline).
    Identify(supervisor::tune_cmd::IdentifyArgs),
    /// Run the paper's section IV: Table 3 (table3.md, table3.json) and its figures.
    PaperTable(supervisor::tune_cmd::PaperArgs),
    /// Benchmarks that print a table; the last line is machine-readable.
    Bench {
        /// What to measure.
        #[arg(value_enum)]
        what: BenchTarget,
        #[command(flatten)]
        lockstep: LockstepBenchArgs,
    },
    /// Make controller NAME active in a running realtime run (from another terminal).
    Swap {
        /// The run id the run printed at start (`run --run-id` sets it).
        #[arg(long = "run")]
        run: String,
        /// A controller instance name of that run's scenario.
        #[arg(long)]
        to: String,
    },
    /// Runs one ECU of a network (started by `run`; see `bus::process` for the contract).
    #[command(hide = true)]
    Ecu {
        /// plant, disturbance, controller (or pong for the benchmark).
        role: String,
        /// --run-id ID --config FILE (default: the COSIM_* environment).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

#[derive(clap::Args)]
struct LockstepBenchArgs {
    /// Setting of the final (machine-readable) line: `WAIT[@pin|@nopin]`, WAIT = `block` or
    /// `spin:<us>`; `@pin` puts the sequential chain on one CPU (the `run` default).
    #[arg(long, default_value = "block@pin")]
    wait: String,
    /// Lockstep steps per measurement (the bare ping-pong does up to 100,000 round trips).
    #[arg(long, default_value_t = 180_000)]
    steps: u64,
    /// Also measure these settings first (comma separated), e.g. `block@nopin,spin:50@nopin`.
    #[arg(long, value_delimiter = ',')]
    compare: Vec<String>,
    /// `bench realtime`: seconds of each realtime run.
    #[arg(long, default_value_t = 60.0)]
    duration_s: f64,
    /// `bench realtime`: skip the --stress run.
    #[arg(long)]
    idle_only: bool,
    /// `bench realtime`: also measure idle runs with these spin margins (us), comma separated.
    #[arg(long, value_delimiter = ',')]
    margins_us: Vec<f64>,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML), e.g. scenarios/sc2-wind-slope.toml.
    scenario: PathBuf,
    /// Output directory (created; stale result files in it are removed first).
    #[arg(long, default_value = "runs/latest")]
    out: PathBuf,
    /// Run plant, environment and controllers in this process instead of as separate ECUs.
    #[arg(long)]
    in_process: bool,
    /// Make this controller active: a name from the scenario, or a kind (pid, ...) with defaults.
    #[arg(long)]
    controller: Option<String>,
    /// How ECUs wait for their inputs: `block` or `spin:<us>` (spin, then block).
    #[arg(long, default_value_t = bus::process::DEFAULT_WAIT.to_string())]
    wait: String,
    /// Run id namespacing the run's iceoryx2 services (default: unique per run).
    #[arg(long)]
    run_id: Option<String>,
    /// How long every ECU has to connect before step 0.
    #[arg(long, default_value_t = 10_000)]
    connect_timeout_ms: u64,
    /// CPU placement of plant and controllers: `auto` (one CPU for the chain), `none`, or a CPU.
    #[arg(long, default_value = "auto")]
    pin: String,
    /// Run on wall-clock time (same as `[timing] mode = "realtime"`).
    #[arg(long)]
    realtime: bool,
    /// Realtime: add a bounded CPU load during the run (same as `[timing] stress = true`).
    #[arg(long)]
    stress: bool,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Actuation delays to inject, in ms (0 is always included as the reference).
    #[arg(long, default_value = "0,5,10,20,50,100")]
    delays: String,
    /// Controllers to compare: scenario instance names or kinds, comma separated
    /// (default: every controller of the scenario).
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<String>,
    /// Extra uniform jitter on top of each delay, in ms (seeded by the scenario).
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Relative MSE increase still counted as tolerated.
    #[arg(long, default_value_t = 0.25)]
    tolerance: f64,
    /// Output directory for sweep.md, sweep.json and delay-sweep.svg.
    #[arg(long, default_value = "runs/sweep")]
    out: PathBuf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BenchTarget {
    /// Plant substeps per second and the in-process WLTC time.
    Plant,
    /// Multi-process lockstep step time against a bare two-process iceoryx2 ping-pong.
    Lockstep,
    /// `tune` on Sc1 and the whole `tune-table`, default settings.
    Tune,
    /// A 60-s realtime run at the default periods, idle and with --stress: latency and misses.
    Realtime,
}

pub fn main() -> ExitCode {
    use std::io::IsTerminal;
    // Like any Unix filter: `supervisor run ... | head` ends quietly instead of panicking.
    // SAFETY: restoring the default disposition of a signal before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COSIM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(args),
        Command::SweepDelay(args) => sweep_delay(args),
        Command::Tune(args) => supervisor::tune_cmd::tune_main(&args).map(|_| ()),
        Command::TuneTable(args) => supervisor::tune_cmd::tune_table_main(&args).map(|_| ()),
        Command::Identify(args) => supervisor::tune_cmd::identify_main(&args),
        Command::PaperTable(args) => supervisor::tune_cmd::paper_main(&args),
        Command::Bench { what, lockstep } => match what {
            BenchTarget::Plant => crate::bench_plant::run(),
            BenchTarget::Tune => supervisor::tune_cmd::bench_tune(),
            BenchTarget::Lockstep => bench_lockstep(lockstep),
            BenchTarget::Realtime => bench_realtime(lockstep),
        },
        Command::Swap { run, to } => swap(&run, &to),
        Command::Ecu { role, args } => return ecu(&role, args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            let interrupted = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<supervisor::network::NetworkError>(),
                    Some(supervisor::network::NetworkError::Interrupted)
                )
            });
            // 128 + SIGINT, as a shell reports an interrupted command.
            ExitCode::from(if interrupted { 130 } else { 1 })
        }
    }
}

/// The error and its causes, each said once: typed errors often already include their
/// source's message, which anyhow's chain would repeat.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

fn load(path: &Path, controller: Option<&str>) -> Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(name) = controller {
        sc.select_controller(name)?;
    }
    Ok(sc)
}

fn run(args: RunArgs) -> Result<()> {
    let mut sc = load(&args.scenario, args.controller.as_deref())?;
    if args.realtime {
        sc.timing.mode = supervisor::scenario::TimeMode::Realtime;
    }
    if args.stress {
        sc.timing.stress = true;
    }
    let realtime = sc.timing.mode == supervisor::scenario::TimeMode::Realtime;
    if realtime && args.in_process {
        anyhow::bail!("--in-process runs in lockstep only; a realtime run is a network of ECUs");
    }
    if !args.in_process {
        return run_network(&args, &sc);
    }
    // What needs ECU processes cannot be honoured in one process: say so rather than ignore it.
    if !sc.process_faults.is_empty() {
        anyhow::bail!(
            "{}: [[faults]] of kind kill or stall act on ECU processes; run without --in-process",
            sc.file.display()
        );
    }
    if sc.timing.mode != supervisor::scenario::TimeMode::Lockstep {
        anyhow::bail!(
            "{}: timing.mode = \"realtime\" runs ECUs on wall-clock periods; run without --in-process",
            sc.file.display()
        );
    }
    let started = Instant::now();
    let mut rec = Recorder::create(&args.out, &sc)
        .with_context(|| format!("creating output directory {}", args.out.display()))?;
    let mut io_error = None;
    let mut steps = supervisor::timing::Latency::default();
    let mut last = Instant::now();
    let result = sim::run(&sc, |s| {
        let now = Instant::now();
        if s.step > 0 {
            steps.record((now - last).as_nanos() as u64);
        }
        last = now;
        if io_error.is_none() {
            io_error = rec.add(s).err();
        }
    });
    if let Some(e) = io_error {
        let _ = rec.fail(&e.to_string());
        return Err(e).context(format!("writing {}", args.out.join("trace.csv").display()));
    }
    if let Err(e) = result {
        let msg = e.to_string();
        rec.fail(&msg)?;
        return Err(e).context(format!("running {}", args.scenario.display()));
    }
    let m = rec
        .finish(&sc)
        .with_context(|| format!("writing results to {}", args.out.display()))?;
    let wall_s = started.elapsed().as_secs_f64();
    let timing = supervisor::timing::TimingReport {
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
    supervisor::record::write_json(&args.out.join("timing.json"), &timing)?;
    print_summary(&sc, &m, wall_s, "in-process", &args.out);
    Ok(())
}

/// The one-line result of a run: tracking, energy, simulated and wall time.
fn print_summary(
    sc: &Scenario,
    m: &supervisor::record::Metrics,
    wall_s: f64,
    mode: &str,
    out: &Path,
) {
    let sim_s = sc.steps as f64 * sc.ts_s;
    println!(
        "{}: mse={:.4} iae={:.2} energy={:.3} kWh ({}) sim={sim_s:.1} s wall={wall_s:.2} s ({:.0}x realtime) mode={mode} out={}",
        sc.name,
        m.mse,
        m.iae,
        m.energy_kwh,
        m.wh_per_km.map_or("-".into(), |w| format!("{w:.1} Wh/km")),
        sim_s / wall_s,
        out.display()
    );
}

fn sweep_delay(args: SweepArgs) -> Result<()> {
    use supervisor::sweep;
    let sc = load(&args.scenario, None)?;
    let settings = sweep::SweepSettings {
        delays_ms: sweep::parse_delays(&args.delays)?,
        controllers: args.controllers,
        jitter_ms: args.jitter_ms,
        tolerance: args.tolerance,
    };
    let started = Instant::now();
    let report = sweep::sweep(&sc, &settings)?;
    report.write(&args.out)?;
    print!("{}", report.markdown());
    println!(
        "{} runs in {:.1} s; wrote {}",
        report.points.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

fn pin(s: &str) -> Result<Option<usize>> {
    Ok(match s {
        "auto" => supervisor::launch::pick_cpu(std::process::id()),
        "none" => None,
        n => {
            let cpu: usize = n
                .parse()
                .with_context(|| format!("--pin `{n}`: expected auto, none or a CPU number"))?;
            let allowed = supervisor::launch::allowed_cpus();
            if !allowed.contains(&cpu) {
                anyhow::bail!("--pin `{n}`: this process may only run on CPUs {allowed:?}");
            }
            Some(cpu)
        }
    })
}

fn wait_strategy(s: &str) -> Result<bus::WaitStrategy> {
    bus::WaitStrategy::parse(s)
        .with_context(|| format!("--wait `{s}`: expected `block` or `spin:<us>`"))
}

/// `run` without `--in-process`: every ECU its own process, in lockstep.
fn run_network(args: &RunArgs, sc: &Scenario) -> Result<()> {
    use supervisor::network::{self, NetworkOptions};
    bus::port::quiet_iceoryx_log();
    bus::port::install_termination_handler();
    let run_id = match &args.run_id {
        Some(id) => bus::RunId::new(id)?,
        None => bus::RunId::new(&format!(
            "r{}x{:x}",
            std::process::id(),
            bus::monotonic_ns() % (1 << 40)
        ))?,
    };
    let opts = NetworkOptions {
        exe: std::env::current_exe().context("locating the supervisor binary")?,
        run_id,
        wait: wait_strategy(&args.wait)?,
        connect_timeout: std::time::Duration::from_millis(args.connect_timeout_ms),
        pin: pin(&args.pin)?,
    };
    if sc.timing.mode == supervisor::scenario::TimeMode::Realtime {
        // Printed first, so a second terminal can `swap --run ID --to NAME`.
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
    let started = Instant::now();
    let mut rec = Recorder::create(&args.out, sc)
        .with_context(|| format!("creating output directory {}", args.out.display()))?;
    let timing = match network::run(sc, &opts, &mut rec) {
        Ok(t) => t,
        Err(e) => {
            let msg = e.to_string();
            let _ = rec.fail(&msg);
            return Err(e).context(format!(
                "running {} as ECU network (run {}); trace up to the failure in {}",
                args.scenario.display(),
                opts.run_id,
                args.out.join("trace.csv").display()
            ));
        }
    };
    let m = rec
        .finish(sc)
        .with_context(|| format!("writing results to {}", args.out.display()))?;
    supervisor::record::write_json(&args.out.join("timing.json"), &timing)?;
    let wall_s = started.elapsed().as_secs_f64();
    print_summary(sc, &m, wall_s, "multi-process", &args.out);
    println!("{}", timing.summary());
    Ok(())
}

fn ecu(role: &str, args: Vec<String>) -> ExitCode {
    match role {
        "plant" => plant::ecu::main(args),
        "disturbance" => disturbance::ecu::main(args),
        "controller" => controller::ecu::main(args),
        "pong" => supervisor::bench_lockstep::pong_main(args),
        // Test-only fault injection: a realtime controller that sends NaN from a step on.
        "faulty-controller" => match args.split_first() {
            Some((k, rest)) if k.parse::<u64>().is_ok() => {
                controller::ecu::main_with(rest.to_vec(), k.parse().ok())
            }
            _ => {
                eprintln!("error: faulty-controller: expected NAN_FROM_STEP first");
                ExitCode::from(2)
            }
        },
        other => {
            eprintln!("error: unknown ECU role `{other}` (plant, disturbance, controller)");
            ExitCode::from(2)
        }
    }
}

fn swap(run: &str, to: &str) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    let r = supervisor::swap::swap(run, to)?;
    println!("run {run}: swap to `{to}` requested at step {}", r.step);
    Ok(())
}

fn bench_realtime(a: LockstepBenchArgs) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    bus::port::install_termination_handler();
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    supervisor::bench_realtime::run(&exe, a.duration_s, a.idle_only, &a.margins_us)
}

fn bench_lockstep(a: LockstepBenchArgs) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    use supervisor::bench_lockstep::{run, Setting};
    let setting = |s: &str| {
        Setting::parse(s).with_context(|| {
            format!("`{s}`: expected WAIT[@pin|@nopin], WAIT = block or spin:<us>")
        })
    };
    let compare = a
        .compare
        .iter()
        .map(|w| setting(w))
        .collect::<Result<Vec<_>>>()?;
    run(&exe, setting(&a.wait)?, a.steps, &compare)
}

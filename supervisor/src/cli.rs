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
    },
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
    /// `tune` on Sc1 and the whole `tune-table`, default settings.
    Tune,
}

pub fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COSIM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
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
        Command::Bench { what } => match what {
            BenchTarget::Plant => crate::bench_plant::run(),
            BenchTarget::Tune => supervisor::tune_cmd::bench_tune(),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn load(path: &Path, controller: Option<&str>) -> Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(name) = controller {
        sc.select_controller(name)?;
    }
    Ok(sc)
}

fn run(args: RunArgs) -> Result<()> {
    let sc = load(&args.scenario, args.controller.as_deref())?;
    let started = Instant::now();
    let mut rec = Recorder::create(&args.out, &sc)
        .with_context(|| format!("creating output directory {}", args.out.display()))?;
    let mut io_error = None;
    let result = sim::run(&sc, |s| {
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
    println!(
        "{}: mse={:.4} iae={:.2} energy={:.3} kWh ({}) sim={:.1} s wall={:.2} s ({:.0}x realtime) mode=in-process out={}",
        sc.name,
        m.mse,
        m.iae,
        m.energy_kwh,
        m.wh_per_km.map_or("-".into(), |w| format!("{w:.1} Wh/km")),
        sc.steps as f64 * sc.ts_s,
        wall_s,
        sc.steps as f64 * sc.ts_s / wall_s,
        args.out.display()
    );
    Ok(())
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

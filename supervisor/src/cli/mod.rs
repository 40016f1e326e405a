//! The command line: clap definitions and dispatch, nothing else. Each subcommand group's
//! arguments and their mapping onto the library live in one file: `run` (run, swap, the hidden
//! ECU roles), `experiments` (tune, tune-table and their `--fitness`, merge-table, identify,
//! paper-table, sweep-delay), `robustness` (the Monte-Carlo study), `bench`, `placement` (where
//! `run --host` and `[hosts]` put the ECUs).

mod bench;
mod experiments;
mod fmi;
mod placement;
mod robustness;
mod run;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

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
    Run(run::RunArgs),
    /// Control quality against injected controller-to-plant delay, per controller.
    SweepDelay(experiments::SweepArgs),
    /// Monte-Carlo study of controllers over sampled vehicles and conditions ([robustness]).
    Robustness(robustness::RobustnessArgs),
    /// GA-tune a PID on a scenario (fitness = 1 / MSE of the closed loop, or --fitness) and write the gains.
    Tune(experiments::TuneArgs),
    /// GA-tune the Sc3 gain table over (v_ref, slope, wind) operating points.
    TuneTable(experiments::TuneTableArgs),
    /// Join the part files of `tune-table --shard I/N` into the gain table file.
    MergeTable(experiments::MergeTableArgs),
    /// Fit a FOPDT model to an open-loop pedal step of the plant (for the SIMC baseline).
    Identify(experiments::IdentifyArgs),
    /// Run the paper's section IV: Table 3 (table3.md, table3.json) and its figures.
    PaperTable(experiments::PaperArgs),
    /// Benchmarks that print a table; the last line is machine-readable.
    Bench {
        /// What to measure.
        #[arg(value_enum)]
        what: bench::BenchTarget,
        #[command(flatten)]
        lockstep: bench::LockstepBenchArgs,
    },
    /// Write the vehicle (or the PID) as a co-simulation FMU, FMI 3.0 or 2.0.
    ExportFmu(fmi::ExportFmuArgs),
    /// Write RUN_DIR/trace.mcap from the run's trace.csv and events.jsonl (for Foxglove).
    ExportMcap {
        /// A run's output directory (the `--out` of `run`).
        run_dir: std::path::PathBuf,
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
    /// Run, on this host, the ECUs that a supervisor on another host places here with
    /// `run --host ROLE=ENDPOINT` (needs the `hosts` feature).
    Agent {
        /// The endpoint to listen on, reachable from the supervisor's host, e.g.
        /// `tcp/10.0.0.2:7447`.
        #[arg(long, value_name = "ENDPOINT")]
        listen: String,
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

pub fn main() -> ExitCode {
    use std::io::IsTerminal;
    // Like any Unix filter: `supervisor run ... | head` ends quietly instead of panicking.
    // SAFETY: restoring the default disposition of a signal before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let subscriber = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COSIM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .finish();
    // Not `.init()`: that would also take the `log` crate's logger, which `fmu-host` needs to
    // keep an FMU's own log lines for its error messages (it forwards them to tracing).
    let _ = tracing::subscriber::set_global_default(subscriber);
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run::run(args),
        Command::SweepDelay(args) => experiments::sweep_delay(args),
        Command::Robustness(args) => robustness::robustness(args),
        Command::Tune(args) => experiments::tune(&args),
        Command::TuneTable(args) => experiments::tune_table(&args),
        Command::MergeTable(args) => experiments::merge_table(&args),
        Command::Identify(args) => experiments::identify(&args),
        Command::PaperTable(args) => experiments::paper_table(&args),
        Command::Bench { what, lockstep } => bench::bench(what, lockstep),
        Command::ExportFmu(args) => fmi::export_fmu(&args),
        Command::Swap { run, to } => run::swap(&run, &to),
        Command::Agent { listen } => run::agent(&listen),
        Command::ExportMcap { run_dir } => run::export_mcap(&run_dir),
        Command::Ecu { role, args } => return run::ecu(&role, args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            let interrupted = e.chain().any(|c| {
                use crate::run::network::NetworkError;
                matches!(
                    c.downcast_ref::<NetworkError>(),
                    Some(NetworkError::Interrupted | NetworkError::StoppedByUser)
                ) || c.downcast_ref::<crate::run::Interrupted>().is_some()
            });
            // 128 + SIGINT, as a shell reports an interrupted command (or a stop from --live).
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

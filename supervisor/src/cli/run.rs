//! `run`, `swap`, and the hidden `ecu` roles a network run starts.

use super::placement;
use crate::dashboard::Dashboard;
use crate::run::network::{launch, swap as swap_client, NetworkOptions};
use crate::run::recorded::{self, RecordOptions};
use crate::scenario::{Scenario, TimeMode};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct RunArgs {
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
    /// Do not write trace.mcap (written by default, for Foxglove and other MCAP readers).
    #[arg(long)]
    no_mcap: bool,
    /// Watch the run on a terminal dashboard (realtime runs, or lockstep runs with --rtf); keys
    /// swap the controller (1-9, arrows + Enter), pause (p, paced lockstep) and stop (q).
    #[arg(long)]
    live: bool,
    /// Lockstep: pace the run at this real-time factor (1 = wall-clock speed, 0.5 = half).
    #[arg(long, value_name = "X")]
    rtf: Option<f64>,
    /// Run ECU ROLE (plant, disturbance, or a controller's name) on the host whose agent
    /// listens at ENDPOINT (`supervisor agent --listen ENDPOINT` there), e.g.
    /// `--host pid=tcp/10.0.0.2:7447`; repeatable. Needs `--listen` and the `hosts` feature.
    #[arg(long = "host", value_name = "ROLE=ENDPOINT", value_parser = parse_host)]
    hosts: Vec<(String, String)>,
    /// With `--host`: the endpoint this supervisor listens on, reachable from the other hosts,
    /// e.g. `tcp/10.0.0.1:7447`.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Option<String>,
    /// Lockstep: stop when no step completes for this long, naming the ECU the plant waits for
    /// (default: `[timing] progress_timeout_s`, else 10).
    #[arg(long, value_parser = progress_timeout_s)]
    progress_timeout_s: Option<f64>,
}

fn parse_host(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((role, endpoint)) if !role.is_empty() && !endpoint.is_empty() => {
            Ok((role.to_string(), endpoint.to_string()))
        }
        _ => Err(format!(
            "`{s}`: expected ROLE=ENDPOINT, e.g. pid=tcp/10.0.0.2:7447"
        )),
    }
}

fn progress_timeout_s(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    scenario::check_progress_timeout_s(v)
}

/// The scenario at `path`, with `controller` made active if given.
pub fn load(path: &Path, controller: Option<&str>) -> Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(name) = controller {
        sc.select_controller(name)?;
    }
    Ok(sc)
}

pub fn run(args: RunArgs) -> Result<()> {
    let mut sc = load(&args.scenario, args.controller.as_deref())?;
    if args.realtime {
        sc.timing.mode = TimeMode::Realtime;
    }
    if args.stress {
        sc.timing.stress = true;
    }
    if let Some(t) = args.progress_timeout_s {
        sc.timing.progress_timeout_s = Some(t);
    }
    let realtime = sc.timing.mode == TimeMode::Realtime;
    if realtime && args.in_process {
        anyhow::bail!("--in-process runs in lockstep only; a realtime run is a network of ECUs");
    }
    check_watch_options(&args, realtime, sc.ts_s)?;
    let mut ro = RecordOptions {
        mcap: !args.no_mcap,
        rtf: args.rtf,
        live: None,
    };
    let hosts = placement::placement(
        &sc,
        &args.scenario,
        &placement::PlacementArgs {
            hosts: &args.hosts,
            listen: args.listen.as_deref(),
            in_process: args.in_process,
        },
    )?;
    if args.in_process {
        return recorded::in_process(&sc, &args.out, &ro);
    }
    let mut opts = network_options(&args, &sc)?;
    opts.hosts = hosts;
    bus::port::quiet_iceoryx_log();
    bus::port::install_termination_handler();
    if args.live {
        let (mut handle, view) = crate::run::live::channel(&sc, args.rtf);
        let chain_cpus = crate::run::network::sched::chain_cpus(&sc, opts.pin);
        let dashboard = Dashboard::start(view, &args.out, chain_cpus)?;
        handle.on_close(move || drop(dashboard));
        ro.live = Some(handle);
    }
    recorded::network(&sc, &opts, &args.out, ro)
}

/// `--live` and `--rtf` watch and pace an ECU network: refuse what they cannot do.
fn check_watch_options(args: &RunArgs, realtime: bool, ts_s: f64) -> Result<()> {
    if (args.live || args.rtf.is_some()) && args.in_process {
        anyhow::bail!("--live and --rtf watch and pace the ECU network; drop --in-process");
    }
    if let Some(rtf) = args.rtf {
        if realtime {
            anyhow::bail!("--rtf paces a lockstep run; a realtime run already runs on wall-clock time (drop --rtf)");
        }
        // One step per Ts / rtf of wall time, while the plant's publish waits for the
        // supervisor: it gives up after bus::lockstep::SEND_GIVE_UP, so keep a step short.
        if !(rtf.is_finite() && rtf > 0.0 && ts_s / rtf <= 2.0) {
            anyhow::bail!(
                "--rtf {rtf}: expected a real-time factor > 0 with at most 2 s of wall time per {ts_s} s sample (>= {})",
                ts_s / 2.0
            );
        }
    }
    if args.live && !realtime && args.rtf.is_none() {
        anyhow::bail!("--live on a lockstep run needs --rtf X (e.g. --rtf 1): unpaced, it ends in a fraction of a second");
    }
    Ok(())
}

/// `export-mcap RUN_DIR`: `trace.mcap` from a run directory's files.
pub fn export_mcap(dir: &Path) -> Result<()> {
    let e = crate::report::mcap::export::export(dir)?;
    println!(
        "{}: {} rows, {} events (log time = simulated time)",
        e.path.display(),
        e.rows,
        e.events
    );
    Ok(())
}

fn network_options(args: &RunArgs, sc: &Scenario) -> Result<NetworkOptions> {
    let run_id = match &args.run_id {
        Some(id) => bus::RunId::new(id)?,
        None => crate::run::network::registry::unique_run_id("r"),
    };
    Ok(NetworkOptions {
        exe: std::env::current_exe().context("locating the supervisor binary")?,
        run_id,
        wait: wait_strategy(&args.wait)?,
        connect_timeout: std::time::Duration::from_millis(args.connect_timeout_ms),
        pin: pin(&args.pin)?,
        hosts: Default::default(),
        progress_timeout: sc.timing.progress_timeout(),
    })
}

fn pin(s: &str) -> Result<Option<usize>> {
    Ok(match s {
        "auto" => launch::pick_cpu(std::process::id()),
        "none" => None,
        n => {
            let cpu: usize = n
                .parse()
                .with_context(|| format!("--pin `{n}`: expected auto, none or a CPU number"))?;
            let allowed = launch::allowed_cpus();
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

pub fn swap(run: &str, to: &str) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    let r = swap_client::swap(run, to)?;
    println!("run {run}: swap to `{to}` requested at step {}", r.step);
    Ok(())
}

/// `agent --listen ENDPOINT`.
pub fn agent(listen: &str) -> Result<()> {
    #[cfg(feature = "hosts")]
    {
        bus::port::quiet_iceoryx_log();
        bus::port::install_termination_handler();
        let exe = std::env::current_exe().context("locating the supervisor binary")?;
        crate::run::network::hosts::agent::serve(listen, &exe)?;
        Ok(())
    }
    #[cfg(not(feature = "hosts"))]
    anyhow::bail!(
        "agent --listen {listen}: this binary was built without the `hosts` feature (rebuild with `cargo build --release --features hosts`)"
    )
}

pub fn ecu(role: &str, args: Vec<String>) -> ExitCode {
    match role {
        "plant" => plant::ecu::main(args),
        "disturbance" => disturbance::ecu::main(args),
        "controller" => controller::ecu::main(args),
        "fmu-plant" => fmu_host::ecu::plant_main(args),
        "fmu-controller" => fmu_host::ecu::controller_main(args),
        "pong" => crate::bench::lockstep::pong_main(args),
        "floor" => crate::bench::floor::floor_main(args),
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
        // Test-only: a controller that connects and heartbeats but never answers (a hung
        // external program), for the progress watchdog.
        "hung-controller" => hung_controller(args),
        other => {
            eprintln!("error: unknown ECU role `{other}` (plant, disturbance, controller)");
            ExitCode::from(2)
        }
    }
}

/// Opens a controller's ports, announces READY, then waits for STOP without ever answering.
fn hung_controller(args: Vec<String>) -> ExitCode {
    bus::process::ecu_main("hung controller", args, |env| {
        let cfg: controller::ecu::ControllerEcuConfig =
            env.config().map_err(bus::BusError::Protocol)?;
        let mut link =
            bus::lockstep::ControllerLink::<bus::Ipc>::open(&env.run, cfg.index, env.wait)?;
        link.ecu.ready(env.connect_timeout)?;
        link.ecu.wait_for(|| Ok(None::<()>))
    })
}

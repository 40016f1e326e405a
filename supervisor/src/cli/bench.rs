//! `bench`: which benchmark, and the options of the lockstep and realtime ones.

use crate::bench;
use anyhow::{Context, Result};

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum BenchTarget {
    /// Plant substeps per second and the in-process WLTC time.
    Plant,
    /// Multi-process lockstep step time against a bare two-process iceoryx2 ping-pong.
    Lockstep,
    /// `tune` on Sc1 and the whole `tune-table`, default settings.
    Tune,
    /// 60-s realtime runs at the default periods, with --stress and idle, each after the host's
    /// floor (a bare 1 ms timer) under the same load: latency, misses, ratios to the floor.
    Realtime,
    /// The controller local vs on another namespace-host: lockstep step and realtime latency
    /// (root, feature `hosts`; uses --steps and --duration-s).
    Hosts,
    /// A long realtime run (--duration-s, default 600) under stress bursts: misses, latency,
    /// ECU memory growth, plant ticks executed against due; fails on a miss, growth or drift.
    Soak,
    /// Wall time of a lockstep network run (default WLTC) with and without trace.mcap
    /// (uses --scenario, --reps).
    Mcap,
    /// A realtime run (default scenarios/live.toml) plain and with --live in tmux: deadline
    /// misses, link p99 per pair and pooled (uses --scenario, --reps, --from-pair, --log).
    Live,
}

#[derive(clap::Args)]
pub struct LockstepBenchArgs {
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
    /// `bench realtime`: seconds of each realtime run (`bench soak`: of the soak, default 600).
    #[arg(long)]
    duration_s: Option<f64>,
    /// `bench realtime`: seconds of each floor run (the bare timer before each run).
    #[arg(long, default_value_t = 30.0)]
    floor_s: f64,
    /// `bench realtime|soak`: the ECUs' scheduler, `fifo` or `other`.
    #[arg(long, value_enum, default_value_t = Scheduler::Fifo)]
    scheduler: Scheduler,
    /// `bench realtime`: skip the --stress run.
    #[arg(long)]
    idle_only: bool,
    /// `bench realtime`: also measure idle runs with these spin margins (us), comma separated.
    #[arg(long, value_delimiter = ',')]
    margins_us: Vec<f64>,
    /// `bench mcap|live`: the scenario to run (default scenarios/wltc3b.toml, scenarios/live.toml).
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// `bench mcap|live`: interleaved pairs of runs (medians are reported; `live` with --log:
    /// 0 only summarises the log).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(0..=50))]
    reps: u64,
    /// `bench live`: number of the first pair (a chunk after earlier ones: its parity decides
    /// which run of a pair goes first).
    #[arg(long, default_value_t = 0)]
    from_pair: usize,
    /// `bench live`: append every run to this file (JSON lines) and summarise every run in it,
    /// so a long measurement can be taken in chunks.
    #[arg(long)]
    log: Option<std::path::PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Scheduler {
    Fifo,
    Other,
}

impl From<Scheduler> for bus::rt_sched::SchedPolicy {
    fn from(s: Scheduler) -> Self {
        match s {
            Scheduler::Fifo => Self::Fifo,
            Scheduler::Other => Self::Other,
        }
    }
}

pub fn bench(what: BenchTarget, args: LockstepBenchArgs) -> Result<()> {
    match what {
        BenchTarget::Plant => bench::plant::run(),
        BenchTarget::Tune => bench::tune::run(),
        BenchTarget::Lockstep => lockstep(args),
        BenchTarget::Realtime => realtime(args),
        BenchTarget::Hosts => hosts(args),
        BenchTarget::Soak => soak(args),
        BenchTarget::Mcap | BenchTarget::Live => observe(what, args),
    }
}

fn observe(what: BenchTarget, a: LockstepBenchArgs) -> Result<()> {
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    let live = matches!(what, BenchTarget::Live);
    let default = if live {
        "scenarios/live.toml"
    } else {
        "scenarios/wltc3b.toml"
    };
    let scenario = a.scenario.unwrap_or_else(|| default.into());
    if !scenario.is_file() {
        anyhow::bail!(
            "{}: no such scenario file (run from the repository root, or pass --scenario)",
            scenario.display()
        );
    }
    let reps = a.reps as usize;
    if live {
        if reps == 0 && a.log.is_none() {
            anyhow::bail!("bench live --reps 0 summarises a --log FILE of earlier runs; pass --log or --reps N >= 1");
        }
        bench::live::live(&bench::live::LiveBench {
            exe: &exe,
            scenario: &scenario,
            pairs: reps,
            from_pair: a.from_pair,
            log: a.log.as_deref(),
        })
    } else {
        if reps == 0 {
            anyhow::bail!("bench mcap --reps 0: expected at least one pair");
        }
        bench::observe::mcap(&exe, &scenario, reps)
    }
}

fn hosts(a: LockstepBenchArgs) -> Result<()> {
    #[cfg(feature = "hosts")]
    {
        let exe = std::env::current_exe().context("locating the supervisor binary")?;
        let work = std::env::current_dir()?.join("runs").join("bench-hosts");
        bench::hosts::run(&exe, &work, a.steps, a.duration_s.unwrap_or(60.0))
    }
    #[cfg(not(feature = "hosts"))]
    {
        let _ = a;
        anyhow::bail!("bench hosts: this binary was built without the `hosts` feature (rebuild with `cargo build --release --features hosts`)")
    }
}

fn soak(a: LockstepBenchArgs) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    bus::port::install_termination_handler();
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    bench::soak::run(&exe, a.duration_s.unwrap_or(600.0), a.scheduler.into())
}

fn realtime(a: LockstepBenchArgs) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    bus::port::install_termination_handler();
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    let b = bench::realtime::RealtimeBench {
        duration_s: a.duration_s.unwrap_or(60.0),
        floor_s: a.floor_s,
        idle_only: a.idle_only,
        margins_us: a.margins_us,
        scheduler: a.scheduler.into(),
    };
    bench::realtime::run(&exe, &b)
}

fn lockstep(a: LockstepBenchArgs) -> Result<()> {
    bus::port::quiet_iceoryx_log();
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    use bench::lockstep::{run, Setting};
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

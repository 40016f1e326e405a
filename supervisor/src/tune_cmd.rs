//! The command-line side of tuning: `tune`, `tune-table`, `identify`, `paper-table` and
//! `bench tune` (argument structs and handlers; the logic is in [`crate::tune`] and
//! [`crate::paper`]). `cli.rs` only adds the subcommand variants and dispatch lines.

use crate::paper;
use crate::record::write_json;
use crate::scenario::Scenario;
use crate::tune::{self, IdentifySettings, TableSettings};
use anyhow::{Context, Result};
use controller::ga::GaSettings;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Defaults of `tune` (chosen so Sc1 tunes in well under 30 s on 2 cores, see `bench tune`).
pub const TUNE_POPULATION: usize = 24;
pub const TUNE_GENERATIONS: usize = 20;
/// Defaults of `tune-table`: grid points per axis (v_ref, slope, wind), cell length, GA size.
pub const TABLE_POINTS: [usize; 3] = [7, 5, 6];
pub const TABLE_CELL_S: f64 = 20.0;
pub const TABLE_POPULATION: usize = 16;
pub const TABLE_GENERATIONS: usize = 12;

/// GA options shared by `tune` and `tune-table`.
#[derive(clap::Args, Debug, Clone)]
pub struct GaArgs {
    /// Individuals per generation [default: 24 for `tune`, 16 per node for `tune-table`].
    #[arg(long)]
    pub population: Option<usize>,
    /// Generations [default: 20 for `tune`, 12 per node for `tune-table`].
    #[arg(long)]
    pub generations: Option<usize>,
    /// Kp bounds LO,HI.
    #[arg(long, value_parser = parse_bounds, default_value = "0,1000")]
    pub kp: [f64; 2],
    /// Ki bounds LO,HI.
    #[arg(long, value_parser = parse_bounds, default_value = "0,500")]
    pub ki: [f64; 2],
    /// Kd bounds LO,HI.
    #[arg(long, value_parser = parse_bounds, default_value = "0,100")]
    pub kd: [f64; 2],
    /// Probability of blend crossover.
    #[arg(long, default_value_t = 0.8)]
    pub crossover_rate: f64,
    /// BLX-alpha of the blend crossover.
    #[arg(long, default_value_t = 0.3)]
    pub blend_alpha: f64,
    /// Per-gene mutation probability.
    #[arg(long, default_value_t = 0.2)]
    pub mutation_rate: f64,
    /// Mutation standard deviation, fraction of the gene's range.
    #[arg(long, default_value_t = 0.1)]
    pub mutation_sigma: f64,
    /// Best individuals kept unchanged each generation.
    #[arg(long, default_value_t = 2)]
    pub elite: usize,
    /// Tournament size of the selection.
    #[arg(long, default_value_t = 3)]
    pub tournament: usize,
    /// Seed of the GA.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn parse_bounds(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || format!("`{s}`: expected LO,HI (two numbers, LO <= HI)");
    if parts.len() != 2 {
        return Err(bad());
    }
    let lo: f64 = parts[0].parse().map_err(|_| bad())?;
    let hi: f64 = parts[1].parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(bad());
    }
    Ok([lo, hi])
}

impl GaArgs {
    pub fn settings(&self, population: usize, generations: usize) -> GaSettings {
        GaSettings {
            population: self.population.unwrap_or(population),
            generations: self.generations.unwrap_or(generations),
            bounds: [self.kp, self.ki, self.kd],
            crossover_rate: self.crossover_rate,
            blend_alpha: self.blend_alpha,
            mutation_rate: self.mutation_rate,
            mutation_sigma: self.mutation_sigma,
            elite: self.elite,
            tournament: self.tournament,
            seed: self.seed,
        }
    }

    /// The defaults, as if no option were given.
    pub fn defaults() -> Self {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct P {
            #[command(flatten)]
            ga: GaArgs,
        }
        P::parse_from(["p"]).ga
    }
}

#[derive(clap::Args, Debug)]
pub struct TuneArgs {
    /// Scenario whose closed-loop MSE the GA minimises, e.g. scenarios/sc1-no-disturbance.toml.
    pub scenario: PathBuf,
    /// Result file (kp, ki, kd, mse, GA settings and history), e.g. scenarios/gains/sc1.json.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub ga: GaArgs,
}

#[derive(clap::Args, Debug)]
pub struct TuneTableArgs {
    /// Result file, e.g. scenarios/gain-table.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Grid points over v_ref in [0, 30] m/s.
    #[arg(long, default_value_t = TABLE_POINTS[0])]
    pub v_points: usize,
    /// Grid points over slope in [-10, 10] deg.
    #[arg(long, default_value_t = TABLE_POINTS[1])]
    pub slope_points: usize,
    /// Grid points over wind in [-10, 15] m/s.
    #[arg(long, default_value_t = TABLE_POINTS[2])]
    pub wind_points: usize,
    /// Length of each node's closed-loop cell scenario, s.
    #[arg(long, default_value_t = TABLE_CELL_S)]
    pub cell_s: f64,
    #[command(flatten)]
    pub ga: GaArgs,
}

#[derive(clap::Args, Debug)]
pub struct IdentifyArgs {
    /// Scenario whose vehicle is identified (flat road, no wind).
    #[arg(default_value = "scenarios/sc1-no-disturbance.toml")]
    pub scenario: PathBuf,
    /// Result file, e.g. scenarios/gains/fopdt.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Operating speed, m/s.
    #[arg(long, default_value_t = IdentifySettings::default().v0_mps)]
    pub v0: f64,
    /// Accelerator step, percent.
    #[arg(long, default_value_t = IdentifySettings::default().du_pct)]
    pub du: f64,
}

#[derive(clap::Args, Debug)]
pub struct PaperArgs {
    /// Output directory for table3.md, table3.json and the figures.
    #[arg(long, default_value = "runs/table3")]
    pub out: PathBuf,
    /// Directory with sc1-no-disturbance.toml, sc2-wind-slope.toml, step.toml, gains/ and
    /// gain-table.json.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
}

fn progress_bar(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{bar:30}}] {{pos}}/{{len}} {{msg}} elapsed {{elapsed}} left {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

fn write_result(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    write_json(path, value).with_context(|| format!("writing {}", path.display()))
}

/// `tune`: returns the result too (for `bench tune`).
pub fn tune_main(args: &TuneArgs) -> Result<tune::TuneResult> {
    let sc = Scenario::load(&args.scenario)?;
    let settings = args.ga.settings(TUNE_POPULATION, TUNE_GENERATIONS);
    let bar = progress_bar(settings.generations as u64, "generation");
    let started = Instant::now();
    let r = tune::tune(&sc, &settings, |g| {
        bar.set_position(g.generation as u64 + 1);
        bar.set_message(format!(
            "best fitness {:.4} (MSE {:.4}) kp={:.2} ki={:.2} kd={:.3}",
            g.best.fitness,
            1.0 / g.best.fitness,
            g.best.genes[0],
            g.best.genes[1],
            g.best.genes[2]
        ));
    })
    .with_context(|| format!("tuning {}", args.scenario.display()))?;
    bar.finish_and_clear();
    write_result(&args.out, &r)?;
    println!(
        "{}: kp={} ki={} kd={} mse={:.5} ({} evaluations, {:.1} s) -> {}",
        sc.name,
        r.kp,
        r.ki,
        r.kd,
        r.mse,
        r.evaluations,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(r)
}

pub fn table_settings(args: &TuneTableArgs) -> TableSettings {
    TableSettings::grid(
        [args.v_points, args.slope_points, args.wind_points],
        args.cell_s,
        args.ga.settings(TABLE_POPULATION, TABLE_GENERATIONS),
    )
}

pub fn tune_table_main(args: &TuneTableArgs) -> Result<tune::TableResult> {
    let settings = table_settings(args);
    let bar = progress_bar(settings.cells() as u64, "cell");
    let started = Instant::now();
    let r = tune::tune_table(&settings, || bar.inc(1)).context("tuning the gain table")?;
    bar.finish_and_clear();
    write_result(&args.out, &r)?;
    let mean_mse = r.mse.iter().sum::<f64>() / r.mse.len() as f64;
    println!(
        "gain table: {} nodes ({} x {} x {}), mean cell MSE {:.4}, {:.1} s -> {}",
        r.mse.len(),
        settings.v_ref_mps.len(),
        settings.slope_deg.len(),
        settings.wind_mps.len(),
        mean_mse,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(r)
}

pub fn identify_main(args: &IdentifyArgs) -> Result<()> {
    let sc = Scenario::load(&args.scenario)?;
    let s = IdentifySettings {
        v0_mps: args.v0,
        du_pct: args.du,
        ..IdentifySettings::default()
    };
    let r = tune::identify(&sc, &s)
        .with_context(|| format!("identifying {}", args.scenario.display()))?;
    write_result(&args.out, &r)?;
    println!(
        "FOPDT at {} m/s, +{} %: k={:.4} (m/s)/% tau={:.2} s theta={:.3} s; SIMC PI kp={:.3} ki={:.4} -> {}",
        s.v0_mps,
        s.du_pct,
        r.fit.gain,
        r.fit.tau_s,
        r.fit.theta_s,
        r.simc.kp,
        r.simc.ki,
        args.out.display()
    );
    Ok(())
}

pub fn paper_main(args: &PaperArgs) -> Result<()> {
    let started = Instant::now();
    let t = paper::paper_table(&args.scenarios, &args.out)?;
    print!("{}", t.markdown());
    println!(
        "wrote {} ({:.1} s)",
        args.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `scenarios/NAME` of the working directory, or of the source tree this binary was built from.
fn shipped(name: &str) -> PathBuf {
    let local = Path::new("scenarios").join(name);
    if local.exists() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(name)
    }
}

/// `bench tune`: `tune` on Sc1 and the whole `tune-table`, both with default settings.
pub fn bench_tune() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("cosim-bench-tune-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let threads = rayon::current_num_threads();
    let t0 = Instant::now();
    let r = tune_main(&TuneArgs {
        scenario: shipped("sc1-no-disturbance.toml"),
        out: dir.join("sc1.json"),
        ga: GaArgs::defaults(),
    })?;
    let tune_s = t0.elapsed().as_secs_f64();
    let targs = TuneTableArgs {
        out: dir.join("gain-table.json"),
        v_points: TABLE_POINTS[0],
        slope_points: TABLE_POINTS[1],
        wind_points: TABLE_POINTS[2],
        cell_s: TABLE_CELL_S,
        ga: GaArgs::defaults(),
    };
    let ts = table_settings(&targs);
    let t1 = Instant::now();
    tune_table_main(&targs)?;
    let table_s = t1.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    println!();
    println!("| what | settings | evaluations | wall s | target |");
    println!("|---|---|---:|---:|---|");
    println!(
        "| tune Sc1 (180 s scenario) | population {} x {} generations | {} | {:.1} | < 30 s |",
        r.settings.population, r.settings.generations, r.evaluations, tune_s
    );
    let per_cell = ts.ga.population + (ts.ga.generations - 1) * (ts.ga.population - ts.ga.elite);
    println!(
        "| tune-table ({} nodes, {} s cells) | population {} x {} generations per node | {} | {:.1} | < 600 s |",
        ts.cells(),
        ts.cell_s,
        ts.ga.population,
        ts.ga.generations,
        per_cell * ts.cells(),
        table_s
    );
    println!("rayon threads: {threads}");
    println!("tune_sc1_s={tune_s:.2} tune_table_s={table_s:.2}");
    Ok(())
}

//! `tune`, `tune-table`, `merge-table`, `identify`, `paper-table`, `sweep-delay`: their arguments, mapped onto
//! [`crate::experiments::commands`].

use super::run::load;
use crate::experiments::commands::{
    self, TABLE_CELL_S, TABLE_GENERATIONS, TABLE_POINTS, TABLE_POPULATION, TUNE_GENERATIONS,
    TUNE_POPULATION,
};
use crate::experiments::fitness::{EnsembleStatistic, Objective};
use crate::experiments::shard::Shard;
use crate::experiments::sweep::{self, SweepSettings};
use crate::experiments::tune::{IdentifySettings, TableSettings};
use crate::scenario::RobustnessSpec;
use anyhow::Result;
use controller::ga::GaSettings;
use std::path::PathBuf;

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

pub(super) fn parse_bounds(s: &str) -> Result<[f64; 2], String> {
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
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitnessKind {
    /// eq 10: 1 / MSE (the paper's).
    Mse,
    /// 1 / (MSE + effort-weight x pedal travel in full strokes per second).
    Effort,
    /// 1 / (mean or p95 MSE over an ensemble of sampled vehicles, common random numbers).
    Robust,
}

/// The GA's objective.
#[derive(clap::Args, Debug, Clone)]
pub struct FitnessArgs {
    /// What the GA minimises.
    #[arg(long, value_enum, default_value = "mse")]
    pub fitness: FitnessKind,
    /// Weight of the pedal travel, (m/s)^2 per full stroke per second [default: 0.5 for
    /// `effort`; 0 for `robust`, where it is added per sampled vehicle].
    #[arg(long)]
    pub effort_weight: Option<f64>,
    /// `robust`: vehicles in the ensemble, drawn from the scenario's [robustness] ranges.
    #[arg(long, default_value_t = 8)]
    pub ensemble: usize,
    /// `robust`: the statistic of the ensemble's MSEs that is minimised.
    #[arg(long, value_enum, default_value = "mean")]
    pub ensemble_statistic: EnsembleStatistic,
}

/// `--effort-weight` of `--fitness effort` when not given.
const DEFAULT_EFFORT_WEIGHT: f64 = 0.5;

impl FitnessArgs {
    /// The objective; `robust` samples from `ranges`.
    pub fn objective(&self, ranges: &RobustnessSpec) -> Objective {
        match self.fitness {
            FitnessKind::Mse => Objective::Mse,
            FitnessKind::Effort => Objective::Effort {
                weight: self.effort_weight.unwrap_or(DEFAULT_EFFORT_WEIGHT),
            },
            FitnessKind::Robust => Objective::Robust {
                ensemble: self.ensemble,
                statistic: self.ensemble_statistic,
                ranges: ranges.clone(),
                effort_weight: self.effort_weight.unwrap_or(0.0),
            },
        }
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
    #[command(flatten)]
    pub fitness: FitnessArgs,
    /// Time constant of a first-order low-pass on the D term, s (Kd s / (1 + Tf s)); the gains
    /// are tuned with it in the loop and the result file records it for `ga-pid`. 0 = the
    /// paper's unfiltered D.
    #[arg(long, default_value_t = 0.0)]
    pub derivative_filter_s: f64,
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
    /// Tune only share I of N (1 <= I <= N; node n goes to share n mod N + 1) and write a part
    /// file for `merge-table`, e.g. `--shard 2/3 --out part-2.json`.
    #[arg(long)]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub ga: GaArgs,
    /// `robust` samples from the default [robustness] ranges (the cells are built in).
    #[command(flatten)]
    pub fitness: FitnessArgs,
    /// Time constant of a first-order low-pass on the D term, s (Kd s / (1 + Tf s)); every
    /// node is tuned with it in the loop and the table file records it (`settings`) for
    /// `ga-pid`. 0 = the paper's unfiltered D.
    #[arg(long, default_value_t = 0.0)]
    pub derivative_filter_s: f64,
}

#[derive(clap::Args, Debug)]
pub struct MergeTableArgs {
    /// The part files of `tune-table --shard I/N`, all N of them, in any order.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// Table file, byte-identical to an unsharded `tune-table` with the same settings.
    #[arg(long)]
    pub out: PathBuf,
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

#[derive(clap::Args)]
pub struct SweepArgs {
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

pub fn tune(args: &TuneArgs) -> Result<()> {
    let settings = args.ga.settings(TUNE_POPULATION, TUNE_GENERATIONS);
    let ranges = crate::scenario::Scenario::load(&args.scenario)?.robustness;
    let objective = args.fitness.objective(&ranges);
    commands::tune(
        &args.scenario,
        &settings,
        &objective,
        args.derivative_filter_s,
        &args.out,
    )
    .map(|_| ())
}

pub fn tune_table(args: &TuneTableArgs) -> Result<()> {
    let settings = TableSettings {
        objective: args.fitness.objective(&Default::default()),
        derivative_filter_s: args.derivative_filter_s,
        ..TableSettings::grid(
            [args.v_points, args.slope_points, args.wind_points],
            args.cell_s,
            args.ga.settings(TABLE_POPULATION, TABLE_GENERATIONS),
        )
    };
    match args.shard {
        Some(shard) => commands::tune_table_part(&settings, shard, &args.out),
        None => commands::tune_table(&settings, &args.out).map(|_| ()),
    }
}

pub fn merge_table(args: &MergeTableArgs) -> Result<()> {
    commands::merge_table(&args.parts, &args.out)
}

pub fn identify(args: &IdentifyArgs) -> Result<()> {
    let settings = IdentifySettings {
        v0_mps: args.v0,
        du_pct: args.du,
        ..IdentifySettings::default()
    };
    commands::identify(&args.scenario, &settings, &args.out)
}

pub fn paper_table(args: &PaperArgs) -> Result<()> {
    commands::paper_table(&args.scenarios, &args.out)
}

pub fn sweep_delay(args: SweepArgs) -> Result<()> {
    let sc = load(&args.scenario, None)?;
    let settings = SweepSettings {
        delays_ms: sweep::parse_delays(&args.delays)?,
        controllers: args.controllers,
        jitter_ms: args.jitter_ms,
        tolerance: args.tolerance,
    };
    commands::sweep_delay(&sc, &settings, &args.out)
}

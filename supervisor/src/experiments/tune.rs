//! GA tuning (section III-B): `tune` finds the PID gains minimising the MSE of a scenario,
//! `tune-table` builds the Sc3 gain table over operating points, `identify` fits the FOPDT model
//! the SIMC baseline is tuned from.
//!
//! Every fitness evaluation is a complete closed-loop run of [`in_process::run`] with the complete
//! vehicle model, scored by [`MetricsAccumulator`]: fitness = 1 / MSE (eq 10), or another
//! [`Objective`] (`fitness.rs`: pedal effort, an ensemble of sampled vehicles). Runs are pure
//! functions of the gains, so the GA's determinism (same seed, same bytes, any thread count)
//! carries over to the result files, which hold no timestamps or wall times.

use super::fitness::{Evaluator, Objective, ObjectiveError};
use crate::report::MetricsAccumulator;
use crate::run::in_process::{self, SimError};
use crate::scenario::{ControllerInstance, Scenario, ScenarioError};
use controller::baseline::{fit_two_point, simc_pi};
use controller::ga::{evolve_with_progress, GaError, GaSettings, GenerationReport};
use controller::{
    validate_derivative_filter, ControllerError, ControllerSpec, Fopdt, GaPidSpec, GainTable,
    PidGains,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    #[error(transparent)]
    Ga(#[from] GaError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    Sim(#[from] SimError),
    #[error("tune-table setting `{field}` = {value}: expected {expected}")]
    Setting {
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("identification failed: {0}")]
    Identify(String),
    #[error(transparent)]
    Objective(#[from] ObjectiveError),
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

/// `sc` with `spec` as its only controller (active from the start, no swaps).
pub fn with_controller(sc: &Scenario, name: &str, spec: ControllerSpec) -> Scenario {
    let mut s = sc.clone();
    s.controllers = vec![ControllerInstance {
        name: name.to_string(),
        spec,
        command: None,
    }];
    s.active = 0;
    s.swaps.clear();
    s
}

/// MSE of a closed-loop run of `sc` (its own controllers).
pub fn run_mse(sc: &Scenario) -> Result<f64, SimError> {
    let mut acc = MetricsAccumulator::new(sc);
    in_process::run(sc, |s| acc.add(s))?;
    Ok(acc.mse())
}

/// `sc` driven by a fixed-gain PID with `genes` = [Kp, Ki, Kd], its D term low-passed by
/// `derivative_filter_s` (0 = the paper's plain PID).
fn with_pid(sc: &Scenario, genes: &[f64; 3], derivative_filter_s: f64) -> Scenario {
    let gains = PidGains {
        kp: genes[0],
        ki: genes[1],
        kd: genes[2],
    };
    let spec = if derivative_filter_s == 0.0 {
        ControllerSpec::Pid(gains)
    } else {
        ControllerSpec::GaPid(GaPidSpec {
            fixed: Some(gains),
            derivative_filter_s,
            ..Default::default()
        })
    };
    with_controller(sc, "ga-candidate", spec)
}

/// MSE of `sc` driven by a fixed-gain PID with `genes` = [Kp, Ki, Kd].
pub fn pid_mse(sc: &Scenario, genes: &[f64; 3]) -> Result<f64, SimError> {
    run_mse(&with_pid(sc, genes, 0.0))
}

/// The GA's fitness of `genes` on `sc` (eq 10 for [`Objective::Mse`]); a failed run scores 0.
pub fn fitness(sc: &Scenario, genes: &[f64; 3], eval: &Evaluator) -> f64 {
    eval.fitness(&with_pid(sc, genes, 0.0))
}

/// One generation in a result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationRow {
    pub generation: usize,
    pub best_mse: f64,
    pub mean_fitness: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

/// What `tune` writes (`scenarios/gains/sc1.json`); `ga-pid` reads kp, ki, kd.
///
/// `mse` is the nominal scenario's MSE with the best gains. With an objective other than `mse`,
/// `cost` = 1 / `fitness` is what the GA minimised, and `history.best_mse` holds that cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneResult {
    pub scenario: String,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub mse: f64,
    pub fitness: f64,
    #[serde(default, skip_serializing_if = "Objective::is_mse")]
    pub objective: Objective,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<f64>,
    /// The D filter the gains were tuned with (and `ga-pid` then runs with); 0 = none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub derivative_filter_s: f64,
    pub evaluations: usize,
    pub settings: GaSettings,
    pub history: Vec<GenerationRow>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn mse_of_fitness(f: f64) -> f64 {
    if f > 0.0 {
        1.0 / f
    } else {
        f64::INFINITY
    }
}

/// Runs the GA on `sc` minimising `objective`, the candidates' D term low-passed by
/// `derivative_filter_s` (0 = none); `progress` sees every generation.
pub fn tune(
    sc: &Scenario,
    settings: &GaSettings,
    objective: &Objective,
    derivative_filter_s: f64,
    progress: impl FnMut(&GenerationReport),
) -> Result<TuneResult, TuneError> {
    objective.validate()?;
    validate_derivative_filter("--derivative-filter-s", derivative_filter_s)?;
    let candidate = |genes: &[f64; 3]| with_pid(sc, genes, derivative_filter_s);
    // Fail early, with the simulation's own error, if the scenario cannot run at all.
    let probe = settings.bounds.map(|[lo, hi]| 0.5 * (lo + hi));
    run_mse(&candidate(&probe))?;
    let eval = objective.evaluator();
    let r = evolve_with_progress(settings, |g| eval.fitness(&candidate(g)), progress)?;
    let [kp, ki, kd] = r.best.genes;
    let (mse, cost) = if objective.is_mse() {
        (mse_of_fitness(r.best.fitness), None)
    } else {
        (
            run_mse(&candidate(&r.best.genes))?,
            Some(mse_of_fitness(r.best.fitness)),
        )
    };
    Ok(TuneResult {
        scenario: sc.name.clone(),
        kp,
        ki,
        kd,
        mse,
        fitness: r.best.fitness,
        objective: objective.clone(),
        cost,
        derivative_filter_s,
        evaluations: r.evaluations,
        settings: settings.clone(),
        history: r
            .history
            .iter()
            .map(|h| GenerationRow {
                generation: h.generation,
                best_mse: mse_of_fitness(h.best.fitness),
                mean_fitness: h.mean_fitness,
                kp: h.best.genes[0],
                ki: h.best.genes[1],
                kd: h.best.genes[2],
            })
            .collect(),
    })
}

/// The Sc3 grid and the short closed-loop scenario run at each of its nodes.
///
/// Cell scenario at operating point (v*, slope, wind), constant slope and wind, default vehicle
/// (Table 4): the car starts at v* with the command at 0, so the controller first has to find the
/// command that holds v* against the slope, drag with that wind and rolling resistance
/// (disturbance rejection); at `cell_s / 5` the reference ramps by `dip_mps` at 1 m/s^2 (down,
/// or up where v* < dip_mps), holds, and at `cell_s / 2` ramps back to v* (tracking around the
/// operating point). Fitness = 1 / MSE over the cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSettings {
    pub v_ref_mps: Vec<f64>,
    pub slope_deg: Vec<f64>,
    pub wind_mps: Vec<f64>,
    pub cell_s: f64,
    pub dip_mps: f64,
    pub ga: GaSettings,
    /// What each node's GA minimises (absent from the file for the paper's `mse`).
    #[serde(default, skip_serializing_if = "Objective::is_mse")]
    pub objective: Objective,
    /// The D filter every node is tuned with (`--derivative-filter-s`), which `ga-pid` then
    /// runs the table with; 0 = the paper's unfiltered D (absent from the file).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub derivative_filter_s: f64,
}

/// `n` points evenly spaced over [lo, hi] (one point: the middle).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![0.5 * (lo + hi)],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// The paper's Sc3 ranges: v_ref in [0, 30] m/s, slope in [-10, 10] deg, wind in [-10, 15] m/s.
pub const V_RANGE: [f64; 2] = [0.0, 30.0];
pub const SLOPE_RANGE: [f64; 2] = [-10.0, 10.0];
pub const WIND_RANGE: [f64; 2] = [-10.0, 15.0];

impl TableSettings {
    pub fn grid(points: [usize; 3], cell_s: f64, ga: GaSettings) -> Self {
        Self {
            v_ref_mps: linspace(V_RANGE[0], V_RANGE[1], points[0]),
            slope_deg: linspace(SLOPE_RANGE[0], SLOPE_RANGE[1], points[1]),
            wind_mps: linspace(WIND_RANGE[0], WIND_RANGE[1], points[2]),
            cell_s,
            dip_mps: 2.0,
            ga,
            objective: Objective::Mse,
            derivative_filter_s: 0.0,
        }
    }

    pub fn cells(&self) -> usize {
        self.v_ref_mps.len() * self.slope_deg.len() * self.wind_mps.len()
    }

    fn validate(&self) -> Result<(), TuneError> {
        if self.cells() == 0 {
            return Err(TuneError::Setting {
                field: "grid",
                value: "0 nodes".into(),
                expected: "at least one point per axis",
            });
        }
        if !(self.cell_s.is_finite() && self.cell_s >= 5.0) {
            return Err(TuneError::Setting {
                field: "cell_s",
                value: self.cell_s.to_string(),
                expected: "a cell duration >= 5 s",
            });
        }
        // The dip is fixed (no flag), the cell length is the user's: a dip that does not fit is
        // a cell too short, and the error says so in the flag's terms.
        if self.dip_mps.is_finite() && self.dip_mps > 0.0 && self.dip_mps > 0.15 * self.cell_s {
            return Err(TuneError::Setting {
                field: "cell_s",
                value: self.cell_s.to_string(),
                expected: "a cell long enough for its speed dip: the dip's 1 m/s^2 ramp takes dip_mps seconds, at most 15 % of the cell (`--cell-s` 13.4 or more for the 2 m/s dip)",
            });
        }
        if !(self.dip_mps.is_finite() && self.dip_mps > 0.0 && self.dip_mps <= 0.15 * self.cell_s) {
            return Err(TuneError::Setting {
                field: "dip_mps",
                value: self.dip_mps.to_string(),
                expected: "a speed change > 0 that a 1 m/s^2 ramp covers in 15 % of the cell",
            });
        }
        self.ga.validate()?;
        self.objective.validate()?;
        validate_derivative_filter("--derivative-filter-s", self.derivative_filter_s)?;
        Ok(())
    }

    /// The TOML text of the cell scenario at (v, slope, wind).
    pub fn cell_toml(&self, v: f64, slope_deg: f64, wind_mps: f64) -> String {
        let t = self.cell_s;
        let d = self.dip_mps;
        let low = if v >= d { v - d } else { v + d };
        let (t1, t3) = (t / 5.0, t / 2.0);
        // Ramps at 1 m/s^2 take d seconds.
        format!(
            "name = \"cell v={v} slope={slope_deg} wind={wind_mps}\"\n\
             duration_s = {t:?}\n\
             [reference]\nkind = \"points\"\n\
             points = [[0.0, {v:?}], [{t1:?}, {v:?}], [{a:?}, {low:?}], [{t3:?}, {low:?}], [{b:?}, {v:?}], [{t:?}, {v:?}]]\n\
             [[wind_mps]]\nkind = \"constant\"\nvalue = {wind_mps:?}\n\
             [[slope_deg]]\nkind = \"constant\"\nvalue = {slope_deg:?}\n\
             [initial]\nv_mps = {v:?}\n\
             [controllers.pid]\nkind = \"pid\"\nkp = 1.0\nki = 0.0\nkd = 0.0\n",
            a = t1 + d,
            b = t3 + d,
        )
    }

    pub fn cell_scenario(
        &self,
        v: f64,
        slope_deg: f64,
        wind_mps: f64,
    ) -> Result<Scenario, TuneError> {
        Ok(Scenario::parse(
            &self.cell_toml(v, slope_deg, wind_mps),
            Path::new("tune-table-cell.toml"),
        )?)
    }
}

/// What `tune-table` writes (`scenarios/gain-table.json`); `ga-pid` reads `table`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableResult {
    pub table: GainTable,
    /// Best MSE of each node's cell scenario, in the table's node order.
    pub mse: Vec<f64>,
    pub settings: TableSettings,
    /// Seed of node n's GA: `settings.ga.seed + n`.
    pub seeds: String,
}

/// The grid's operating points (v, slope, wind) in node order: flat index
/// `(i_v * n_slope + i_slope) * n_wind + i_wind`.
pub fn grid_nodes(s: &TableSettings) -> Vec<(f64, f64, f64)> {
    let mut nodes = Vec::with_capacity(s.cells());
    for v in &s.v_ref_mps {
        for sl in &s.slope_deg {
            for w in &s.wind_mps {
                nodes.push((*v, *sl, *w));
            }
        }
    }
    nodes
}

/// The gains and cell MSE of one tuned node: all a table needs of its GA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub mse: f64,
}

/// Tunes the nodes `which` (flat indices, see [`grid_nodes`]) of the grid, in parallel (each GA's
/// evaluations too: rayon nests). Node n's GA uses seed `ga.seed + n` whatever else is tuned,
/// so a node's result does not depend on which share of the grid a process runs.
pub fn tune_nodes(
    settings: &TableSettings,
    which: &[usize],
    on_cell_done: impl Fn() + Sync,
) -> Result<Vec<NodeGains>, TuneError> {
    settings.validate()?;
    let s = settings;
    let nodes = grid_nodes(s);
    if let Some(&bad) = which.iter().find(|&&n| n >= nodes.len()) {
        return Err(TuneError::Setting {
            field: "node",
            value: bad.to_string(),
            expected: "a node index of the grid",
        });
    }
    which
        .par_iter()
        .map(|&n| {
            let (v, sl, w) = nodes[n];
            let sc = s.cell_scenario(v, sl, w)?;
            let ga = GaSettings {
                seed: s.ga.seed.wrapping_add(n as u64),
                ..s.ga.clone()
            };
            let r = tune(&sc, &ga, &s.objective, s.derivative_filter_s, |_| {});
            on_cell_done();
            r.map(|r| NodeGains {
                kp: r.kp,
                ki: r.ki,
                kd: r.kd,
                mse: r.mse,
            })
        })
        .collect()
}

/// How the nodes' GAs are seeded (the `seeds` note of a table file).
pub const SEEDS: &str =
    "node n (flat index (i_v * n_slope + i_slope) * n_wind + i_wind) uses ga.seed + n";

/// The table file of `settings` from the gains of every node, in node order.
pub fn table_of(settings: &TableSettings, gains: &[NodeGains]) -> TableResult {
    let s = settings;
    TableResult {
        table: GainTable {
            v_ref_mps: s.v_ref_mps.clone(),
            slope_deg: s.slope_deg.clone(),
            wind_mps: s.wind_mps.clone(),
            kp: gains.iter().map(|g| g.kp).collect(),
            ki: gains.iter().map(|g| g.ki).collect(),
            kd: gains.iter().map(|g| g.kd).collect(),
        },
        mse: gains.iter().map(|g| g.mse).collect(),
        settings: settings.clone(),
        seeds: SEEDS.into(),
    }
}

/// Tunes every node of the grid. Results are collected in node order, so the file does not
/// depend on the thread count (or, see `experiments::shard`, on how the grid was split).
pub fn tune_table(
    settings: &TableSettings,
    on_cell_done: impl Fn() + Sync,
) -> Result<TableResult, TuneError> {
    let all: Vec<usize> = (0..settings.cells()).collect();
    let gains = tune_nodes(settings, &all, on_cell_done)?;
    Ok(table_of(settings, &gains))
}

/// Settings of the open-loop step test the baseline is identified from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IdentifySettings {
    /// Operating speed (flat road, no wind).
    pub v0_mps: f64,
    /// Accelerator step, percent.
    pub du_pct: f64,
    /// Open-loop recording after the step.
    pub record_s: f64,
}

impl Default for IdentifySettings {
    fn default() -> Self {
        Self {
            v0_mps: 15.0,
            du_pct: 2.0,
            record_s: 900.0,
        }
    }
}

/// What `identify` writes (`scenarios/gains/fopdt.json`); the baseline reads `fit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentifyResult {
    pub fit: Fopdt,
    pub settings: IdentifySettings,
    /// Accelerator command holding v0 before the step.
    pub u0_pct: f64,
    pub rule: String,
    /// The SIMC PI gains of the fit (tau_c = theta), for the record.
    pub simc: PidGains,
}

/// Identifies a FOPDT model of `sc`'s plant (vehicle and initial SOC; flat road, no wind): a
/// PI brings the car to v0 and holds it for 120 s, the command is frozen at its last value, then
/// stepped by du and the speed recorded open loop.
pub fn identify(sc: &Scenario, s: &IdentifySettings) -> Result<IdentifyResult, TuneError> {
    let mut plant_cfg = sc.plant.clone();
    plant_cfg.initial.v_mps = s.v0_mps;
    let mut vehicle = plant_cfg.build().map_err(SimError::from)?;
    let ts = sc.ts_s;
    let flat = |u_pct: f64| plant::PlantInput {
        u_pct,
        wind_mps: 0.0,
        slope_rad: 0.0,
    };
    let step = |vehicle: &mut plant::Vehicle, u: f64, k: u64| {
        vehicle
            .step(&flat(u), ts)
            .map_err(|source| TuneError::Sim(SimError::Step { step: k, source }))
    };
    let mut pid = controller::Pid::new(
        PidGains {
            kp: 20.0,
            ki: 2.0,
            kd: 0.0,
        },
        ts,
    )
    .map_err(|e| TuneError::Identify(e.to_string()))?;
    let mut u = 0.0;
    let settle = (120.0 / ts) as u64;
    for k in 0..settle {
        u = pid
            .step(&controller::ControllerInput {
                v_ref_mps: s.v0_mps,
                v_mps: vehicle.output().v_mps,
                u_prev_pct: u,
                ..Default::default()
            })
            .u_pct;
        step(&mut vehicle, u, k)?;
    }
    let u0 = u;
    let t_step = 10.0;
    let n = ((t_step + s.record_s) / ts) as u64;
    let mut samples = Vec::with_capacity(n as usize);
    for k in 0..n {
        let t = k as f64 * ts;
        samples.push((t, vehicle.output().v_mps));
        let cmd = if t < t_step { u0 } else { u0 + s.du_pct };
        step(&mut vehicle, controller::clamp_command(cmd), settle + k)?;
    }
    let fit = fit_two_point(&samples, t_step, s.du_pct).ok_or_else(|| {
        TuneError::Identify(format!(
            "the speed did not respond to a {} % step at {} m/s",
            s.du_pct, s.v0_mps
        ))
    })?;
    Ok(IdentifyResult {
        fit,
        settings: *s,
        u0_pct: u0,
        rule: "Smith two-point FOPDT fit (28.3 %, 63.2 %); SIMC PI (Skogestad 2003): Kc = tau / (k (tau_c + theta)), tau_I = min(tau, 4 (tau_c + theta)), tau_c = theta".into(),
        simc: simc_pi(&fit, None),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_scenarios_parse_and_hold_the_operating_point() {
        let s = TableSettings::grid([3, 2, 2], 20.0, GaSettings::default());
        for (v, sl, w) in [(0.0, -10.0, 15.0), (30.0, 10.0, -10.0), (15.0, 0.0, 2.5)] {
            let sc = s.cell_scenario(v, sl, w).unwrap();
            let env = sc.environment.build().unwrap();
            assert_eq!(sc.plant.initial.v_mps, v);
            let at = |t| env.sample(t);
            assert_eq!(at(0.0).v_ref_mps, v);
            assert_eq!(at(19.9).v_ref_mps, v);
            let mid = at(8.0).v_ref_mps;
            assert!((mid - v).abs() == 2.0, "{v}: {mid}");
            assert!((at(5.0).slope_rad.to_degrees() - sl).abs() < 1e-9);
            assert_eq!(at(5.0).wind_mps, w);
        }
        assert_eq!(
            linspace(-10.0, 15.0, 6),
            vec![-10.0, -5.0, 0.0, 5.0, 10.0, 15.0]
        );
    }

    /// The identified time constant is the drag time constant of the linearised body,
    /// tau ~ M / (rho Cd A v0) (rotating inertia and rolling resistance shift it a little, and the
    /// two-point fit of a finite step is not the small-signal value), and the apparent dead time
    /// is at least the accelerator actuator's lag.
    #[test]
    fn identification_matches_the_physics_of_the_body() {
        let sc = TableSettings::grid([1, 1, 1], 20.0, GaSettings::default())
            .cell_scenario(15.0, 0.0, 0.0)
            .unwrap();
        let s = IdentifySettings::default();
        let r = identify(&sc, &s).unwrap();
        let p = &sc.plant.vehicle;
        let tau =
            p.mass_kg / (p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2 * s.v0_mps);
        assert!(
            r.fit.tau_s > 0.6 * tau && r.fit.tau_s < 1.4 * tau,
            "tau {} vs {tau}",
            r.fit.tau_s
        );
        assert!(
            r.fit.theta_s >= 0.5 * p.accelerator_time_constant_s && r.fit.theta_s < 5.0,
            "theta {}",
            r.fit.theta_s
        );
        assert!(r.fit.gain > 0.0 && r.simc.kp > 0.0 && r.simc.ki > 0.0);
    }

    #[test]
    fn a_cell_too_short_for_its_dip_is_named_as_the_cell_length() {
        // `--cell-s 5` passes the 5 s floor, but the fixed 2 m/s dip needs 13.4 s.
        let err = TableSettings::grid([1, 1, 1], 5.0, GaSettings::default())
            .validate()
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`cell_s` = 5") && err.contains("--cell-s"),
            "{err}"
        );
        assert!(TableSettings::grid([1, 1, 1], 13.4, GaSettings::default())
            .validate()
            .is_ok());
    }

    #[test]
    fn a_small_table_is_deterministic_across_thread_counts() {
        let s = TableSettings {
            cell_s: 6.0,
            dip_mps: 0.5,
            ..TableSettings::grid(
                [2, 1, 1],
                6.0,
                GaSettings {
                    population: 4,
                    generations: 2,
                    elite: 1,
                    tournament: 2,
                    ..GaSettings::default()
                },
            )
        };
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| tune_table(&s, || {}).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        a.table.validate("").unwrap();
        assert_eq!(a.mse.len(), 2);
    }

    #[test]
    fn a_table_tuned_with_a_d_filter_records_it_and_ga_pid_runs_with_it() {
        let ga = GaSettings {
            population: 4,
            generations: 2,
            elite: 1,
            tournament: 2,
            ..GaSettings::default()
        };
        let s = TableSettings {
            dip_mps: 0.5,
            derivative_filter_s: 0.2,
            ..TableSettings::grid([1, 1, 1], 6.0, ga)
        };
        let r = tune_table(&s, || {}).unwrap();
        // Every node was tuned with the filter in the loop: its MSE is the filtered PID's.
        let (v, sl, w) = grid_nodes(&s)[0];
        let cell = s.cell_scenario(v, sl, w).unwrap();
        let genes = [r.table.kp[0], r.table.ki[0], r.table.kd[0]];
        assert_eq!(run_mse(&with_pid(&cell, &genes, 0.2)).unwrap(), r.mse[0]);
        assert_ne!(run_mse(&with_pid(&cell, &genes, 0.0)).unwrap(), r.mse[0]);
        // The file records it, and a `ga-pid` reading the file runs with it.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("table.json");
        crate::report::write_json(&path, &r).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(json["settings"]["derivative_filter_s"], 0.2);
        let mut spec = ControllerSpec::GaPid(GaPidSpec {
            table: Some("table.json".into()),
            ..Default::default()
        });
        spec.resolve_paths(dir.path()).unwrap();
        let ControllerSpec::GaPid(g) = spec else {
            unreachable!()
        };
        assert_eq!(g.derivative_filter_s, 0.2);
        // Without the flag the key stays out of the file (the shipped table is unchanged).
        let plain = serde_json::to_value(TableSettings::grid([1, 1, 1], 6.0, s.ga.clone()));
        assert!(plain.unwrap().get("derivative_filter_s").is_none());
        let bad = TableSettings {
            derivative_filter_s: -1.0,
            ..s
        };
        let e = tune_table(&bad, || {}).unwrap_err().to_string();
        assert!(e.contains("`--derivative-filter-s` = -1"), "{e}");
    }
}

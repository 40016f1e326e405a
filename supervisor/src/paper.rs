//! `paper-table`: the experiment of the paper's section IV and its Table 3.
//!
//! Methods: NN-PID for the six (lr, h) settings of Table 3, GA-PID with the Sc1 and Sc2 gains and
//! the Sc3 gain table (the shipped results under `scenarios/`), and the SIMC baseline. Each is
//! run in process, lockstep, on
//! - the varying speed profile without disturbances (`sc1-no-disturbance.toml`): MSE;
//! - the same profile with wind and slope (`sc2-wind-slope.toml`): MSE, the paper's ranking
//!   column;
//! - the speed step (`step.toml`): rise time, settling time, overshoot (stepinfo definitions);
//! - a disturbance-rejection test built here (15 m/s, flat, no wind; slope step 0 -> 5 deg at
//!   t = 10 s, head-wind step 0 -> 10 m/s at t = 40 s, 70 s): peak |e| and IAE, which is how
//!   "faster to reject disturbances" is measured.
//!
//! Runs are independent, evaluated in parallel and collected in order.

use crate::record::{write_json, Metrics, MetricsAccumulator};
use crate::report::{write_svg, Panel, RunSeries, Series};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::{self, SimError};
use crate::tune::with_controller;
use controller::nn_pid::Jacobian;
use controller::{default_nn_pid, BaselineSpec, ControllerSpec, GaPidSpec, NnPidSpec};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum PaperError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{method} on {scenario}: {source}")]
    Run {
        method: String,
        scenario: String,
        source: Box<SimError>,
    },
    #[error("{method}: {source}")]
    Controller {
        method: String,
        source: controller::ControllerError,
    },
    #[error("writing {file}: {message}")]
    Write { file: String, message: String },
}

/// The paper's Table 3 row.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperRow {
    pub mse: f64,
    pub rise_time_s: f64,
    pub settling_time_s: f64,
    pub overshoot_pct: f64,
}

const fn paper(mse: f64, rt: f64, st: f64, os: f64) -> Option<PaperRow> {
    Some(PaperRow {
        mse,
        rise_time_s: rt,
        settling_time_s: st,
        overshoot_pct: os,
    })
}

/// One row of our Table 3.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub method: String,
    pub mse_sc1: f64,
    pub mse_sc2: f64,
    pub rise_time_s: Option<f64>,
    pub settling_time_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    pub step_mse: f64,
    pub reject_peak_error_mps: f64,
    pub reject_iae: f64,
    pub energy_sc2_kwh: f64,
    pub paper: Option<PaperRow>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Table3 {
    pub rows: Vec<Row>,
    pub reject_scenario: &'static str,
}

/// The disturbance-rejection scenario (see the module doc).
pub const REJECT_TOML: &str = r#"name = "reject"
description = "Hold 15 m/s; slope step 0 -> 5 deg at 10 s, head-wind step 0 -> 10 m/s at 40 s"
duration_s = 70.0
[reference]
kind = "step"
at_s = 0.0
from_mps = 15.0
to_mps = 15.0
[[slope_deg]]
kind = "points"
points = [[0.0, 0.0], [10.0, 0.0], [10.01, 5.0], [70.0, 5.0]]
[[wind_mps]]
kind = "points"
points = [[0.0, 0.0], [40.0, 0.0], [40.01, 10.0], [70.0, 10.0]]
[initial]
v_mps = 15.0
[controllers.hold]
kind = "pid"
kp = 20.0
ki = 2.0
kd = 0.0
"#;

/// The (lr, h) settings of the paper's Table 3.
pub const NN_SETTINGS: [(f64, usize); 6] = [
    (0.01, 4),
    (0.1, 4),
    (0.8, 4),
    (0.01, 10),
    (0.8, 15),
    (0.8, 20),
];

/// The methods of Table 3 with the paper's numbers; files are read from `dir`.
pub fn methods(dir: &Path) -> Result<Vec<(String, ControllerSpec, Option<PaperRow>)>, PaperError> {
    let nn_with = |lr: f64, h: usize, jacobian: Jacobian| {
        ControllerSpec::NnPid(NnPidSpec {
            hidden: h,
            learning_rate: lr,
            jacobian,
            ..default_nn_pid()
        })
    };
    let nn = |lr, h| nn_with(lr, h, Jacobian::Sign);
    let mut m = vec![
        (
            "NN-PID (lr=0.01, h=4)".to_string(),
            nn(0.01, 4),
            paper(7.596, 0.348, 0.445, 4.6),
        ),
        (
            "NN-PID (lr=0.1, h=4)".into(),
            nn(0.1, 4),
            paper(7.605, 0.37, 0.445, 4.59),
        ),
        (
            "NN-PID (lr=0.8, h=4)".into(),
            nn(0.8, 4),
            paper(7.604, 0.37, 0.445, 4.59),
        ),
        (
            "NN-PID (lr=0.01, h=10)".into(),
            nn(0.01, 10),
            paper(7.555, 0.348, 0.445, 4.6),
        ),
        (
            "NN-PID (lr=0.8, h=15)".into(),
            nn(0.8, 15),
            paper(7.597, 0.348, 0.445, 4.59),
        ),
        (
            "NN-PID (lr=0.8, h=20)".into(),
            nn(0.8, 20),
            paper(7.557, 0.348, 0.445, 4.6),
        ),
        (
            "GA-PID(Sc1)".into(),
            ControllerSpec::GaPid(GaPidSpec {
                gains: Some("gains/sc1.json".into()),
                ..Default::default()
            }),
            paper(7.563, 0.87, 1.164, 6.68),
        ),
        (
            "GA-PID(Sc2)".into(),
            ControllerSpec::GaPid(GaPidSpec {
                gains: Some("gains/sc2.json".into()),
                ..Default::default()
            }),
            paper(7.502, 0.348, 0.444, 4.79),
        ),
        (
            "GA-PID(Sc3)".into(),
            ControllerSpec::GaPid(GaPidSpec {
                table: Some("gain-table.json".into()),
                ..Default::default()
            }),
            paper(7.534, 0.449, 0.616, 1.52),
        ),
    ];
    // The same six settings with the plant's known Jacobian sign (+1) instead of the paper's
    // sample-to-sample sign estimate.
    for (lr, h) in NN_SETTINGS {
        m.push((
            format!("NN-PID+ (lr={lr}, h={h})"),
            nn_with(lr, h, Jacobian::Positive),
            None,
        ));
    }
    m.extend([(
        "Baseline (SIMC PI)".to_string(),
        ControllerSpec::Baseline(BaselineSpec {
            model: Some("gains/fopdt.json".into()),
            fit: None,
            tau_c_s: None,
        }),
        None,
    )]);
    for (name, spec, _) in &mut m {
        spec.resolve_paths(dir)
            .map_err(|source| PaperError::Controller {
                method: name.clone(),
                source,
            })?;
    }
    Ok(m)
}

/// What one run leaves for the table and the figures.
pub struct RunOut {
    pub metrics: Metrics,
    pub series: RunSeries,
    /// (t, kp, ki, kd).
    pub gains: Vec<(f64, f64, f64, f64)>,
}

pub fn run_one(sc: &Scenario) -> Result<RunOut, SimError> {
    let mut acc = MetricsAccumulator::new(sc);
    let mut series = RunSeries::default();
    let mut gains = Vec::with_capacity(sc.steps as usize);
    sim::run(sc, |s| {
        acc.add(s);
        series.add(s);
        gains.push((s.t_s, s.cmd.kp, s.cmd.ki, s.cmd.kd));
    })?;
    Ok(RunOut {
        metrics: acc.finish(sc),
        series,
        gains,
    })
}

/// Runs everything, writes table3.md, table3.json and the figures into `out`.
pub fn paper_table(dir: &Path, out: &Path) -> Result<Table3, PaperError> {
    let scenarios = [
        Scenario::load(&dir.join("sc1-no-disturbance.toml"))?,
        Scenario::load(&dir.join("sc2-wind-slope.toml"))?,
        Scenario::load(&dir.join("step.toml"))?,
        Scenario::parse(REJECT_TOML, &dir.join("reject (built in)"))?,
    ];
    let methods = methods(dir)?;
    let jobs: Vec<(usize, usize)> = (0..methods.len())
        .flat_map(|m| (0..scenarios.len()).map(move |s| (m, s)))
        .collect();
    let runs: Vec<Result<RunOut, PaperError>> = jobs
        .par_iter()
        .map(|&(m, s)| {
            let (name, spec, _) = &methods[m];
            run_one(&with_controller(&scenarios[s], name, spec.clone())).map_err(|source| {
                PaperError::Run {
                    method: name.clone(),
                    scenario: scenarios[s].name.clone(),
                    source: Box::new(source),
                }
            })
        })
        .collect();
    let runs: Vec<RunOut> = runs.into_iter().collect::<Result<_, _>>()?;
    let at = |m: usize, s: usize| &runs[m * scenarios.len() + s];

    let rows: Vec<Row> = methods
        .iter()
        .enumerate()
        .map(|(m, (name, _, p))| {
            let reject = at(m, 3);
            let peak = reject
                .series
                .error_mps
                .iter()
                .filter(|(t, _)| *t >= 10.0)
                .map(|(_, e)| e.abs())
                .fold(0.0, f64::max);
            Row {
                method: name.clone(),
                mse_sc1: at(m, 0).metrics.mse,
                mse_sc2: at(m, 1).metrics.mse,
                rise_time_s: at(m, 2).metrics.rise_time_s,
                settling_time_s: at(m, 2).metrics.settling_time_s,
                overshoot_pct: at(m, 2).metrics.overshoot_pct,
                step_mse: at(m, 2).metrics.mse,
                reject_peak_error_mps: peak,
                reject_iae: reject.metrics.iae,
                energy_sc2_kwh: at(m, 1).metrics.energy_kwh,
                paper: *p,
            }
        })
        .collect();
    let table = Table3 {
        rows,
        reject_scenario: REJECT_TOML,
    };

    std::fs::create_dir_all(out).map_err(|e| PaperError::Write {
        file: out.display().to_string(),
        message: e.to_string(),
    })?;
    let werr = |file: &Path, e: &dyn std::fmt::Display| PaperError::Write {
        file: file.display().to_string(),
        message: e.to_string(),
    };
    let json = out.join("table3.json");
    write_json(&json, &table).map_err(|e| werr(&json, &e))?;
    let md = out.join("table3.md");
    std::fs::write(&md, table.markdown()).map_err(|e| werr(&md, &e))?;

    let idx = |name: &str| methods.iter().position(|(n, _, _)| n == name).unwrap_or(0);
    let (ga1, ga2, ga3) = (idx("GA-PID(Sc1)"), idx("GA-PID(Sc2)"), idx("GA-PID(Sc3)"));
    let nn = idx("NN-PID (lr=0.01, h=10)");
    let t = "t [s]";
    let figs: Vec<(&str, Vec<Panel>)> = vec![
        (
            "fig08_wind_slope.svg",
            vec![
                Panel::new(
                    "Sc2: wind speed (+ head wind)",
                    t,
                    "wind [m/s]",
                    vec![Series::new("wind", at(ga2, 1).series.wind_mps.clone())],
                ),
                Panel::new(
                    "Sc2: road slope (+ uphill)",
                    t,
                    "slope [deg]",
                    vec![Series::new("slope", at(ga2, 1).series.slope_deg.clone())],
                ),
            ],
        ),
        (
            "fig09_speed_sc1_sc2.svg",
            vec![
                Panel::new(
                    "Sc1: speed tracking, GA-PID(Sc1)",
                    t,
                    "speed [m/s]",
                    vec![
                        Series::new("v_ref", at(ga1, 0).series.v_ref_mps.clone()),
                        Series::new("v GA-PID(Sc1)", at(ga1, 0).series.v_mps.clone()),
                    ],
                ),
                Panel::new(
                    "Sc2: speed tracking, GA-PID(Sc2)",
                    t,
                    "speed [m/s]",
                    vec![
                        Series::new("v_ref", at(ga2, 1).series.v_ref_mps.clone()),
                        Series::new("v GA-PID(Sc2)", at(ga2, 1).series.v_mps.clone()),
                    ],
                ),
            ],
        ),
        (
            "fig10_error_sc1_sc2.svg",
            vec![Panel::new(
                "Error v_ref - v, Sc1 and Sc2",
                t,
                "error [m/s]",
                vec![
                    Series::new("Sc1, GA-PID(Sc1)", at(ga1, 0).series.error_mps.clone()),
                    Series::new("Sc2, GA-PID(Sc2)", at(ga2, 1).series.error_mps.clone()),
                ],
            )],
        ),
        (
            "fig11_pedal_sc1_sc2.svg",
            vec![
                Panel::new(
                    "Sc1: accelerator (+) / brake (-) command, GA-PID(Sc1)",
                    t,
                    "pedal [%]",
                    vec![Series::new("u", at(ga1, 0).series.u_pct.clone())],
                ),
                Panel::new(
                    "Sc2: accelerator (+) / brake (-) command, GA-PID(Sc2)",
                    t,
                    "pedal [%]",
                    vec![Series::new("u", at(ga2, 1).series.u_pct.clone())],
                ),
            ],
        ),
        (
            "fig12_speed_sc3_vs_nn.svg",
            vec![Panel::new(
                "Sc2 profile: GA-PID(Sc3) gain table vs NN-PID (lr=0.01, h=10)",
                t,
                "speed [m/s]",
                vec![
                    Series::new("v_ref", at(ga3, 1).series.v_ref_mps.clone()),
                    Series::new("v GA-PID(Sc3)", at(ga3, 1).series.v_mps.clone()),
                    Series::new("v NN-PID", at(nn, 1).series.v_mps.clone()),
                ],
            )],
        ),
        (
            "fig13_error_sc3_vs_nn.svg",
            vec![Panel::new(
                "Sc2 profile: error v_ref - v",
                t,
                "error [m/s]",
                vec![
                    Series::new("GA-PID(Sc3)", at(ga3, 1).series.error_mps.clone()),
                    Series::new("NN-PID", at(nn, 1).series.error_mps.clone()),
                ],
            )],
        ),
        (
            "fig14_pedal_sc3_vs_nn.svg",
            vec![Panel::new(
                "Sc2 profile: accelerator (+) / brake (-) command",
                t,
                "pedal [%]",
                vec![
                    Series::new("GA-PID(Sc3)", at(ga3, 1).series.u_pct.clone()),
                    Series::new("NN-PID", at(nn, 1).series.u_pct.clone()),
                ],
            )],
        ),
        (
            "gains_sc3_vs_nn.svg",
            ["Kp", "Ki", "Kd"]
                .iter()
                .enumerate()
                .map(|(i, g)| {
                    let pick = |r: &RunOut| -> Vec<(f64, f64)> {
                        r.gains.iter().map(|p| (p.0, [p.1, p.2, p.3][i])).collect()
                    };
                    Panel::new(
                        &format!("Sc2 profile: {g} along the run"),
                        t,
                        g,
                        vec![
                            Series::new("GA-PID(Sc3)", pick(at(ga3, 1))),
                            Series::new("NN-PID", pick(at(nn, 1))),
                        ],
                    )
                })
                .collect(),
        ),
        (
            "step_responses.svg",
            vec![Panel::new(
                "Step 0 -> 10 m/s at t = 1 s",
                t,
                "speed [m/s]",
                {
                    let mut v = vec![Series::new("v_ref", at(ga1, 2).series.v_ref_mps.clone())];
                    for m in [ga1, ga2, ga3, nn, idx("Baseline (SIMC PI)")] {
                        v.push(Series::new(
                            methods[m].0.clone(),
                            at(m, 2).series.v_mps.clone(),
                        ));
                    }
                    v
                },
            )],
        ),
        (
            "reject.svg",
            vec![Panel::new(
                "Disturbance rejection at 15 m/s: slope step at 10 s, head-wind step at 40 s",
                t,
                "error [m/s]",
                {
                    let mut v = vec![];
                    for m in [ga2, ga3, nn, idx("Baseline (SIMC PI)")] {
                        v.push(Series::new(
                            methods[m].0.clone(),
                            at(m, 3).series.error_mps.clone(),
                        ));
                    }
                    v
                },
            )],
        ),
    ];
    for (file, panels) in figs {
        let p = out.join(file);
        write_svg(&p, &panels).map_err(|e| werr(&p, &e))?;
    }
    Ok(table)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

impl Table3 {
    /// Index of the row with the smallest `key` (ties: first).
    fn argmin(&self, key: impl Fn(&Row) -> Option<f64>) -> Option<&Row> {
        self.rows
            .iter()
            .filter(|r| key(r).is_some_and(f64::is_finite))
            .min_by(|a, b| key(a).unwrap().total_cmp(&key(b).unwrap()))
    }

    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "| Method | MSE Sc2 | MSE Sc1 | Rt (s) | St (s) | Os (%) | reject peak \\|e\\| (m/s) | reject IAE (m) | paper MSE | paper Rt | paper St | paper Os |");
        let _ = writeln!(
            s,
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for r in &self.rows {
            let p = r.paper;
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.4} | {} | {} | {} | {:.3} | {:.3} | {} | {} | {} | {} |",
                r.method,
                r.mse_sc2,
                r.mse_sc1,
                opt(r.rise_time_s, 2),
                opt(r.settling_time_s, 2),
                opt(r.overshoot_pct, 2),
                r.reject_peak_error_mps,
                r.reject_iae,
                p.map_or("-".into(), |p| format!("{}", p.mse)),
                p.map_or("-".into(), |p| format!("{}", p.rise_time_s)),
                p.map_or("-".into(), |p| format!("{}", p.settling_time_s)),
                p.map_or("-".into(), |p| format!("{}", p.overshoot_pct)),
            );
        }
        let name = |r: Option<&Row>| r.map_or("-".to_string(), |r| r.method.clone());
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "- lowest MSE on the Sc2 profile: {} (paper: GA-PID(Sc2))",
            name(self.argmin(|r| Some(r.mse_sc2)))
        );
        let best_os = self
            .argmin(|r| r.overshoot_pct)
            .and_then(|r| r.overshoot_pct);
        let tied: Vec<&str> = self
            .rows
            .iter()
            .filter(|r| matches!((r.overshoot_pct, best_os), (Some(o), Some(b)) if o <= b + 0.005))
            .map(|r| r.method.as_str())
            .collect();
        let _ = writeln!(
            s,
            "- lowest step overshoot ({} %): {} (paper: GA-PID(Sc3))",
            opt(best_os, 2),
            tied.join(", ")
        );
        let _ = writeln!(
            s,
            "- shortest step settling time: {} (paper: GA-PID(Sc2))",
            name(self.argmin(|r| r.settling_time_s))
        );
        let _ = writeln!(
            s,
            "- smallest disturbance-rejection IAE: {} (paper: NN-PID rejects disturbances faster)",
            name(self.argmin(|r| Some(r.reject_iae)))
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "MSE in (m/s)^2 over the whole 180 s profile; step: 0 -> 10 m/s at t = 1 s from rest (scenarios/step.toml), Rt 10-90 %, St 2 % band, Os relative to the step; reject: hold 15 m/s, slope step 0 -> 5 deg at 10 s, head wind 0 -> 10 m/s at 40 s, peak |e| after 10 s and IAE over the 70 s.");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenarios() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
    }

    #[test]
    fn shipped_results_load_and_every_method_tracks_the_step() {
        let dir = scenarios();
        let m = methods(&dir).unwrap();
        assert_eq!(m.len(), 6 + 3 + 6 + 1);
        let sc = Scenario::load(&dir.join("step.toml")).unwrap();
        for (name, spec, _) in &m {
            let out = run_one(&with_controller(&sc, name, spec.clone())).unwrap();
            // 0 -> 10 m/s: every method gets the car past 8 m/s within 29 s without a runaway.
            let v_end = out.series.v_mps.last().unwrap().1;
            let v_max = out.series.v_mps.iter().map(|p| p.1).fold(0.0, f64::max);
            assert!(
                v_end > 8.0 && v_max < 11.0,
                "{name}: end {v_end}, max {v_max}"
            );
        }
    }

    #[test]
    fn shipped_scenarios_of_the_controllers_load() {
        for f in [
            "sc1-no-disturbance.toml",
            "sc2-wind-slope.toml",
            "step.toml",
            "wltc3b.toml",
            "sc3-gain-table.toml",
            "nn-pid.toml",
        ] {
            let sc = Scenario::load(&scenarios().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            // The spec an ECU receives is self-contained: no path left to read.
            let json = serde_json::to_string(&sc.controllers[sc.active].spec).unwrap();
            let back: ControllerSpec = serde_json::from_str(&json).unwrap();
            controller::Controller::new(&back, sc.ts_s).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
        assert!(Scenario::parse(REJECT_TOML, Path::new("reject.toml")).is_ok());
    }
}

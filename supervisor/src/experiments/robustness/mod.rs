//! `robustness`: a Monte-Carlo study of controllers over the plant's uncertainty.
//!
//! N vehicles and conditions are drawn from the scenario's `[robustness]` ranges
//! ([`sample_variations`], one ChaCha8 generator from the table's seed, drawn sequentially), and
//! every controller drives every one of them (common random numbers: sample i is the same car,
//! the same sensor noise sequence and the same delay for every controller, so differences between
//! controllers are not sampling noise). Each (controller, sample) pair is one in-process run
//! ([`in_process::run_study`], the plant without its energy ledger); runs are independent and evaluated in parallel with rayon
//! and collected in order, so the report is byte-identical on any thread count.
//!
//! - `activity`: pedal reversals and travel, and the documented oscillation detector;
//! - `report`: percentiles, `robustness.md`, `.json`;
//! - `figure`: `robustness.svg`, a box plot per controller.

pub mod activity;
pub mod figure;
pub mod report;

use crate::report::MetricsAccumulator;
use crate::run::in_process::{self, SimError};
use crate::run::sensor::SpeedSensorSpec;
use crate::scenario::{RobustnessSpec, Scenario, ScenarioError};
use activity::{Activity, ActivitySummary, OscillationCriteria};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use report::{RobustnessReport, SampleResult};
use serde::{Deserialize, Serialize};

/// One sampled vehicle and its conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Variation {
    pub payload_kg: f64,
    pub rolling_resistance_scale: f64,
    pub drag_coefficient_scale: f64,
    pub tyre_peak_friction: f64,
    pub accelerator_time_constant_scale: f64,
    pub brake_time_constant_scale: f64,
    pub speed_noise_mps: f64,
    pub speed_quantum_mps: f64,
    pub actuation_delay_ms: f64,
    pub sensor_seed: u64,
}

/// `n` variations from `spec`'s ranges and seed; the first `k` are the same for any `n >= k`.
pub fn sample_variations(spec: &RobustnessSpec, n: usize) -> Vec<Variation> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let draw = |[lo, hi]: [f64; 2], rng: &mut ChaCha8Rng| lo + (hi - lo) * rng.random::<f64>();
    (0..n)
        .map(|_| Variation {
            payload_kg: draw(spec.payload_kg, &mut rng),
            rolling_resistance_scale: draw(spec.rolling_resistance_scale, &mut rng),
            drag_coefficient_scale: draw(spec.drag_coefficient_scale, &mut rng),
            tyre_peak_friction: draw(spec.tyre_peak_friction, &mut rng),
            accelerator_time_constant_scale: draw(spec.pedal_time_constant_scale, &mut rng),
            brake_time_constant_scale: draw(spec.pedal_time_constant_scale, &mut rng),
            speed_noise_mps: draw(spec.speed_noise_mps, &mut rng),
            speed_quantum_mps: draw(spec.speed_quantum_mps, &mut rng),
            actuation_delay_ms: draw(spec.actuation_delay_ms, &mut rng),
            sensor_seed: rng.next_u64(),
        })
        .collect()
}

impl Variation {
    /// `sc` with this vehicle and delay, and the speed sensor to run it with.
    pub fn apply(&self, sc: &Scenario) -> (Scenario, SpeedSensorSpec) {
        let mut s = sc.clone();
        let p = &mut s.plant.vehicle;
        p.mass_kg += self.payload_kg;
        p.rolling_resistance *= self.rolling_resistance_scale;
        p.drag_coefficient *= self.drag_coefficient_scale;
        p.tyre_d = self.tyre_peak_friction;
        p.accelerator_time_constant_s *= self.accelerator_time_constant_scale;
        p.brake_time_constant_s *= self.brake_time_constant_scale;
        s.links.controller_to_plant.delay_ms += self.actuation_delay_ms;
        let sensor = SpeedSensorSpec {
            noise_mps: self.speed_noise_mps,
            quantum_mps: self.speed_quantum_mps,
            seed: self.sensor_seed,
        };
        (s, sensor)
    }
}

/// Tracking and activity of one closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOutcome {
    pub mse: f64,
    pub wh_per_km: Option<f64>,
    pub activity: ActivitySummary,
}

/// Runs `sc` (its active controller) through `sensor` and measures it. The plant keeps no
/// energy ledger (the outcome needs only `battery_energy_j` of it).
pub fn measure(
    sc: &Scenario,
    sensor: SpeedSensorSpec,
    criteria: OscillationCriteria,
) -> Result<RunOutcome, SimError> {
    let mut acc = MetricsAccumulator::new(sc);
    let mut activity = Activity::new(criteria, sc.ts_s);
    let how = in_process::StudyRun {
        sensor,
        energy_ledger: false,
    };
    in_process::run_study(sc, how, |s| {
        acc.add(s);
        activity.add(s);
    })?;
    let m = acc.finish(sc);
    Ok(RunOutcome {
        mse: m.mse,
        wh_per_km: m.wh_per_km,
        activity: activity.finish(),
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RobustnessError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("`--samples` = {0}: expected at least 1")]
    Samples(usize),
    #[error("{0}")]
    Range(#[from] crate::scenario::RangeError),
}

/// What to study.
#[derive(Debug, Clone)]
pub struct StudySettings {
    pub samples: usize,
    /// Scenario instance names or presets (`ga-pid-sc2`, `nn-pid`, ...).
    pub controllers: Vec<String>,
    pub ranges: RobustnessSpec,
    pub criteria: OscillationCriteria,
    /// A run fails when it errors, its MSE is not finite, or |v - v_ref| exceeds this.
    pub fail_error_mps: f64,
}

/// The controllers every study compares by default: all shipped presets.
pub const SHIPPED: &[&str] = &[
    "ga-pid-sc1",
    "ga-pid-sc2",
    "ga-pid-sc3",
    "ga-pid-smooth",
    "ga-pid-robust",
    "nn-pid",
    "nn-pid-plus",
    "baseline",
];

/// Runs the study; `on_run_done` is called after every run (progress).
pub fn study(
    base: &Scenario,
    settings: &StudySettings,
    on_run_done: impl Fn() + Sync,
) -> Result<RobustnessReport, RobustnessError> {
    if settings.samples == 0 {
        return Err(RobustnessError::Samples(0));
    }
    settings.ranges.validate()?;
    let variations = sample_variations(&settings.ranges, settings.samples);
    let mut scenarios = Vec::with_capacity(settings.controllers.len());
    for name in &settings.controllers {
        let mut sc = base.clone();
        sc.select_controller(name)?;
        sc.swaps.clear();
        scenarios.push(sc);
    }
    let jobs: Vec<(usize, usize)> = (0..scenarios.len())
        .flat_map(|c| (0..variations.len()).map(move |i| (c, i)))
        .collect();
    let results: Vec<SampleResult> = jobs
        .par_iter()
        .map(|&(c, i)| {
            let (sc, sensor) = variations[i].apply(&scenarios[c]);
            let r = SampleResult::of(i, measure(&sc, sensor, settings.criteria), settings);
            on_run_done();
            r
        })
        .collect();
    let per_controller = results
        .chunks(variations.len())
        .map(<[SampleResult]>::to_vec)
        .collect();
    Ok(RobustnessReport::new(
        base,
        settings,
        variations,
        per_controller,
    ))
}

/// Writes robustness.md, robustness.json and robustness.svg into `dir`.
pub fn write(report: &RobustnessReport, dir: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context as _;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let md = dir.join("robustness.md");
    std::fs::write(&md, report.markdown()).with_context(|| format!("writing {}", md.display()))?;
    let json = dir.join("robustness.json");
    crate::report::write_json(&json, report)
        .with_context(|| format!("writing {}", json.display()))?;
    figure::write(&dir.join("robustness.svg"), report)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variations_stay_in_their_ranges_and_are_seeded() {
        let spec = RobustnessSpec::default();
        let v = sample_variations(&spec, 500);
        assert_eq!(v, sample_variations(&spec, 500));
        assert_eq!(v[..10], sample_variations(&spec, 10)[..]);
        let other = sample_variations(
            &RobustnessSpec {
                seed: 2,
                ..spec.clone()
            },
            10,
        );
        assert_ne!(v[..10], other[..]);
        let within = |x: f64, [lo, hi]: [f64; 2]| (lo..=hi).contains(&x);
        for s in &v {
            assert!(within(s.payload_kg, spec.payload_kg));
            assert!(within(s.tyre_peak_friction, spec.tyre_peak_friction));
            assert!(within(
                s.brake_time_constant_scale,
                spec.pedal_time_constant_scale
            ));
            assert!(within(s.speed_quantum_mps, spec.speed_quantum_mps));
            assert!(within(s.actuation_delay_ms, spec.actuation_delay_ms));
        }
        // Uniform: the sample covers the range.
        let max_payload = v.iter().map(|s| s.payload_kg).fold(0.0, f64::max);
        let min_friction = v.iter().map(|s| s.tyre_peak_friction).fold(1.0, f64::min);
        assert!(max_payload > 390.0 && min_friction < 0.51);
        let seeds: std::collections::BTreeSet<u64> = v.iter().map(|s| s.sensor_seed).collect();
        assert_eq!(seeds.len(), v.len());
    }

    #[test]
    fn a_variation_changes_exactly_its_parameters() {
        let sc = Scenario::parse(
            "duration_s = 1.0\n[reference]\nkind = \"step\"\nto_mps = 1.0\n[controllers.a]\nkind = \"pid\"\nkp = 1.0\nki = 0.0\nkd = 0.0\n",
            std::path::Path::new("t.toml"),
        )
        .unwrap();
        let v = Variation {
            payload_kg: 100.0,
            rolling_resistance_scale: 1.1,
            drag_coefficient_scale: 0.9,
            tyre_peak_friction: 0.6,
            accelerator_time_constant_scale: 1.2,
            brake_time_constant_scale: 0.8,
            speed_noise_mps: 0.05,
            speed_quantum_mps: 0.01,
            actuation_delay_ms: 20.0,
            sensor_seed: 9,
        };
        let (s, sensor) = v.apply(&sc);
        let (a, b) = (&sc.plant.vehicle, &s.plant.vehicle);
        assert_eq!(b.mass_kg, a.mass_kg + 100.0);
        assert_eq!(b.rolling_resistance, a.rolling_resistance * 1.1);
        assert_eq!(b.drag_coefficient, a.drag_coefficient * 0.9);
        assert_eq!(b.tyre_d, 0.6);
        assert_eq!(
            b.accelerator_time_constant_s,
            a.accelerator_time_constant_s * 1.2
        );
        assert_eq!(b.brake_time_constant_s, a.brake_time_constant_s * 0.8);
        assert_eq!(s.links.controller_to_plant.delay_ms, 20.0);
        assert_eq!(
            (sensor.noise_mps, sensor.quantum_mps, sensor.seed),
            (0.05, 0.01, 9)
        );
        let untouched = plant::VehicleParams {
            mass_kg: a.mass_kg,
            rolling_resistance: a.rolling_resistance,
            drag_coefficient: a.drag_coefficient,
            tyre_d: a.tyre_d,
            accelerator_time_constant_s: a.accelerator_time_constant_s,
            brake_time_constant_s: a.brake_time_constant_s,
            ..b.clone()
        };
        assert_eq!(&untouched, a);
    }

    const STEP: &str = "active = \"fast\"\nduration_s = 40.0\n[reference]\nkind = \"points\"\npoints = [[0.0, 0.0], [2.0, 0.0], [8.0, 10.0], [40.0, 10.0]]\n[controllers.fast]\nkind = \"pid\"\nkp = 200.0\nki = 100.0\nkd = 10.0\n[controllers.slow]\nkind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n";

    fn settings(samples: usize, ranges: RobustnessSpec) -> StudySettings {
        StudySettings {
            samples,
            controllers: vec!["fast".into(), "slow".into(), "baseline".into()],
            ranges,
            criteria: OscillationCriteria::default(),
            fail_error_mps: 10.0,
        }
    }

    #[test]
    fn the_study_is_byte_identical_on_one_and_two_threads() {
        let sc = Scenario::parse(STEP, std::path::Path::new("t.toml")).unwrap();
        let s = settings(4, RobustnessSpec::default());
        let json = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let r = pool.install(|| study(&sc, &s, || {}).unwrap());
            serde_json::to_string(&r).unwrap()
        };
        let one = json(1);
        assert_eq!(one, json(2));
        let r: serde_json::Value = serde_json::from_str(&one).unwrap();
        assert_eq!(r["runs"].as_array().unwrap().len(), 3);
        assert_eq!(r["runs"][0].as_array().unwrap().len(), 4);
    }

    #[test]
    fn a_study_without_uncertainty_reproduces_the_nominal_run() {
        let sc = Scenario::parse(STEP, std::path::Path::new("t.toml")).unwrap();
        let fixed = RobustnessSpec {
            seed: 1,
            payload_kg: [0.0, 0.0],
            rolling_resistance_scale: [1.0, 1.0],
            drag_coefficient_scale: [1.0, 1.0],
            tyre_peak_friction: [1.0, 1.0],
            pedal_time_constant_scale: [1.0, 1.0],
            speed_noise_mps: [0.0, 0.0],
            speed_quantum_mps: [0.0, 0.0],
            actuation_delay_ms: [0.0, 0.0],
        };
        let r = study(&sc, &settings(2, fixed), || {}).unwrap();
        for (c, name) in ["fast", "slow"].iter().enumerate() {
            let mut nominal = sc.clone();
            nominal.select_controller(name).unwrap();
            let mut acc = MetricsAccumulator::new(&nominal);
            in_process::run(&nominal, |s| acc.add(s)).unwrap();
            assert_eq!(r.runs[c][0].mse, acc.mse(), "{name}");
            assert_eq!(r.runs[c][1].mse, acc.mse(), "{name}");
            assert_eq!(r.summary[c].failed_share, 0.0);
        }
        // The same car with the sensor noise: a different, worse loop for the fast PID.
        let noisy = RobustnessSpec {
            speed_noise_mps: [0.1, 0.1],
            ..r.ranges.clone()
        };
        let n = study(&sc, &settings(1, noisy), || {}).unwrap();
        assert!(n.runs[0][0].mse > r.runs[0][0].mse);
        let reversals = |r: &RobustnessReport, c: usize| r.summary[c].pedal_reversals_per_min_p50;
        assert!(
            reversals(&n, 0) > reversals(&r, 0),
            "noise makes the fast PID chatter"
        );
    }

    #[test]
    fn bad_settings_are_errors_not_panics() {
        let sc = Scenario::parse(STEP, std::path::Path::new("t.toml")).unwrap();
        let err = study(&sc, &settings(0, RobustnessSpec::default()), || {}).unwrap_err();
        assert_eq!(err.to_string(), "`--samples` = 0: expected at least 1");
        let mut s = settings(1, RobustnessSpec::default());
        s.controllers = vec!["nope".into()];
        let err = study(&sc, &s, || {}).unwrap_err().to_string();
        assert!(err.contains("`--controller` = \"nope\""), "{err}");
    }
}

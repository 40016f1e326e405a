//! The closed loop in one process: the same cores the ECUs run, in the same order, so a
//! lockstep multi-process run must produce the same samples bit for bit.
//!
//! Step k, t_k = k * Ts: the plant reports y(k); the environment gives r(k), d(k); every
//! controller (active and standby) computes its command from y(k), r(k), d(k); the active one's
//! u(k) is applied with d(k) over [t_k, t_k+1) (zero-order hold).
//!
//! The base command of a velocity-form controller (`ControllerInput::u_prev_pct`) is its own
//! previous output if it was the active controller at k-1, and otherwise the command in effect
//! at the plant at t_k (what the plant reports as applied). So a standby controller tracks the
//! loop and takes over without a bump, and an active one keeps its increments even when the
//! actuation link delays them.
//!
//! Faulty links ([`bus::link`]) sit between controller and plant in both directions: commands
//! take effect at the plant substep on which they arrive; the controller sees the newest
//! measurement that has arrived at its sample instant.
//!
//! [`run_study`] puts a speed-sensor model (`run::sensor`) on the measurement the controllers
//! see, after the link (the recorded sample keeps the plant's true output), and may run the
//! plant without its energy ledger ([`StudyRun`]).

use super::sensor::{SpeedSensor, SpeedSensorSpec};
use crate::sample::Sample;
use crate::scenario::Scenario;
use bus::link::{drive_sample, DelayLine};
use controller::{Controller, ControllerInput, ControllerOutput};
use plant::PlantInput;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("building the plant: {0}")]
    Plant(#[from] plant::PlantError),
    #[error("building the environment: {0}")]
    Environment(#[from] disturbance::DisturbanceError),
    #[error("building controller `{name}`: {source}")]
    Controller {
        name: String,
        source: controller::ControllerError,
    },
    #[error("plant rejected the command at step {step}: {source}")]
    Step {
        step: u64,
        source: plant::PlantError,
    },
}

/// Builds every controller instance of the scenario.
pub fn build_controllers(sc: &Scenario) -> Result<Vec<Controller>, SimError> {
    sc.controllers
        .iter()
        .map(|c| {
            Controller::new(&c.spec, sc.ts_s).map_err(|source| SimError::Controller {
                name: c.name.clone(),
                source,
            })
        })
        .collect()
}

/// The base command of controller `c` at `step` (see the module doc).
pub fn base_command(sc: &Scenario, c: usize, step: u64, own_last: f64, applied: f64) -> f64 {
    if step > 0 && sc.active_at(step - 1) == c {
        own_last
    } else {
        applied
    }
}

/// Runs the scenario in process, calling `sink` with every sample in order.
pub fn run(sc: &Scenario, mut sink: impl FnMut(&Sample)) -> Result<(), SimError> {
    run_while(sc, |s| {
        sink(s);
        true
    })
    .map(|_| ())
}

/// [`run`], stopping after the sample for which `sink` returns false. Returns whether the run
/// went to its end.
pub fn run_while(sc: &Scenario, sink: impl FnMut(&Sample) -> bool) -> Result<bool, SimError> {
    run_study_while(sc, StudyRun::PLAIN, sink)
}

/// How a study's run differs from the plain loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyRun {
    /// What the controllers measure the speed with.
    pub sensor: SpeedSensorSpec,
    /// Whether the plant keeps its energy ledger (`Sample::y.energy`). A study that reads only
    /// the tracking and `battery_energy_j` turns it off: the samples are otherwise the same bit
    /// for bit, and the run is cheaper (`plant::Vehicle::keep_energy_ledger`).
    pub energy_ledger: bool,
}

impl StudyRun {
    /// The plain loop: an ideal sensor, the ledger kept.
    pub const PLAIN: Self = Self {
        sensor: SpeedSensorSpec::IDEAL,
        energy_ledger: true,
    };
}

/// [`run`] as `how` says (sensor, ledger).
pub fn run_study(
    sc: &Scenario,
    how: StudyRun,
    mut sink: impl FnMut(&Sample),
) -> Result<(), SimError> {
    run_study_while(sc, how, |s| {
        sink(s);
        true
    })
    .map(|_| ())
}

/// [`run_while`] as `how` says (sensor, ledger).
fn run_study_while(
    sc: &Scenario,
    how: StudyRun,
    mut sink: impl FnMut(&Sample) -> bool,
) -> Result<bool, SimError> {
    let mut sensor = SpeedSensor::new(how.sensor);
    let env = sc.environment.build()?;
    let mut vehicle = sc.plant.build()?;
    vehicle.keep_energy_ledger(how.energy_ledger);
    let mut controllers = build_controllers(sc)?;
    let mut outputs = vec![ControllerOutput::default(); controllers.len()];
    let (ts_ns, substep_ns, substeps) = sc.time_base_ns();
    let mut to_plant = DelayLine::new(&sc.links.controller_to_plant, 0.0_f64);
    let mut to_controller = DelayLine::new(&sc.links.plant_to_controller, vehicle.output());
    // Command in effect at the plant at the start of the current sample.
    let mut applied_pct = 0.0;
    for step in 0..sc.steps {
        let t_ns = step * ts_ns;
        let t_s = step as f64 * sc.ts_s;
        let d = env.sample(t_s);
        let y = vehicle.output();
        to_controller.send(step, t_ns, y);
        let (_, y_seen) = to_controller.poll(t_ns);
        let v_seen_mps = sensor.measure(y_seen.v_mps);
        for (c, (ctrl, out)) in controllers.iter_mut().zip(outputs.iter_mut()).enumerate() {
            let input = ControllerInput {
                step,
                t_s,
                v_ref_mps: d.v_ref_mps,
                v_mps: v_seen_mps,
                wind_mps: d.wind_mps,
                slope_rad: d.slope_rad,
                u_prev_pct: base_command(sc, c, step, out.u_pct, applied_pct),
            };
            *out = ctrl.step(&input);
        }
        let active = sc.active_at(step);
        let cmd = outputs[active];
        let go_on = sink(&Sample {
            step,
            t_s,
            env: d,
            y,
            cmd,
            controller: active,
            stamps: Default::default(),
        });
        if !go_on {
            return Ok(false);
        }
        to_plant.send(step, t_ns, cmd.u_pct);
        drive_sample(&mut to_plant, t_ns, substeps, substep_ns, |u_pct, n| {
            applied_pct = u_pct;
            let input = PlantInput {
                u_pct,
                wind_mps: d.wind_mps,
                slope_rad: d.slope_rad,
            };
            vehicle
                .step(&input, n as f64 * sc.plant.substep_s)
                .map(|_| ())
        })
        .map_err(|source| SimError::Step { step, source })?;
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::Recorder;
    use std::path::Path;

    const TWO_CONTROLLERS: &str = r#"
duration_s = 40.0
active = "a"
[reference]
kind = "points"
points = [[0.0, 0.0], [5.0, 0.0], [15.0, 12.0], [25.0, 12.0], [32.0, 6.0], [40.0, 6.0]]
[controllers.a]
kind = "pid"
kp = 20.0
ki = 2.0
kd = 0.0
[controllers.b]
kind = "pid"
kp = 8.0
ki = 4.0
kd = 0.5
"#;

    fn max_step_change(samples: &[Sample]) -> f64 {
        samples
            .windows(2)
            .map(|w| (w[1].cmd.u_pct - w[0].cmd.u_pct).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn scheduled_swap_is_bumpless_and_logged() {
        let swapped_text = format!("{TWO_CONTROLLERS}\n[[events]]\nat_s = 20.0\nswap_to = \"b\"\n");
        let plain = Scenario::parse(TWO_CONTROLLERS, Path::new("t.toml")).unwrap();
        let swapped = Scenario::parse(&swapped_text, Path::new("t.toml")).unwrap();
        let mut without = Vec::new();
        run(&plain, |s| without.push(*s)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut rec = Recorder::create(dir.path(), &swapped).unwrap();
        let mut with = Vec::new();
        run(&swapped, |s| {
            with.push(*s);
            rec.add(s).unwrap();
        })
        .unwrap();
        rec.finish(&swapped).unwrap();

        let k = 2000;
        assert_eq!(with[k - 1].controller, 0);
        assert_eq!(with[k].controller, 1);
        let bump = (with[k].cmd.u_pct - with[k - 1].cmd.u_pct).abs();
        assert!(
            bump <= max_step_change(&without),
            "bump {bump} > largest change without swap {}",
            max_step_change(&without)
        );
        let events = std::fs::read_to_string(dir.path().join("events.jsonl")).unwrap();
        let line = events.lines().next().expect("one swap event");
        let e: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(e["event"], "swap");
        assert_eq!(e["step"], 2000);
        assert_eq!(e["from"], "a");
        assert_eq!(e["to"], "b");
        assert!((e["bump_pct"].as_f64().unwrap() - bump).abs() < 1e-12);
    }

    #[test]
    fn a_controller_without_the_tracking_rule_would_bump() {
        // The same swap where the standby integrates its own output instead of the applied
        // command: it has drifted, so the bump is large. This is what base_command prevents.
        let sc = Scenario::parse(TWO_CONTROLLERS, Path::new("t.toml")).unwrap();
        let mut applied = Vec::new();
        run(&sc, |s| applied.push(s.cmd.u_pct)).unwrap();
        let mut drifting = controller::Controller::new(&sc.controllers[1].spec, sc.ts_s).unwrap();
        let env = sc.environment.build().unwrap();
        let mut own = 0.0;
        let mut vehicle_speed = Vec::new();
        run(&sc, |s| vehicle_speed.push(s.y.v_mps)).unwrap();
        for k in 0..2000u64 {
            let d = env.sample(k as f64 * sc.ts_s);
            own = drifting
                .step(&ControllerInput {
                    step: k,
                    t_s: k as f64 * sc.ts_s,
                    v_ref_mps: d.v_ref_mps,
                    v_mps: vehicle_speed[k as usize],
                    u_prev_pct: own,
                    ..Default::default()
                })
                .u_pct;
        }
        assert!(
            (own - applied[1999]).abs() > 1.0,
            "standby drifted by {}",
            (own - applied[1999]).abs()
        );
    }
}

//! The energy ledger and the brake blending. Expectations come from closed forms (drag and
//! rolling power, potential energy, kinetic energy) and from the blending's definition.

use plant::{BrakeBlending, InitialState, PlantInput, Vehicle, VehicleParams};
use rand::{Rng, SeedableRng};

const H: f64 = 0.001;

fn car(params: VehicleParams, v0: f64) -> Vehicle {
    Vehicle::new(
        params,
        InitialState {
            v_mps: v0,
            soc: 0.8,
        },
        H,
    )
    .unwrap()
}

fn input(u_pct: f64, wind_mps: f64, slope_rad: f64) -> PlantInput {
    PlantInput {
        u_pct,
        wind_mps,
        slope_rad,
    }
}

fn kinetic_energy_j(p: &VehicleParams, c: &Vehicle) -> f64 {
    let [wf, wr] = c.wheel_speeds_radps();
    let jf = 2.0 * p.wheel_inertia_kgm2 + p.gear_ratio * p.gear_ratio * p.motor_inertia_kgm2;
    let jr = 2.0 * p.wheel_inertia_kgm2;
    let v = c.output().v_mps;
    0.5 * (p.mass_kg * v * v + jf * wf * wf + jr * wr * wr)
}

#[test]
fn the_balance_closes_over_mixed_driving_with_wind_and_slopes() {
    let p = VehicleParams::default();
    let mut c = car(p.clone(), 5.0);
    let ke0 = kinetic_energy_j(&p, &c);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    // 2 s segments: accelerate, coast, brake gently or hard, on slopes and in wind.
    for _ in 0..300 {
        let u = match rng.random_range(0..4) {
            0 => rng.random_range(20.0..100.0),
            1 => 0.0,
            2 => rng.random_range(-15.0..0.0),
            _ => rng.random_range(-100.0..-15.0),
        };
        let slope = rng.random_range(-0.06..0.06);
        let wind = rng.random_range(-10.0..10.0);
        c.step(&input(u, wind, slope), 2.0).unwrap();
    }
    let y = c.output();
    let e = y.energy;
    assert_eq!(e.battery_terminal_j, y.battery_energy_j);
    let ke = kinetic_energy_j(&p, &c) - ke0;
    assert!(
        (e.kinetic_j - ke).abs() < 1e-6 * ke0.max(1.0),
        "{} vs {ke}",
        e.kinetic_j
    );
    // Gross energy through the battery: the scale of the balance.
    let gross = e.motor_drawn_j + e.auxiliary_j;
    assert!(
        (e.battery_chemical_j - e.battery_terminal_j - e.battery_loss_j).abs() < 1e-9 * gross,
        "chemical = terminal + internal loss"
    );
    assert!(e.regen_recovered_j > 0.05 * gross && e.friction_brake_j > 0.0);
    let residual = e.residual_j();
    assert!(
        residual.abs() < 1e-3 * gross,
        "residual {residual:.1} J of {gross:.0} J ({:.4} %)",
        100.0 * residual / gross
    );
}

#[test]
fn cruise_flows_match_drag_rolling_and_grade_power() {
    let p = VehicleParams::default();
    let slope: f64 = 0.02;
    let mut c = car(p.clone(), 20.0);
    // Hold about 20 m/s uphill with a fixed pedal found by a short search, then measure 60 s.
    let mut u = 30.0;
    for _ in 0..40 {
        let v0 = c.output().v_mps;
        c.step(&input(u, 0.0, slope), 1.0).unwrap();
        u += 20.0 * (20.0 - c.output().v_mps) + 40.0 * (v0 - c.output().v_mps);
        u = u.clamp(0.0, 100.0);
    }
    let (e0, x0) = (c.output().energy, c.output().x_m);
    let mut v_cube = 0.0;
    for _ in 0..600 {
        c.step(&input(u, 0.0, slope), 0.1).unwrap();
        v_cube += c.output().v_mps.powi(3) * 0.1;
    }
    let e = c.output().energy.since(&e0);
    let dist = c.output().x_m - x0;
    let aero = 0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2 * v_cube;
    let weight = p.mass_kg * p.gravity_mps2;
    let rolling = p.rolling_resistance * weight * slope.cos() * dist;
    let grade = weight * slope.sin() * dist;
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(e.aero_j, aero) < 0.005, "aero {} vs {aero}", e.aero_j);
    assert!(
        rel(e.rolling_j, rolling) < 0.005,
        "rolling {} vs {rolling}",
        e.rolling_j
    );
    assert!(
        rel(e.grade_j, grade) < 1e-3,
        "grade {} vs {grade}",
        e.grade_j
    );
    assert_eq!(e.friction_brake_j, 0.0);
    // Traction covers the road load; the motor's loss is what the map says, a few percent.
    let loss = e.motor_loss_motoring_j / e.motor_drawn_j;
    assert!((0.02..0.2).contains(&loss), "motor loss share {loss}");
}

/// Brakes from `v0` with a constant pedal for `t_s`; returns (speed, ledger).
fn brake(blending: BrakeBlending, v0: f64, u_pct: f64, t_s: f64) -> (f64, plant::EnergyLedger) {
    let p = VehicleParams {
        brake_blending: blending,
        ..Default::default()
    };
    let mut c = car(p, v0);
    c.step(&input(u_pct, 0.0, 0.0), t_s).unwrap();
    (c.output().v_mps, c.output().energy)
}

#[test]
fn series_total_blending_regenerates_gentle_braking_with_the_same_deceleration() {
    let (v_st, e_st) = brake(BrakeBlending::SeriesTotal, 20.0, -10.0, 3.0);
    let (v_fa, e_fa) = brake(BrakeBlending::FrontAxle, 20.0, -10.0, 3.0);
    assert!(v_st < 19.0, "the car slowed: {v_st}");
    // Same pedal, same deceleration: only who provides it changes.
    assert!(
        (v_st - v_fa).abs() < 2e-3 * (20.0 - v_fa),
        "{v_st} vs {v_fa}"
    );
    assert!(e_st.friction_share() < 1e-6, "{}", e_st.friction_share());
    // Front-axle: the rear discs take their eq 6 share, 42 % of the demand.
    let share = e_fa.friction_share();
    assert!(
        (0.40..0.44).contains(&share),
        "front-axle friction share {share}"
    );
    assert!(e_st.regen_recovered_j > 1.5 * e_fa.regen_recovered_j);
}

#[test]
fn friction_supplies_what_exceeds_the_motor_and_the_fade() {
    // Full pedal asks for 1 g; the motor can give about 0.16 g: the rest is friction, and the
    // stop is as short as with front-axle blending.
    let (v_st, e_st) = brake(BrakeBlending::SeriesTotal, 20.0, -100.0, 2.0);
    let (v_fa, e_fa) = brake(BrakeBlending::FrontAxle, 20.0, -100.0, 2.0);
    assert!(
        (v_st - v_fa).abs() < 0.02 * (20.0 - v_fa),
        "{v_st} vs {v_fa}"
    );
    assert!(e_st.friction_share() > 0.5, "{}", e_st.friction_share());
    assert!(e_st.regen_braking_j >= e_fa.regen_braking_j * 0.99);
    // Below the fade speed the discs take over: a gentle stop from 4 m/s, well within the motor
    // envelope, still ends on friction (regeneration fades from 3 m/s to zero at 1 m/s).
    let (v, e) = brake(BrakeBlending::SeriesTotal, 4.0, -10.0, 10.0);
    assert!(v < 0.01, "stopped: {v}");
    assert!(e.friction_share() > 0.2, "{}", e.friction_share());
}

#[test]
fn without_the_ledger_every_other_output_is_the_same_to_the_bit() {
    let p = VehicleParams::default();
    let (mut with, mut without) = (car(p.clone(), 0.0), car(p, 0.0));
    without.keep_energy_ledger(false);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    // Drive, brake to a stop and stand, with wind and slope, in 10 ms samples.
    for k in 0..6000 {
        let u = match (k / 500) % 4 {
            0 => rng.random_range(30.0..100.0),
            1 => rng.random_range(-100.0..100.0),
            2 => -100.0,
            _ => rng.random_range(-5.0..5.0),
        };
        let i = input(u, rng.random_range(-5.0..5.0), 0.03);
        let (mut a, b) = (
            with.step(&i, 0.01).unwrap(),
            without.step(&i, 0.01).unwrap(),
        );
        assert_eq!(b.energy, plant::EnergyLedger::default());
        a.energy = b.energy;
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "sample {k}");
        assert_eq!(with.tyre_forces(), without.tyre_forces());
        assert_eq!(with.slips(), without.slips());
    }
    assert!(with.output().energy.aero_j > 0.0);
}

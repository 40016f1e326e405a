//! Physics checks of the plant. Expectations come from closed forms and the parameters, not
//! from the model's own output.

use plant::{InitialState, PlantError, PlantInput, Vehicle, VehicleOutput, VehicleParams};
use rand::{Rng, SeedableRng};

const H: f64 = 0.001;

fn car(params: VehicleParams, v0: f64, soc: f64) -> Vehicle {
    Vehicle::new(params, InitialState { v_mps: v0, soc }, H).unwrap()
}

fn input(u_pct: f64, wind_mps: f64, slope_rad: f64) -> PlantInput {
    PlantInput {
        u_pct,
        wind_mps,
        slope_rad,
    }
}

/// Translational mass plus the rotating inertia (4 wheels, motor through the gearbox) seen at
/// the wheel radius: what a rolling car's momentum equation divides by.
fn effective_mass(p: &VehicleParams) -> f64 {
    let j = 4.0 * p.wheel_inertia_kgm2 + p.gear_ratio * p.gear_ratio * p.motor_inertia_kgm2;
    p.mass_kg + j / (p.wheel_radius_m * p.wheel_radius_m)
}

fn half_rho_cd_a(p: &VehicleParams) -> f64 {
    0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2
}

fn finite(y: &VehicleOutput) -> bool {
    [
        y.t_s,
        y.v_mps,
        y.a_mps2,
        y.wheel_speed_radps,
        y.x_m,
        y.soc,
        y.battery_current_a,
        y.battery_voltage_v,
        y.motor_torque_nm,
        y.brake_torque_nm,
        y.throttle_pct,
        y.brake_pct,
        y.battery_energy_j,
    ]
    .iter()
    .all(|v| v.is_finite())
}

/// Coast-down deceleration from 30 m/s on a flat road, windless or with wind: compares the
/// deceleration measured over 1 s windows with (1/2 rho C_d A v_air|v_air| + C_r M g) / M_eff.
fn coast_down(wind: f64) -> Vec<(f64, f64)> {
    let p = VehicleParams::default();
    let m_eff = effective_mass(&p);
    let (b, a) = (
        half_rho_cd_a(&p),
        p.rolling_resistance * p.mass_kg * p.gravity_mps2,
    );
    let mut c = car(p, 30.0, 0.9);
    let mut v_prev: f64 = 30.0;
    let mut samples = Vec::new();
    // Let the tyres settle into free rolling first.
    c.step(&input(0.0, wind, 0.0), 1.0).unwrap();
    v_prev = v_prev.min(c.output().v_mps);
    for _ in 0..60 {
        let y = c.step(&input(0.0, wind, 0.0), 1.0).unwrap();
        let decel = v_prev - y.v_mps;
        let v_mid = 0.5 * (v_prev + y.v_mps);
        let va = v_mid + wind;
        let expected = (b * va * va.abs() + a) / m_eff;
        let err = (decel - expected).abs() / expected;
        assert!(
            err < 0.02,
            "wind {wind}: at {v_mid:.2} m/s decel {decel:.5} vs analytic {expected:.5} ({:.2} %)",
            err * 100.0
        );
        samples.push((y.t_s, y.v_mps));
        v_prev = y.v_mps;
        if y.v_mps < 3.0 {
            break;
        }
    }
    samples
}

#[test]
fn coast_down_follows_drag_and_rolling_resistance() {
    let calm = coast_down(0.0);
    // And the whole trajectory follows the closed form
    // v(t) = sqrt(a/b) tan(atan(v0 sqrt(b/a)) - sqrt(a b) t / M_eff).
    let p = VehicleParams::default();
    let (b, a, m) = (
        half_rho_cd_a(&p),
        p.rolling_resistance * p.mass_kg * p.gravity_mps2,
        effective_mass(&p),
    );
    let v1 = calm[0].1 + 0.0; // speed after the first second of the measured part
    let t1 = calm[0].0;
    for &(t, v) in &calm[1..] {
        let expected =
            (a / b).sqrt() * ((v1 * (b / a).sqrt()).atan() - (a * b).sqrt() * (t - t1) / m).tan();
        assert!(
            (v - expected).abs() / expected < 0.02,
            "t={t}: v={v} expected {expected}"
        );
    }
    assert!(calm.len() > 30, "coast-down should last over 30 s");
}

#[test]
fn head_wind_decelerates_faster_tail_wind_slower() {
    let calm = coast_down(0.0);
    let head = coast_down(8.0);
    let tail = coast_down(-8.0);
    let at = |s: &[(f64, f64)], t: f64| s.iter().find(|x| x.0 >= t).unwrap().1;
    for t in [10.0, 20.0] {
        assert!(at(&head, t) < at(&calm, t) - 0.2, "head wind at {t} s");
        assert!(at(&tail, t) > at(&calm, t) + 0.2, "tail wind at {t} s");
    }
}

#[test]
fn at_rest_with_zero_command_stays_at_rest() {
    let mut c = car(VehicleParams::default(), 0.0, 0.9);
    for _ in 0..6000 {
        let y = c.step(&input(0.0, 0.0, 0.0), 0.01).unwrap();
        assert!(finite(&y));
        assert_eq!(y.v_mps, 0.0, "no creep at t={}", y.t_s);
        assert_eq!(y.a_mps2, 0.0);
        assert_eq!(y.wheel_speed_radps, 0.0);
    }
    assert_eq!(c.output().x_m, 0.0);
    assert!((c.output().t_s - 60.0).abs() < 1e-9);
}

#[test]
fn brakes_hold_the_car_on_a_10_degree_slope() {
    let slope = 10f64.to_radians();
    for sign in [1.0, -1.0] {
        // Brakes applied on the flat first, then the slope appears.
        let mut c = car(VehicleParams::default(), 0.0, 0.9);
        c.step(&input(-100.0, 0.0, 0.0), 5.0).unwrap();
        let mut x_max = 0.0f64;
        for _ in 0..6000 {
            let y = c.step(&input(-100.0, 0.0, sign * slope), 0.01).unwrap();
            assert!(finite(&y));
            x_max = x_max.max(y.x_m.abs());
        }
        let y = c.output();
        assert!(x_max < 0.1, "moved {x_max} m (slope sign {sign})");
        assert!(y.v_mps.abs() < 1e-3, "still moving at {} m/s", y.v_mps);

        // Brake command and slope at the same instant: the car rolls until the brake actuator
        // (tau = 1 s) has built the holding torque, and must still stay within 0.1 m.
        let mut c = car(VehicleParams::default(), 0.0, 0.9);
        let mut x_max = 0.0f64;
        for _ in 0..6000 {
            let y = c.step(&input(-100.0, 0.0, sign * slope), 0.01).unwrap();
            x_max = x_max.max(y.x_m.abs());
        }
        assert!(x_max < 0.1, "moved {x_max} m from rest (slope sign {sign})");
        assert!(c.output().v_mps.abs() < 1e-3);
    }
}

#[test]
fn without_brakes_the_car_rolls_down_a_steep_slope_but_not_a_gentle_one() {
    let p = VehicleParams::default();
    // tan(theta) below C_r: rolling resistance holds the car.
    let gentle = (0.5 * p.rolling_resistance).atan();
    let mut c = car(p.clone(), 0.0, 0.9);
    c.step(&input(0.0, 0.0, gentle), 30.0).unwrap();
    assert!(c.output().x_m.abs() < 0.01, "{}", c.output().x_m);
    // 5 degrees: accelerates backwards at about g (sin - C_r cos) M / M_eff.
    let steep = 5f64.to_radians();
    let mut c = car(p.clone(), 0.0, 0.9);
    c.step(&input(0.0, 0.0, steep), 2.0).unwrap();
    let y = c.step(&input(0.0, 0.0, steep), 1.0).unwrap();
    let v2 = y.v_mps;
    let y = c.step(&input(0.0, 0.0, steep), 1.0).unwrap();
    let a = y.v_mps - v2;
    let b = half_rho_cd_a(&p);
    let v_mid = 0.5 * (v2 + y.v_mps);
    let expected =
        (-p.mass_kg * p.gravity_mps2 * (steep.sin() - p.rolling_resistance * steep.cos())
            + b * v_mid * v_mid)
            / effective_mass(&p);
    assert!(
        (a - expected).abs() < 0.02 * expected.abs(),
        "{a} vs {expected}"
    );
}

#[test]
fn full_accelerator_follows_the_motor_envelope() {
    // Governor out of the way: this checks the power limit.
    let p = VehicleParams {
        top_speed_kph: 400.0,
        ..Default::default()
    };
    let m_eff = effective_mass(&p);
    let (b, a) = (
        half_rho_cd_a(&p),
        p.rolling_resistance * p.mass_kg * p.gravity_mps2,
    );
    let mut c = car(p.clone(), 0.0, 0.9);
    let full = input(100.0, 0.0, 0.0);
    c.step(&full, 5.0).unwrap();
    // Constant-torque region: F = T_pk k_g / R_w (times the accelerator's position).
    let y0 = c.output();
    let y1 = c.step(&full, 1.0).unwrap();
    let v_mid = 0.5 * (y0.v_mps + y1.v_mps);
    let thr = 1.0 - (-5.5f64 / p.accelerator_time_constant_s).exp();
    let force = p.motor_peak_torque_nm * p.gear_ratio / p.wheel_radius_m * thr;
    let expected = (force - b * v_mid * v_mid - a) / m_eff;
    let accel = y1.v_mps - y0.v_mps;
    assert!(
        (accel - expected).abs() < 0.02 * expected,
        "torque region: {accel} vs {expected}"
    );
    // Upper bound without rotating inertia (T k_g / R_w / M minus resistances).
    assert!(accel < (force - a) / p.mass_kg);

    // Constant-power region, well above the base speed: F = P_pk / v (less ~2 % tyre slip).
    let base_v = p.motor_peak_power_w / p.motor_peak_torque_nm / p.gear_ratio * p.wheel_radius_m;
    let mut y0 = c.output();
    while y0.v_mps < base_v + 10.0 {
        y0 = c.step(&full, 0.1).unwrap();
    }
    let y1 = c.step(&full, 1.0).unwrap();
    let v_mid = 0.5 * (y0.v_mps + y1.v_mps);
    let expected = (p.motor_peak_power_w / v_mid - b * v_mid * v_mid - a) / m_eff;
    let accel = y1.v_mps - y0.v_mps;
    assert!(
        (accel - expected).abs() < 0.04 * expected,
        "power region at {v_mid} m/s: {accel} vs {expected}"
    );

    // Top speed: P_pk = (b v^2 + a) v, solved by bisection.
    let (mut lo, mut hi) = (1.0, 200.0);
    for _ in 0..100 {
        let mid: f64 = 0.5 * (lo + hi);
        if (b * mid * mid + a) * mid > p.motor_peak_power_w {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    c.step(&full, 400.0).unwrap();
    let v_top = c.output().v_mps;
    assert!(
        (v_top - lo).abs() < 0.02 * lo,
        "top speed {v_top} vs power limit {lo}"
    );
    assert!(v_top < lo, "slip and losses can only lower the top speed");

    // With the governor (default 135 km/h) the car stops accelerating within its 2 km/h band.
    let p = VehicleParams::default();
    let mut c = car(p.clone(), 0.0, 0.9);
    c.step(&full, 120.0).unwrap();
    let v = c.output().v_mps * 3.6;
    assert!(
        v <= p.top_speed_kph && v > p.top_speed_kph - 2.0,
        "{v} km/h"
    );
}

#[test]
fn full_brake_from_20_mps_stops_within_the_tyre_limit() {
    let p = VehicleParams::default();
    let mut c = car(p.clone(), 20.0, 0.9);
    let mut x_stop = None;
    for k in 0..20_000 {
        let y = c.step(&input(-100.0, 0.0, 0.0), H).unwrap();
        assert!(finite(&y));
        let t = c.tyre_forces();
        for i in 0..2 {
            assert!(t.fz_n[i] > 0.0);
            assert!(
                t.fx_n[i].abs() <= p.tyre_d * t.fz_n[i] * (1.0 + 1e-12),
                "axle {i} at step {k}: |Fx| {} > D Fz {}",
                t.fx_n[i].abs(),
                p.tyre_d * t.fz_n[i]
            );
        }
        if x_stop.is_none() && y.v_mps.abs() < 1e-3 {
            x_stop = Some(y.x_m);
        }
    }
    let y = c.output();
    assert!(y.v_mps.abs() < 1e-3, "not stopped: {} m/s", y.v_mps);
    let x_stop = x_stop.unwrap();
    // No tyre can decelerate the car harder than D g.
    let bound = 20.0f64 * 20.0 / (2.0 * p.tyre_d * p.gravity_mps2);
    assert!(
        x_stop > bound,
        "stopped in {x_stop} m, under the friction bound {bound}"
    );
    // The brake actuator needs ~1 s to build up; the stop still takes less than 50 m.
    assert!(x_stop < 50.0, "{x_stop}");
    // Standing still with the brakes on: nothing moves any more.
    let x = y.x_m;
    c.step(&input(-100.0, 0.0, 0.0), 10.0).unwrap();
    assert!((c.output().x_m - x).abs() < 1e-3);
}

/// Chemical energy drawn from the pack between two SOCs: C_b * integral of N_s V_oc(s) ds, with
/// V_oc linear between the table's evenly spaced points (so the trapezoid rule on a fine grid
/// is exact up to rounding).
fn chemical_energy_j(p: &VehicleParams, soc_hi: f64, soc_lo: f64) -> f64 {
    let ocv = |s: f64| {
        let n = p.battery_ocv_v.len() - 1;
        let x = s * n as f64;
        let i = (x as usize).min(n - 1);
        let f = x - i as f64;
        p.battery_ocv_v[i] + (p.battery_ocv_v[i + 1] - p.battery_ocv_v[i]) * f
    };
    let steps = 10_000;
    let ds = (soc_hi - soc_lo) / steps as f64;
    let mut sum = 0.0;
    for k in 0..steps {
        let s0 = soc_lo + k as f64 * ds;
        sum += 0.5 * (ocv(s0) + ocv(s0 + ds)) * ds;
    }
    p.battery_cells_series * sum * p.battery_capacity_ah * 3600.0
}

#[test]
fn battery_energy_matches_soc_drop_and_regen_charges() {
    let p = VehicleParams::default();
    let resistance = |s: f64| {
        let t = &p.battery_resistance_ohm;
        let n = t.len() - 1;
        let x = s.clamp(0.0, 1.0) * n as f64;
        let i = (x as usize).min(n - 1);
        let f = x - i as f64;
        (t[i] + (t[i + 1] - t[i]) * f) * p.battery_cells_series / p.battery_cells_parallel
    };
    let mut c = car(p.clone(), 0.0, 0.9);
    let soc0 = c.output().soc;
    let mut joule_loss = 0.0;
    let drive = |c: &mut Vehicle, u: f64, seconds: f64, joule_loss: &mut f64| {
        for _ in 0..(seconds / H).round() as usize {
            let soc = c.output().soc;
            let y = c.step(&input(u, 0.0, 0.0), H).unwrap();
            *joule_loss += y.battery_current_a * y.battery_current_a * resistance(soc) * H;
        }
    };
    drive(&mut c, 80.0, 20.0, &mut joule_loss);
    drive(&mut c, 12.0, 60.0, &mut joule_loss);
    let y = c.output();
    assert!(y.soc < soc0);
    let e_chem = chemical_energy_j(&p, soc0, y.soc);
    let e_term = y.battery_energy_j;
    // Terminal energy = chemical energy minus the I^2 R loss inside the pack.
    assert!(e_term < e_chem);
    assert!(
        (e_term + joule_loss - e_chem).abs() < 1e-3 * e_chem,
        "terminal {e_term} + loss {joule_loss} vs SOC drop x pack energy {e_chem}"
    );
    assert!((e_chem - e_term) / e_chem < 0.05);

    // Regenerative braking from speed raises the SOC and the current is negative.
    let soc_before = y.soc;
    let e_before = y.battery_energy_j;
    let mut saw_charge = false;
    for _ in 0..300 {
        let y = c.step(&input(-30.0, 0.0, 0.0), 0.01).unwrap();
        saw_charge |= y.battery_current_a < 0.0 && y.motor_torque_nm < 0.0;
    }
    let y = c.output();
    assert!(saw_charge);
    assert!(y.soc > soc_before, "{} <= {soc_before}", y.soc);
    assert!(y.battery_energy_j < e_before);
    // Charge power never exceeds the limit (plus the auxiliary load it offsets).
    let mut c = car(p.clone(), 30.0, 0.5);
    for _ in 0..3000 {
        let y = c.step(&input(-100.0, 0.0, 0.0), 0.01).unwrap();
        let p_batt = y.battery_current_a * y.battery_voltage_v;
        assert!(p_batt > -p.battery_max_charge_power_w * 1.02, "{p_batt}");
    }
}

#[test]
fn out_of_range_input_is_an_error_and_not_integrated() {
    let mut c = car(VehicleParams::default(), 10.0, 0.9);
    c.step(&input(20.0, 0.0, 0.0), 0.01).unwrap();
    let before = c.output();
    let bad = [
        (input(150.0, 0.0, 0.0), 0.01, "u_pct"),
        (input(f64::NAN, 0.0, 0.0), 0.01, "u_pct"),
        (input(0.0, f64::INFINITY, 0.0), 0.01, "wind_mps"),
        (input(0.0, 100.0, 0.0), 0.01, "wind_mps"),
        (input(0.0, 0.0, 1.0), 0.01, "slope_rad"),
        (input(0.0, 0.0, 0.0), 0.0005, "dt_s"),
        (input(0.0, 0.0, 0.0), -0.01, "dt_s"),
        (input(0.0, 0.0, 0.0), f64::NAN, "dt_s"),
    ];
    for (inp, dt, field) in bad {
        match c.step(&inp, dt) {
            Err(PlantError::Input { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{inp:?} dt={dt}: expected an error on {field}, got {other:?}"),
        }
        assert_eq!(c.output(), before);
    }
    let p = VehicleParams {
        mass_kg: -5.0,
        ..Default::default()
    };
    let err = Vehicle::new(p, InitialState::default(), H)
        .unwrap_err()
        .to_string();
    assert!(err.contains("mass_kg") && err.contains("-5"), "{err}");
    let p = VehicleParams {
        battery_ocv_v: vec![3.7],
        ..Default::default()
    };
    assert!(Vehicle::new(p, InitialState::default(), H).is_err());
    assert!(Vehicle::new(VehicleParams::default(), InitialState::default(), 0.0).is_err());
}

#[test]
fn no_nan_over_random_in_range_inputs() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for run in 0..4 {
        let v0 = rng.random_range(0.0..40.0);
        let mut c = car(VehicleParams::default(), v0, rng.random_range(0.05..1.0));
        let mut inp = input(0.0, 0.0, 0.0);
        for _ in 0..400 {
            if rng.random_bool(0.5) {
                inp = input(
                    rng.random_range(-100.0..=100.0),
                    rng.random_range(-30.0..30.0),
                    rng.random_range(-0.3..0.3),
                );
            }
            let dt = H * rng.random_range(1..=200) as f64;
            let y = c.step(&inp, dt).unwrap();
            assert!(finite(&y), "run {run}: {y:?}");
            assert!((0.0..=1.0).contains(&y.soc));
            assert!(y.v_mps.abs() < 80.0, "run {run}: {y:?}");
            let t = c.tyre_forces();
            assert!(t.fx_n.iter().chain(&t.fz_n).all(|f| f.is_finite()));
        }
    }
}

#[test]
fn same_inputs_give_bit_identical_outputs_however_the_sample_is_split() {
    let run = |split: usize| {
        let mut c = car(VehicleParams::default(), 5.0, 0.8);
        let mut out = Vec::new();
        for k in 0..500 {
            let u = 100.0 * ((k as f64) * 0.05).sin();
            let inp = input(u, 3.0, 0.05);
            for _ in 0..split {
                c.step(&inp, 0.01 / split as f64).unwrap();
            }
            out.push(c.output());
        }
        out
    };
    let a = run(1);
    assert_eq!(a, run(1));
    assert_eq!(a, run(10));
    assert_eq!(a, run(2));
}

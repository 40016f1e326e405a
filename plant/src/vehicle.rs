//! The full longitudinal vehicle of section II: actuators and switching logic, motor (eq 3),
//! gearbox (eq 2), front-wheel drive, wheels (eq 4) on magic-formula tyres (eq 5), disc brakes
//! front and rear (eq 6), body (eq 1) with load transfer, battery (eq 7) with regenerative
//! braking.
//!
//! One substep (fixed length, default 1 ms):
//! 1. the actuators move toward the switching logic's targets (first order, exact);
//! 2. axle loads from the previous substep's ground force (load transfer);
//! 3. motor torque: accelerator x envelope; the brake pedal asks for a total braking torque
//!    (eq 6, front and rear) that is met first by regeneration on the driven front axle, within
//!    the motor envelope, the battery's charge-power limit and the front tyres' adhesion, and
//!    faded out at low speed, the friction brakes giving the rest (series blending: the
//!    deceleration does not depend on how much is regenerated; [`BrakeBlending`] says whether
//!    regeneration may cover the whole demand or only the front axle's share);
//! 4. tyre forces and the linearly implicit step of [v, wheel speeds, slips] ([`crate::integrate`]);
//! 5. battery current from the motor's electrical power plus the auxiliary load, SOC, energy;
//! 6. every power flow of the substep into the energy ledger ([`crate::energy`]).

use crate::actuator::{self, FirstOrder};
use crate::battery::Battery;
use crate::body::{Axles, Body, StaticLoads};
use crate::brake::{self, BrakeBlending, REGEN_ADHESION_USE};
use crate::drivetrain;
use crate::energy::{EnergyLedger, SubstepFlows};
use crate::integrate::{
    self, kappa, omega, AxleLinearisation, Linearisation, MechState, StepResult, V,
};
use crate::motor::{self, Motor};
use crate::tyre::{MagicFormula, SlipDynamics};
use crate::wheel::Axle;
use crate::VehicleParams;

/// What drives the plant over one interval (zero-order hold).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantInput {
    /// Command in percent of full pedal: >= 0 accelerator, < 0 brake. Range [-100, 100].
    pub u_pct: f64,
    /// Wind speed, positive = head wind. Range [-70, 70] m/s.
    pub wind_mps: f64,
    /// Road slope, positive = uphill. Range [-pi/4, pi/4] rad.
    pub slope_rad: f64,
}

/// Initial state of a run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialState {
    pub v_mps: f64,
    pub soc: f64,
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            v_mps: 0.0,
            soc: 0.9,
        }
    }
}

/// Everything the plant reports at a sample instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleOutput {
    pub t_s: f64,
    pub v_mps: f64,
    /// Body acceleration over the last substep.
    pub a_mps2: f64,
    /// Speed of the driven (front) wheels.
    pub wheel_speed_radps: f64,
    pub x_m: f64,
    pub soc: f64,
    /// Battery current, positive = discharging.
    pub battery_current_a: f64,
    /// Battery terminal voltage u_b.
    pub battery_voltage_v: f64,
    /// Motor torque T_e (negative = regenerating).
    pub motor_torque_nm: f64,
    /// Friction brake torque, front plus rear (eq 6 at the applied pressure, less the part
    /// regeneration takes over).
    pub brake_torque_nm: f64,
    /// Accelerator actuator position, percent.
    pub throttle_pct: f64,
    /// Brake actuator position, percent.
    pub brake_pct: f64,
    /// Net energy drawn from the battery since the start, integral of u_b * I_b (regen subtracts).
    pub battery_energy_j: f64,
    /// Battery terminal power u_b * I_b of the last substep, positive = discharging.
    pub battery_power_w: f64,
    /// Every energy flow since the start (the run's energy audit, see [`crate::energy`]).
    pub energy: EnergyLedger,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("vehicle parameter `{field}` = {value}: expected {expected}")]
    Param {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("plant input `{field}` = {value}: expected {expected}")]
    Input {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// Tyre forces and loads of the last substep, front then rear axle (two tyres each).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TyreForces {
    pub fx_n: [f64; 2],
    pub fz_n: [f64; 2],
}

/// Everything precomputed from the parameters.
#[derive(Debug, Clone, PartialEq)]
struct Model {
    body: Body,
    axles: Axles,
    wheels: [Axle; 2],
    gear_ratio: f64,
    tyre: MagicFormula,
    slip: SlipDynamics,
    motor: Motor,
    battery: Battery,
    /// Friction brake torque of an axle (two discs, eq 6) at full pressure.
    brake_max_nm: [f64; 2],
    accelerator: FirstOrder,
    brake_actuator: FirstOrder,
    top_speed_mps: f64,
    governor_band_mps: f64,
    charge_power_max_w: f64,
    aux_power_w: f64,
    regen_fade_mps: f64,
    blending: BrakeBlending,
    /// R_w / sigma per axle (d kappa / d omega).
    r_over_sigma: [f64; 2],
}

/// The last evaluation of eq 5 on one axle. A car held at rest sits on its tyre spring to the
/// bit for many substeps (the wheel stuck, the slip state settled), and the magic formula's
/// three transcendental calls would give the same numbers again; they are most of a substep's
/// cost. Keyed by the bits of its inputs, so it returns exactly what the formula would.
#[derive(Debug, Clone, Copy, Default)]
struct TyreMemo {
    key: Option<[u64; 2]>,
    force: (f64, f64),
}

impl TyreMemo {
    #[inline]
    fn force(&mut self, tyre: &MagicFormula, kappa: f64, fz_n: f64) -> (f64, f64) {
        let key = Some([kappa.to_bits(), fz_n.to_bits()]);
        if self.key != key {
            self.key = key;
            self.force = tyre.force(kappa, fz_n);
        }
        self.force
    }
}

/// What a substep needs of the held road input.
struct Road {
    wind: f64,
    sin: f64,
    static_loads: StaticLoads,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    model: Model,
    substep_s: f64,
    substeps: u64,
    x: MechState,
    throttle: f64,
    brake: f64,
    soc: f64,
    /// Sum of the tyre forces of the last substep (for the load transfer).
    fx_total_n: f64,
    tyres: TyreForces,
    /// Kinetic energy of body and rotating parts at the start (the ledger's zero).
    kinetic0_j: f64,
    /// Whether the energy ledger is kept (see [`Vehicle::keep_energy_ledger`]).
    ledger: bool,
    /// The last tyre evaluation of each axle.
    tyre_memo: [TyreMemo; 2],
    out: VehicleOutput,
}

/// Largest substep accepted: the friction and actuator logic assume small steps.
const MAX_SUBSTEP_S: f64 = 0.01;

impl Vehicle {
    pub fn new(
        params: VehicleParams,
        initial: InitialState,
        substep_s: f64,
    ) -> Result<Self, PlantError> {
        params.validate()?;
        if !(substep_s.is_finite() && substep_s > 0.0 && substep_s <= MAX_SUBSTEP_S) {
            return Err(PlantError::Param {
                field: "substep_s",
                value: substep_s,
                expected: "a substep in (0, 0.01] s",
            });
        }
        if !(initial.v_mps.is_finite() && (0.0..=70.0).contains(&initial.v_mps)) {
            return Err(PlantError::Param {
                field: "initial.v_mps",
                value: initial.v_mps,
                expected: "a speed in [0, 70] m/s",
            });
        }
        if !(initial.soc.is_finite() && initial.soc > 0.0 && initial.soc <= 1.0) {
            return Err(PlantError::Param {
                field: "initial.soc",
                value: initial.soc,
                expected: "a state of charge in (0, 1]",
            });
        }
        let p = &params;
        let tyre = MagicFormula {
            b: p.tyre_b,
            c: p.tyre_c,
            d: p.tyre_d,
            e: p.tyre_e,
        };
        // Low-speed damping: damping ratio zeta of the car on its tyres' longitudinal springs
        // (stiffness M g B C D / sigma), c = 2 zeta sqrt(k M), expressed as slip per m/s of slip
        // velocity: g0 = c / (M g B C D).
        let weight = p.mass_kg * p.gravity_mps2;
        let k_spring = weight * tyre.stiffness_per_load() / p.tyre_relaxation_length_m;
        let c_damp = 2.0 * p.tyre_low_speed_damping_ratio * (k_spring * p.mass_kg).sqrt();
        let disc = |d: f64| {
            2.0 * brake::disc_torque(
                p.brake_pad_friction,
                p.brake_max_pressure_pa,
                d,
                p.brake_pad_mean_radius_m,
                p.brake_pads,
            )
        };
        let model = Model {
            body: Body {
                mass_kg: p.mass_kg,
                gravity_mps2: p.gravity_mps2,
                half_rho_cd_a: 0.5 * p.air_density_kgpm3 * p.drag_coefficient * p.frontal_area_m2,
                rolling_resistance: p.rolling_resistance,
            },
            axles: Axles {
                cg_height_m: p.cg_height_m,
                cg_to_front_m: p.cg_to_front_axle_m,
                cg_to_rear_m: p.cg_to_rear_axle_m,
            },
            wheels: [
                Axle {
                    inertia_kgm2: 2.0 * p.wheel_inertia_kgm2
                        + p.gear_ratio * p.gear_ratio * p.motor_inertia_kgm2,
                    radius_m: p.wheel_radius_m,
                },
                Axle {
                    inertia_kgm2: 2.0 * p.wheel_inertia_kgm2,
                    radius_m: p.wheel_radius_m,
                },
            ],
            gear_ratio: p.gear_ratio,
            tyre,
            slip: SlipDynamics {
                relaxation_length_m: p.tyre_relaxation_length_m,
                damping_gain_spm: c_damp / (weight * tyre.stiffness_per_load()),
                low_speed_mps: p.tyre_low_speed_mps,
            },
            motor: Motor::new(
                p.motor_peak_torque_nm,
                p.motor_peak_power_w,
                p.motor_max_speed_rpm,
                p.motor_peak_efficiency,
            ),
            battery: Battery::new(
                p.battery_cells_series,
                p.battery_cells_parallel,
                p.battery_capacity_ah,
                &p.battery_ocv_v,
                &p.battery_resistance_ohm,
            ),
            brake_max_nm: [
                disc(p.brake_actuator_diameter_front_m),
                disc(p.brake_actuator_diameter_rear_m),
            ],
            accelerator: FirstOrder::new(p.accelerator_time_constant_s, substep_s),
            brake_actuator: FirstOrder::new(p.brake_time_constant_s, substep_s),
            top_speed_mps: p.top_speed_kph / 3.6,
            governor_band_mps: 2.0 / 3.6,
            charge_power_max_w: p.battery_max_charge_power_w,
            aux_power_w: p.auxiliary_power_w,
            regen_fade_mps: p.regen_fade_speed_mps,
            blending: p.brake_blending,
            r_over_sigma: [p.wheel_radius_m / p.tyre_relaxation_length_m; 2],
        };
        let w0 = initial.v_mps / p.wheel_radius_m;
        let x = MechState::from([initial.v_mps, w0, w0, 0.0, 0.0]);
        let mut vehicle = Self {
            params,
            model,
            substep_s,
            substeps: 0,
            x,
            throttle: 0.0,
            brake: 0.0,
            soc: initial.soc,
            fx_total_n: 0.0,
            tyres: TyreForces::default(),
            kinetic0_j: 0.0,
            ledger: true,
            tyre_memo: Default::default(),
            out: VehicleOutput::default(),
        };
        vehicle.kinetic0_j = vehicle.kinetic_energy_j();
        let (fz_f, fz_r) = vehicle
            .model
            .axles
            .normal_loads(vehicle.model.axles.static_loads(weight), 0.0);
        vehicle.tyres.fz_n = [fz_f, fz_r];
        let b = vehicle
            .model
            .battery
            .step(initial.soc, vehicle.model.aux_power_w, 0.0);
        let (i, u) = (b.current_a, b.voltage_v);
        vehicle.out = VehicleOutput {
            v_mps: initial.v_mps,
            wheel_speed_radps: w0,
            soc: initial.soc,
            battery_current_a: i,
            battery_voltage_v: u,
            battery_power_w: u * i,
            ..Default::default()
        };
        Ok(vehicle)
    }

    pub fn output(&self) -> VehicleOutput {
        self.out
    }

    /// Whether to keep the energy ledger (`VehicleOutput::energy`; on by default). A study that
    /// only needs the trajectory and `battery_energy_j` turns it off: the ledger is output only
    /// (nothing in the dynamics reads it), so every other output stays bit for bit the same,
    /// and a substep costs about a fifth less. Off, `energy` stays as it was (zero from the
    /// start).
    pub fn keep_energy_ledger(&mut self, keep: bool) {
        self.ledger = keep;
    }

    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    pub fn substep_s(&self) -> f64 {
        self.substep_s
    }

    /// Tyre forces and normal loads of the last substep.
    pub fn tyre_forces(&self) -> TyreForces {
        self.tyres
    }

    /// Wheel speeds (front, rear).
    pub fn wheel_speeds_radps(&self) -> [f64; 2] {
        [self.x[omega(0)], self.x[omega(1)]]
    }

    /// Slip states (front, rear).
    pub fn slips(&self) -> [f64; 2] {
        [self.x[kappa(0)], self.x[kappa(1)]]
    }

    /// Checks an input; out-of-range input is an error, never integrated.
    fn check_input(&self, input: &PlantInput, dt_s: f64) -> Result<u64, PlantError> {
        let bad = |field, value, expected| {
            Err(PlantError::Input {
                field,
                value,
                expected,
            })
        };
        if !(input.u_pct.is_finite() && (-100.0..=100.0).contains(&input.u_pct)) {
            return bad("u_pct", input.u_pct, "a number in [-100, 100]");
        }
        if !(input.wind_mps.is_finite() && input.wind_mps.abs() <= 70.0) {
            return bad("wind_mps", input.wind_mps, "a wind speed in [-70, 70] m/s");
        }
        if !(input.slope_rad.is_finite() && input.slope_rad.abs() <= std::f64::consts::FRAC_PI_4) {
            return bad(
                "slope_rad",
                input.slope_rad,
                "a slope in [-pi/4, pi/4] rad (45 degrees)",
            );
        }
        let n = (dt_s / self.substep_s).round();
        if !(dt_s.is_finite() && n >= 1.0 && (n * self.substep_s - dt_s).abs() <= 1e-9 * dt_s) {
            return bad("dt_s", dt_s, "a positive whole number of plant substeps");
        }
        if n > 1e9 {
            return bad("dt_s", dt_s, "at most 1e9 substeps per call");
        }
        Ok(n as u64)
    }

    /// Integrates `dt_s` (a whole number of substeps) with the input held.
    pub fn step(&mut self, input: &PlantInput, dt_s: f64) -> Result<VehicleOutput, PlantError> {
        let n = self.check_input(input, dt_s)?;
        let (sin, cos) = input.slope_rad.sin_cos();
        let (acc_target, brake_target) = actuator::switching(input.u_pct);
        let weight_normal = self.model.body.mass_kg * self.model.body.gravity_mps2 * cos;
        let road = Road {
            wind: input.wind_mps,
            sin,
            static_loads: self.model.axles.static_loads(weight_normal),
        };
        let mut v_before = self.x[V];
        for _ in 0..n {
            v_before = self.x[V];
            self.substep(acc_target, brake_target, &road);
        }
        // The acceleration over the last substep (set here, not in every substep: only the
        // last one's is reported).
        self.out.a_mps2 = (self.x[V] - v_before) / self.substep_s;
        Ok(self.out)
    }

    fn substep(&mut self, acc_target: f64, brake_target: f64, road: &Road) {
        let m = &self.model;
        let h = self.substep_s;
        self.throttle = m.accelerator.advance(self.throttle, acc_target);
        self.brake = m.brake_actuator.advance(self.brake, brake_target);

        let x0 = self.x;
        let v = x0[V];
        let mass = m.body.mass_kg;
        let (fz_f, fz_r) = m.axles.normal_loads(road.static_loads, self.fx_total_n);
        let fz = [fz_f, fz_r];

        // Motor (eq 3 envelope), governor, low-SOC protection. The guards are 1 far from their
        // limits; the shortcuts skip a division and give the same bits (x / d >= 2 there).
        let (_, w_m) = drivetrain::gearbox(m.gear_ratio, 0.0, x0[omega(0)]);
        let t_env = m.motor.max_torque(w_m);
        let soc_guard = if self.soc >= 0.04 {
            1.0
        } else {
            (self.soc / 0.02).min(1.0)
        };
        let speed_margin = m.top_speed_mps - v;
        let governor = if speed_margin >= 2.0 * m.governor_band_mps {
            1.0
        } else {
            (speed_margin / m.governor_band_mps).clamp(0.0, 1.0)
        };
        let t_acc = self.throttle * t_env * soc_guard * governor;

        // Brake demand (eq 6 per axle) and series regenerative blending on the front axle.
        let demand = [
            self.brake * m.brake_max_nm[0],
            self.brake * m.brake_max_nm[1],
        ];
        let t_regen = self.regen_torque(demand, w_m, t_env, fz_f);
        let t_e = t_acc - t_regen.copysign(w_m);
        let (t_g, _) = drivetrain::gearbox(m.gear_ratio, t_e, x0[omega(0)]);
        let friction_brake = m.blending.friction_nm(demand, t_regen, m.gear_ratio);
        let drive = [t_g, 0.0];

        // Tyres (eq 5) and the linearisation of wheels (eq 4), slips and body (eq 1).
        let g = m.slip.damping_gain(v);
        let sgn_v = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        let sigma = m.slip.relaxation_length_m;
        // Above the low-speed band g = 0 and the g terms are signed zeros; `over` skips their
        // divisions (0 / x is that zero for x > 0).
        let over = |num: f64, den: f64| if num == 0.0 { num } else { num / den };
        let mut lin = Linearisation::default();
        let mut fx = [0.0; 2];
        let mut stiffness = [0.0; 2];
        let mut stiff_sum = 0.0;
        for i in 0..2 {
            let wheel = &m.wheels[i];
            let r = wheel.radius_m;
            let jw = wheel.inertia_kgm2;
            let w = x0[omega(i)];
            let k = x0[kappa(i)];
            let slip_v = w * r - v;
            let (f, dfdk) = self.tyre_memo[i].force(&m.tyre, k + g * slip_v, fz[i]);
            // Past the force peak the slope is negative; the Jacobian keeps it at zero (an
            // approximate Jacobian keeps the step consistent and the matrix well conditioned).
            let kj = dfdk.max(0.0);
            fx[i] = f;
            stiffness[i] = kj;
            stiff_sum += kj * g;
            lin.axles[i] = AxleLinearisation {
                f_omega: wheel.angular_acceleration(drive[i], 0.0, f),
                f_kappa: m.slip.rate(slip_v, v, k),
                d_omega: [
                    over(-r * kj * g * r, jw),
                    -r * kj / jw,
                    over(r * kj * g, jw),
                ],
                d_kappa: [
                    m.r_over_sigma[i],
                    -v.abs() / sigma,
                    -(1.0 + sgn_v * k) / sigma,
                ],
                dv: [over(kj * g * r, mass), kj / mass],
                inertia_kgm2: jw,
                friction_max_nm: friction_brake[i] + m.body.rolling_force(fz[i]) * r,
            };
        }
        let (f_v, forces) = m.body.acceleration(fx[0] + fx[1], v, road.wind, road.sin);
        lin.f_v = f_v;
        lin.dv_v = -(stiff_sum + forces.daero_dv) / mass;

        let applied = integrate::step(&mut self.x, &lin, h);

        // Battery (eq 3 -> eq 7).
        let eta = m.motor.efficiency(t_e, w_m);
        let p_motor = motor::electrical_power(t_e, w_m, eta);
        let aux_w = m.aux_power_w;
        let b = m.battery.step(self.soc, p_motor + aux_w, h);
        let (i_b, u_b) = (b.current_a, b.voltage_v);
        self.soc = b.soc;

        if self.ledger {
            let mech = MechFlows {
                x0,
                lin: &lin,
                applied,
                fx,
                stiffness,
                slip_gain: g,
                drive,
                friction_brake,
                aero_n: forces.aero_n,
                daero_dv: forces.daero_dv,
                grade_n: forces.grade_n,
            };
            let mut flows = self.mechanical_flows(&mech);
            flows.h_s = h;
            flows.ocv_v = b.ocv_v;
            flows.resistance_ohm = b.resistance_ohm;
            flows.terminal_v = u_b;
            flows.current_a = i_b;
            flows.aux_w = aux_w;
            flows.motor_electrical_w = p_motor;
            flows.motor_shaft_w = t_e * w_m;
            self.out.energy.add(&flows);
        }

        self.fx_total_n = fx[0] + fx[1];
        self.tyres = TyreForces { fx_n: fx, fz_n: fz };
        self.substeps += 1;
        let v1 = self.x[V];
        let o = &mut self.out;
        o.t_s = self.substeps as f64 * h;
        o.v_mps = v1;
        o.wheel_speed_radps = self.x[omega(0)];
        o.x_m += v1 * h;
        o.soc = self.soc;
        o.battery_current_a = i_b;
        o.battery_voltage_v = u_b;
        o.motor_torque_nm = t_e;
        o.brake_torque_nm = friction_brake[0] + friction_brake[1];
        o.throttle_pct = 100.0 * self.throttle;
        o.brake_pct = 100.0 * self.brake;
        o.battery_energy_j += u_b * i_b * h;
        o.battery_power_w = u_b * i_b;
    }

    /// Regenerative torque magnitude at the motor shaft for the brake `demand` (per axle, at
    /// the wheels): the blending's request within the motor envelope `t_env`, faded out at low
    /// speed, and within the battery's charge-power limit (tapering near full charge).
    fn regen_torque(&self, demand: [f64; 2], w_m: f64, t_env: f64, fz_front_n: f64) -> f64 {
        let m = &self.model;
        if demand[0] <= 0.0 || w_m == 0.0 {
            return 0.0;
        }
        let r = m.wheels[0].radius_m;
        let wheel_v = (self.x[omega(0)] * r).abs();
        let lo = m.regen_fade_mps / 3.0;
        let fade = ((wheel_v - lo) / (m.regen_fade_mps - lo)).clamp(0.0, 1.0);
        let adhesion = REGEN_ADHESION_USE * m.tyre.d * fz_front_n * r;
        let request = m.blending.regen_request_nm(demand, adhesion, m.gear_ratio);
        let mut t = request.min(t_env) * fade;
        if t > 0.0 {
            let eta = m.motor.efficiency(t, w_m);
            let p_lim = m.charge_power_max_w * ((1.0 - self.soc) / 0.03).clamp(0.0, 1.0);
            if t * w_m.abs() * eta > p_lim {
                t = p_lim / (w_m.abs() * eta);
            }
        }
        t
    }

    /// Kinetic energy of the body and the rotating parts (wheels, motor rotor through the gear).
    fn kinetic_energy_j(&self) -> f64 {
        let m = &self.model;
        let (v, wf, wr) = (self.x[V], self.x[omega(0)], self.x[omega(1)]);
        0.5 * (m.body.mass_kg * v * v
            + m.wheels[0].inertia_kgm2 * wf * wf
            + m.wheels[1].inertia_kgm2 * wr * wr)
    }

    /// The mechanical power flows of the substep just integrated (`self.x` is the new state),
    /// with the step's own effective forces: the linearly implicit step satisfies
    /// dx/h = f(x0) + J dx, so the tyre force it applied is F + dF/dx dx, and the flows at the
    /// mean speeds sum exactly to the change of kinetic energy.
    fn mechanical_flows(&self, s: &MechFlows) -> SubstepFlows {
        let m = &self.model;
        let x1 = self.x;
        let dx = x1 - s.x0;
        let v_mean = 0.5 * (s.x0[V] + x1[V]);
        let mut flows = SubstepFlows {
            aero_w: (s.aero_n + s.daero_dv * dx[V]) * v_mean,
            grade_w: s.grade_n * v_mean,
            kinetic_j: self.kinetic_energy_j() - self.kinetic0_j,
            ..Default::default()
        };
        for i in 0..2 {
            let r = m.wheels[i].radius_m;
            let w_mean = 0.5 * (s.x0[omega(i)] + x1[omega(i)]);
            let f_eff = s.fx[i]
                + s.stiffness[i] * (s.slip_gain * (r * dx[omega(i)] - dx[V]) + dx[kappa(i)]);
            flows.drive_w += s.drive[i] * w_mean;
            flows.slip_w += f_eff * (r * w_mean - v_mean);
            // The applied friction torque is the discs plus the rolling resistance (one
            // Coulomb torque per axle); share it in proportion to their limits.
            let limit = s.lin.axles[i].friction_max_nm;
            if limit > 0.0 {
                let p = s.applied.friction_nm[i] * w_mean;
                let brake_share = s.friction_brake[i] / limit;
                flows.brake_w += p * brake_share;
                flows.rolling_w += p * (1.0 - brake_share);
            }
        }
        flows
    }
}

/// What [`Vehicle::mechanical_flows`] needs from the substep.
struct MechFlows<'a> {
    x0: MechState,
    lin: &'a Linearisation,
    applied: StepResult,
    fx: [f64; 2],
    stiffness: [f64; 2],
    slip_gain: f64,
    drive: [f64; 2],
    friction_brake: [f64; 2],
    aero_n: f64,
    daero_dv: f64,
    grade_n: f64,
}

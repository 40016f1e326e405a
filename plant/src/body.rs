//! Vehicle body: the point-mass longitudinal dynamics of eq 1 and the axle loads.

/// The resisting forces of eq 1 that act on the body, in N, positive against forward motion.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodyForces {
    /// Aerodynamic drag F_a on the air speed relative to the car.
    pub aero_n: f64,
    /// Grade force F_g = M g sin(theta), positive uphill.
    pub grade_n: f64,
    /// d F_a / d v, for the integrator's Jacobian.
    pub daero_dv: f64,
}

/// Constants of eq 1 precomputed from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    pub mass_kg: f64,
    pub gravity_mps2: f64,
    /// 1/2 rho C_d A.
    pub half_rho_cd_a: f64,
    pub rolling_resistance: f64,
}

impl Body {
    /// eq 1: M dv/dt = F_t - F_a - F_g - F_r with F_a = 1/2 rho C_d A v_air |v_air|,
    /// F_g = M g sin(theta), F_r = M g C_r cos(theta).
    ///
    /// The air speed is `v + wind` (wind positive = head wind), and drag keeps the sign of the
    /// air speed, so a tail wind stronger than the car pushes it. `traction_n` is the sum of the
    /// tyre forces; the rolling resistance F_r is not subtracted here: it acts as a Coulomb
    /// torque C_r F_z,i R_w at each wheel ([`crate::wheel`]), whose sum over the axles is
    /// M g C_r cos(theta), so it reaches the body through the tyre forces. Modelled that way it
    /// vanishes at rest instead of pushing the car backwards, and a car at rest neither creeps
    /// nor oscillates. Returns dv/dt and the resisting forces.
    pub fn acceleration(
        &self,
        traction_n: f64,
        v_mps: f64,
        wind_mps: f64,
        sin_slope: f64,
    ) -> (f64, BodyForces) {
        let v_air = v_mps + wind_mps;
        let f = BodyForces {
            aero_n: self.half_rho_cd_a * v_air * v_air.abs(),
            grade_n: self.mass_kg * self.gravity_mps2 * sin_slope,
            daero_dv: 2.0 * self.half_rho_cd_a * v_air.abs(),
        };
        ((traction_n - f.aero_n - f.grade_n) / self.mass_kg, f)
    }

    /// Rolling resistance C_r F_z for a normal load (one axle's share of F_r).
    pub fn rolling_force(&self, normal_load_n: f64) -> f64 {
        self.rolling_resistance * normal_load_n
    }
}

/// Static axle geometry for the load transfer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axles {
    pub cg_height_m: f64,
    pub cg_to_front_m: f64,
    pub cg_to_rear_m: f64,
}

impl Axles {
    /// The parts of [`Axles::normal_loads`] that depend only on the weight component
    /// M g cos(theta) (constant while the slope is held).
    pub fn static_loads(&self, weight_normal_n: f64) -> StaticLoads {
        let l = self.cg_to_front_m + self.cg_to_rear_m;
        StaticLoads {
            weight_normal_n,
            front_n: weight_normal_n * self.cg_to_rear_m / l,
            min_n: 0.02 * weight_normal_n,
        }
    }

    /// Normal loads (front, rear) in N from the moment balance about the contact patches: the
    /// weight component M g cos(theta) split by the CG position, minus the pitch moment of the
    /// total ground force `fx_total_n` (acting at ground level against the body's inertia, drag
    /// and grade at CG height). Each load is kept >= 2 % of the weight (no wheel lift-off model).
    pub fn normal_loads(&self, w: StaticLoads, fx_total_n: f64) -> (f64, f64) {
        let l = self.cg_to_front_m + self.cg_to_rear_m;
        let transfer = fx_total_n * self.cg_height_m / l;
        let front = (w.front_n - transfer).max(w.min_n);
        let rear = (w.weight_normal_n - front).max(w.min_n);
        (w.weight_normal_n - rear, rear)
    }
}

/// The weight component M g cos(theta) and its static split ([`Axles::static_loads`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticLoads {
    pub weight_normal_n: f64,
    /// The front axle's share before the load transfer.
    pub front_n: f64,
    /// The least load an axle keeps (2 % of the weight).
    pub min_n: f64,
}

//! Wheel rotational dynamics (eq 4 with the wheel inertia).

/// One axle (two wheels lumped) as the integrator sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axle {
    /// Rotational inertia of the axle: two wheels, plus the motor rotor reflected through the
    /// gearbox (k_g^2 J_m) on the driven axle.
    pub inertia_kgm2: f64,
    pub radius_m: f64,
}

impl Axle {
    /// eq 4 with rotational dynamics: J dw/dt = T_g - T_fric - R_w F_x.
    ///
    /// The paper's eq 4 (F = T_g/b / R_w, omega_w = V / R_w) is the rigid, no-slip limit of this:
    /// in steady rolling the wheel's angular acceleration vanishes and F_x = (T_g - T_fric)/R_w,
    /// and at zero slip omega_w = V/R_w. Here the tyre force F_x comes from the slip (eq 5), and
    /// T_fric (disc brakes of eq 6 plus the rolling-resistance torque) is a Coulomb friction
    /// torque whose sign and stick/slip state the integrator resolves
    /// ([`crate::integrate`]); this function gives dw/dt for a given friction torque.
    #[inline]
    pub fn angular_acceleration(&self, drive_nm: f64, friction_nm: f64, tyre_force_n: f64) -> f64 {
        (drive_nm - friction_nm - self.radius_m * tyre_force_n) / self.inertia_kgm2
    }
}

//! Disc brakes, front and rear (eq 6).

/// eq 6: torque of one disc brake, T_b = mu P pi B_a^2 R_m N_pads / 4.
#[inline]
pub fn disc_torque(
    pad_friction: f64,
    pressure_pa: f64,
    actuator_diameter_m: f64,
    mean_radius_m: f64,
    pads: f64,
) -> f64 {
    pad_friction
        * pressure_pa
        * std::f64::consts::PI
        * actuator_diameter_m
        * actuator_diameter_m
        * mean_radius_m
        * pads
        / 4.0
}

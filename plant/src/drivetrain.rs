//! Single-ratio gearbox between motor and driven (front) wheels (eq 2).

/// eq 2: lossless gearbox, T_g = k_g T_e. Returns (wheel-side torque T_g, motor speed).
///
/// The paper prints the speed relation as omega_g = k_g omega_e; for a lossless reduction with
/// T_g = k_g T_e, power conservation (T_g omega_g = T_e omega_e) requires omega_e = k_g omega_g,
/// which is what this uses: the motor turns k_g times faster than the wheels.
#[inline]
pub fn gearbox(gear_ratio: f64, motor_torque_nm: f64, wheel_speed_radps: f64) -> (f64, f64) {
    (gear_ratio * motor_torque_nm, gear_ratio * wheel_speed_radps)
}

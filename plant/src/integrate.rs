//! The integrator of the mechanical state: linearly implicit (Rosenbrock-Euler) steps with
//! Coulomb friction resolved as stick or slip.
//!
//! # State and method
//! The stiff part of the plant is the mechanical state `x = [v, w_f, w_r, k_f, k_r]` (body
//! speed, front and rear wheel speeds, front and rear slip states). Wheel inertias are small
//! against the tyre's slip stiffness, so the wheel-slip modes have time constants far below
//! 1 ms at low speed; explicit Euler would diverge. Each substep solves
//!
//! ```text
//!     (I - h J) dx = h f(x_n),        x_{n+1} = x_n + dx
//! ```
//!
//! with J the Jacobian of f at x_n (linearly implicit Euler: first order, A-stable for the
//! linearised system, one linear solve per step, no Newton iteration). J's structure (each axle
//! couples only to itself and to v) lets the 5x5 solve be done exactly by block elimination:
//! two 2x2 solves and a scalar Schur complement, with no allocation. Slow states (actuators,
//! SOC, position, energy) are advanced by the caller, explicitly or exactly.
//!
//! # Friction
//! The disc brakes and the rolling resistance act on each axle as a Coulomb friction torque of
//! magnitude up to `friction_max_nm`. It is resolved per step like a complementarity problem:
//! a spinning wheel gets the full torque against its motion; if that would reverse the wheel
//! within the step, or the wheel is at rest, the step is re-solved with the wheel held
//! (w_{n+1} = 0) and the holding torque is accepted if it is within the friction limit, else
//! the wheel slips with the full torque in the direction of the holding torque. A braked wheel
//! therefore stops exactly and stays stopped, with no chatter.

use nalgebra::{Matrix2, SVector, Vector2};

/// Mechanical state `[v, w_f, w_r, k_f, k_r]`.
pub type MechState = SVector<f64, 5>;

/// Index of the body speed in [`MechState`].
pub const V: usize = 0;
/// Index of axle `i`'s wheel speed.
pub const fn omega(i: usize) -> usize {
    1 + i
}
/// Index of axle `i`'s slip state.
pub const fn kappa(i: usize) -> usize {
    3 + i
}

/// One axle's part of f and of its Jacobian at x_n.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxleLinearisation {
    /// d w / dt without the friction torque.
    pub f_omega: f64,
    /// d k / dt.
    pub f_kappa: f64,
    /// d f_omega / d (w, k, v).
    pub d_omega: [f64; 3],
    /// d f_kappa / d (w, k, v).
    pub d_kappa: [f64; 3],
    /// d f_v / d (w, k) of this axle.
    pub dv: [f64; 2],
    pub inertia_kgm2: f64,
    /// Magnitude limit of the Coulomb friction torque (>= 0).
    pub friction_max_nm: f64,
}

/// f and its Jacobian at x_n.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Linearisation {
    /// d v / dt.
    pub f_v: f64,
    /// d f_v / d v.
    pub dv_v: f64,
    pub axles: [AxleLinearisation; 2],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Friction torque of this value (signed, opposing motion).
    Slip(f64),
    /// Wheel held at zero speed over the step.
    Stick,
}

/// What one step applied, for the caller's outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepResult {
    /// Friction torque applied on each axle (signed, positive against forward rotation).
    pub friction_nm: [f64; 2],
}

/// Solves (I - hJ) dx = h f with the given friction modes. Returns dx.
fn solve(x: &MechState, lin: &Linearisation, modes: &[Mode; 2], h: f64) -> MechState {
    let mut rhs_v = h * lin.f_v;
    let mut s = 1.0 - h * lin.dv_v;
    let mut ys = [Vector2::zeros(); 2];
    let mut zs = [Vector2::zeros(); 2];
    for (i, a) in lin.axles.iter().enumerate() {
        let (b, c, r) = match modes[i] {
            Mode::Slip(t) => (
                Matrix2::new(
                    1.0 - h * a.d_omega[0],
                    -h * a.d_omega[1],
                    -h * a.d_kappa[0],
                    1.0 - h * a.d_kappa[1],
                ),
                Vector2::new(-h * a.d_omega[2], -h * a.d_kappa[2]),
                Vector2::new(h * (a.f_omega - t / a.inertia_kgm2), h * a.f_kappa),
            ),
            Mode::Stick => (
                Matrix2::new(1.0, 0.0, -h * a.d_kappa[0], 1.0 - h * a.d_kappa[1]),
                Vector2::new(0.0, -h * a.d_kappa[2]),
                Vector2::new(-x[omega(i)], h * a.f_kappa),
            ),
        };
        // 2x2 inverse by cofactors; det > 0 for the clamped (non-negative) tyre stiffness.
        let det = b.m11 * b.m22 - b.m12 * b.m21;
        let inv = Matrix2::new(b.m22, -b.m12, -b.m21, b.m11) / det;
        let y = inv * r;
        let z = inv * c;
        let row = Vector2::new(-h * a.dv[0], -h * a.dv[1]);
        rhs_v -= row.dot(&y);
        s -= row.dot(&z);
        ys[i] = y;
        zs[i] = z;
    }
    // The Schur complement stays near 1 + h * (damping) for a passive system; guard anyway so a
    // degenerate linearisation cannot produce a non-finite step.
    if !(s.is_finite() && s > 1e-6) {
        s = 1.0;
    }
    let dv = rhs_v / s;
    let mut dx = MechState::zeros();
    dx[V] = dv;
    for i in 0..2 {
        let d = ys[i] - zs[i] * dv;
        dx[omega(i)] = d[0];
        dx[kappa(i)] = d[1];
    }
    if let Mode::Stick = modes[0] {
        dx[omega(0)] = -x[omega(0)];
    }
    if let Mode::Stick = modes[1] {
        dx[omega(1)] = -x[omega(1)];
    }
    dx
}

/// The friction torque that holds axle `i` over the step dx (from its linearised w row).
fn holding_torque(a: &AxleLinearisation, i: usize, dx: &MechState, h: f64) -> f64 {
    let lhs = dx[omega(i)]
        - h * (a.d_omega[0] * dx[omega(i)] + a.d_omega[1] * dx[kappa(i)] + a.d_omega[2] * dx[V]);
    a.inertia_kgm2 * (a.f_omega - lhs / h)
}

/// Advances `x` by one linearly implicit step of length `h` (see the module doc).
pub fn step(x: &mut MechState, lin: &Linearisation, h: f64) -> StepResult {
    let initial = |i: usize| {
        let w = x[omega(i)];
        let fmax = lin.axles[i].friction_max_nm;
        if w != 0.0 || fmax == 0.0 {
            Mode::Slip(fmax.copysign(w))
        } else {
            Mode::Stick
        }
    };
    let mut modes = [initial(0), initial(1)];
    let mut dx = solve(x, lin, &modes, h);
    let mut torques = [0.0; 2];
    // At most one mode change per axle and direction: 4 passes always settle.
    for _ in 0..4 {
        let mut changed = false;
        for i in 0..2 {
            let a = &lin.axles[i];
            match modes[i] {
                Mode::Slip(t) => {
                    let w0 = x[omega(i)];
                    let w1 = w0 + dx[omega(i)];
                    torques[i] = t;
                    // Reversal within the step (or ending exactly at rest) under friction:
                    // try holding the wheel.
                    if t != 0.0 && w1 * t <= 0.0 {
                        modes[i] = Mode::Stick;
                        changed = true;
                    }
                }
                Mode::Stick => {
                    let t = holding_torque(a, i, &dx, h);
                    torques[i] = t;
                    if t.abs() > a.friction_max_nm {
                        let slip = a.friction_max_nm.copysign(t);
                        modes[i] = Mode::Slip(slip);
                        torques[i] = slip;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            break;
        }
        dx = solve(x, lin, &modes, h);
    }
    *x += dx;
    StepResult {
        friction_nm: torques,
    }
}

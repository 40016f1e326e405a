//! Longitudinal tyre: Pacejka magic formula (eq 5) on a relaxation-length slip state.
//!
//! # Slip formulation (finite and stable at standstill)
//! The textbook slip kappa = (omega R - v)/|v| is undefined at v = 0 and stiff at low speed. This
//! model uses the **relaxation length** formulation (Pacejka, *Tyre and Vehicle Dynamics*, ch. 7):
//! the slip is a state, the tyre carcass deflection over the relaxation length sigma,
//!
//! ```text
//!     sigma dkappa/dt = (omega R - v) - |v| kappa
//! ```
//!
//! whose steady state at speed is the textbook slip. At v = 0 it is a spring: a braked car on a
//! slope deflects the tyre a few millimetres and stays there, with no creep (a velocity floor in
//! the denominator would let it creep at a speed proportional to the floor). Because the spring
//! is undamped at v = 0, a low-speed damping term is added as in MF-Tyre (Pacejka's V_xlow): the
//! force is evaluated at `kappa + g(v) (omega R - v)`, with `g` fading out as
//! `(1 + cos(pi |v| / v_low)) / 2` and sized for a chosen damping ratio of the body-on-tyre mode.
//! The damping sits inside eq 5, so the force never exceeds the Pacejka peak D F_z.
//! The integrator treats the slip, wheel and body speeds linearly implicitly, which keeps the
//! stiff wheel-slip mode stable at 1 ms for any speed.

/// Magic formula coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagicFormula {
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub e: f64,
}

impl MagicFormula {
    /// eq 5: F_x = F_z D sin(C atan(B k - E (B k - atan(B k)))).
    ///
    /// Returns the force and its derivative d F_x / d k (for the integrator's Jacobian).
    #[inline]
    pub fn force(&self, kappa: f64, fz_n: f64) -> (f64, f64) {
        let bk = self.b * kappa;
        let atan_bk = bk.atan();
        let phi = bk - self.e * (bk - atan_bk);
        let dphi = self.b - self.e * (self.b - self.b / (1.0 + bk * bk));
        let (s, c) = (self.c * phi.atan()).sin_cos();
        let fzd = fz_n * self.d;
        (fzd * s, fzd * c * self.c * dphi / (1.0 + phi * phi))
    }

    /// Slope of eq 5 at zero slip per unit load (B C D): the longitudinal slip stiffness / F_z.
    pub fn stiffness_per_load(&self) -> f64 {
        self.b * self.c * self.d
    }
}

/// Relaxation-length slip dynamics (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipDynamics {
    pub relaxation_length_m: f64,
    /// Low-speed damping gain at standstill, in slip per (m/s) of slip velocity.
    pub damping_gain_spm: f64,
    pub low_speed_mps: f64,
}

impl SlipDynamics {
    /// d kappa / dt = ((omega R - v) - |v| kappa) / sigma.
    #[inline]
    pub fn rate(&self, slip_velocity_mps: f64, v_mps: f64, kappa: f64) -> f64 {
        (slip_velocity_mps - v_mps.abs() * kappa) / self.relaxation_length_m
    }

    /// Low-speed damping gain g(v): slip added per m/s of slip velocity.
    #[inline]
    pub fn damping_gain(&self, v_mps: f64) -> f64 {
        let a = v_mps.abs();
        if a >= self.low_speed_mps {
            0.0
        } else {
            0.5 * self.damping_gain_spm
                * (1.0 + (std::f64::consts::PI * a / self.low_speed_mps).cos())
        }
    }
}

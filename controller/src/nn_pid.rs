//! NN-PID of section III-C (eq 13 to eq 19): a 4-input, h-hidden, 3-output MLP that gives the
//! PID gains every sample and learns online by back-propagation.
//!
//! **Inputs** (error and control signals only, as the paper requires; each squashed by `tanh`
//! after a fixed normalisation so the sigmoid layer works in its sensitive range whatever the
//! speed):
//!
//! | x  | signal                                  | normalisation           |
//! |----|-----------------------------------------|-------------------------|
//! | x1 | e(k)                                    | / 5 m/s                 |
//! | x2 | (e(k) - e(k-1)) / Ts  (error rate)      | / 2 m/s^2               |
//! | x3 | (e(k) - 2 e(k-1) + e(k-2)) / Ts^2       | / 200 m/s^3             |
//! | x4 | u(k-1), the command applied last sample | / 100 %                 |
//!
//! plus a constant bias input 1 (the `n+1`-th input of eq 13), and a bias unit in the hidden
//! layer (the `n_h+1`-th of eq 13).
//!
//! **Outputs**: o_j = ReLU(Z_j) (eq 14), scaled to the gain ranges: Kp = min_p + range_p o_1,
//! Ki = min_i + range_i o_2, Kd = min_d + range_d o_3 (`gain_min`, default 0 as in the paper). The control law is the velocity-form PID of eq 9 with these
//! gains, added to the command actually applied (anti-windup, bumpless standby).
//!
//! **Learning** (eq 15 to eq 19), every sample, after u(k) is computed: E(k) = e_n(k)^2 / 2 with
//! e_n = e / 5 m/s and the command in per unit (u / 100 %), so the learning rate is
//! dimensionless ([`de_du`]); dE/du = -e_n(k) sign((y(k) - y(k-1)) (u(k) - u(k-1))) / (5 * 100),
//! du/do_j from eq 16 (times the gain range), the ReLU derivative (1 for Z >= 0, which eq 15 leaves implicit), back-propagated to the
//! hidden layer through the sigmoid derivative (eq 17, eq 18), then plain gradient descent with
//! learning rate lr (eq 19).
//!
//! **Initial weights**: uniform in [-init_weight, init_weight] from a ChaCha8 generator seeded by
//! `seed`; the output biases are then set so that at zero input the network outputs the initial
//! gains `initial`, so a run starts from a known, stable PID and adapts from there.

use crate::pid::PidMemory;
use crate::{clamp_command, ControllerError, ControllerInput, ControllerOutput, PidGains};
use nalgebra::{DMatrix, DVector, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Slope used for the ReLU's derivative below zero during back-propagation (the output itself
/// is a plain ReLU, so gains are never negative). With a zero slope a gain pushed to 0 would
/// stay there forever (a "dead" unit: no gradient flows through it); the small slope lets
/// learning raise it again when the error asks for it.
pub const RELU_LEAK: f64 = 0.01;

/// Number of network inputs (without the bias).
pub const INPUTS: usize = 4;
/// Input normalisations of the table above: e, de/dt, d2e/dt2, u.
pub const INPUT_SCALE: [f64; INPUTS] = [5.0, 2.0, 200.0, 100.0];

/// `[controllers.NAME] kind = "nn-pid"`. Every field is optional: what is left out takes the
/// value of [`crate::default_nn_pid`] (the paper's h = 10, lr = 0.01, and the documented gains).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NnPidSpec {
    /// Hidden units h.
    pub hidden: usize,
    /// Learning rate lr (eta of eq 19).
    pub learning_rate: f64,
    /// Seed of the initial weights.
    pub seed: u64,
    /// Half-width of the uniform initial weights.
    pub init_weight: f64,
    /// Gains at the start (the output biases are set to give them at zero input).
    pub initial: PidGains,
    /// Gain added per unit of output o_j: K_j = gain_min_j + gain_range_j o_j.
    pub gain_range: PidGains,
    /// Floor of the gains (the output at o_j = 0); 0 is the paper's plain ReLU. A floor on Ki
    /// keeps integral action: with Ki = 0 a velocity-form PID holds u constant under a constant
    /// error, so u(k) - u(k-1) = 0, the sign Jacobian is 0 and learning stops for good.
    pub gain_min: PidGains,
    /// How dy/du is approximated.
    pub jacobian: Jacobian,
}

/// The plant-Jacobian approximation dy/du of eq 16.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Jacobian {
    /// The paper's sign((y(k) - y(k-1)) (u(k) - u(k-1))) (default).
    #[default]
    Sign,
    /// +1: the sign of the plant's static gain (more pedal, more speed), known from physics
    /// and from the identification of the baseline; no sample-to-sample sign noise.
    Positive,
}

impl Default for NnPidSpec {
    fn default() -> Self {
        crate::default_nn_pid()
    }
}

impl NnPidSpec {
    pub fn validate(&self) -> Result<(), ControllerError> {
        let param = |field: &str, value: String, expected| ControllerError::Param {
            field: field.to_string(),
            value,
            expected,
        };
        if !(1..=1000).contains(&self.hidden) {
            return Err(param(
                "hidden",
                self.hidden.to_string(),
                "1 to 1000 hidden units",
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate >= 0.0) {
            return Err(param(
                "learning_rate",
                self.learning_rate.to_string(),
                "a finite learning rate >= 0",
            ));
        }
        if !(self.init_weight.is_finite() && self.init_weight >= 0.0) {
            return Err(param(
                "init_weight",
                self.init_weight.to_string(),
                "a finite number >= 0",
            ));
        }
        self.initial.validate("initial.")?;
        self.gain_range.validate("gain_range.")?;
        self.gain_min.validate("gain_min.")?;
        for (name, lo, init) in [
            ("kp", self.gain_min.kp, self.initial.kp),
            ("ki", self.gain_min.ki, self.initial.ki),
            ("kd", self.gain_min.kd, self.initial.kd),
        ] {
            if init < lo {
                return Err(param(
                    &format!("initial.{name}"),
                    init.to_string(),
                    "an initial gain >= gain_min",
                ));
            }
        }
        for (name, r) in [
            ("kp", self.gain_range.kp),
            ("ki", self.gain_range.ki),
            ("kd", self.gain_range.kd),
        ] {
            if r <= 0.0 {
                return Err(param(
                    &format!("gain_range.{name}"),
                    r.to_string(),
                    "a gain range > 0",
                ));
            }
        }
        Ok(())
    }
}

/// The network: eq 13 and eq 14. Weight matrices include the bias column.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// h x (INPUTS + 1): w^i of eq 13.
    pub w_in: DMatrix<f64>,
    /// 3 x (h + 1): w^h of eq 13.
    pub w_out: DMatrix<f64>,
}

/// Activations of one forward pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Forward {
    /// Inputs with the bias 1 appended.
    pub x: DVector<f64>,
    /// Hidden outputs h_j with the bias 1 appended.
    pub h: DVector<f64>,
    /// Output-layer inputs Z_j.
    pub z: SVector<f64, 3>,
    /// Network outputs o_j = ReLU(Z_j).
    pub o: SVector<f64, 3>,
}

fn sigmoid(s: f64) -> f64 {
    1.0 / (1.0 + (-s).exp())
}

impl Mlp {
    /// eq 13 and eq 14: S = w^i x, h = sigmoid(S), Z = w^h h, o = ReLU(Z).
    pub fn forward(&self, x: &[f64; INPUTS]) -> Forward {
        let xb = DVector::from_iterator(INPUTS + 1, x.iter().copied().chain([1.0]));
        let s = &self.w_in * &xb;
        let nh = s.len();
        let h = DVector::from_iterator(nh + 1, s.iter().map(|v| sigmoid(*v)).chain([1.0]));
        let zd = &self.w_out * &h;
        let z = SVector::<f64, 3>::from_iterator(zd.iter().copied());
        let o = z.map(|v| v.max(0.0));
        Forward { x: xb, h, z, o }
    }

    /// eq 15 to eq 18: gradients of E with respect to w^h and w^i, given dE/do_j (which carries
    /// the plant-Jacobian sign and du/do_j of eq 16).
    pub fn gradients(&self, f: &Forward, de_do: &SVector<f64, 3>) -> (DMatrix<f64>, DMatrix<f64>) {
        // dE/dZ_j = dE/do_j * ReLU'(Z_j), with ReLU'(Z) = 1 for Z >= 0 and RELU_LEAK below.
        let delta_out = DVector::from_fn(3, |j, _| {
            if f.z[j] >= 0.0 {
                de_do[j]
            } else {
                RELU_LEAK * de_do[j]
            }
        });
        // eq 15: dE/dw^h_ij = dE/dZ_j h_i.
        let g_out = &delta_out * f.h.transpose();
        // eq 18: dE/dh_i = sum_l dE/dZ_l w^h_il (hidden units only, not the bias unit),
        // dh/dS = h (1 - h); eq 17: dE/dw^i = dE/dh dh/dS x.
        let nh = self.w_in.nrows();
        let back = self.w_out.transpose() * &delta_out;
        let delta_hid = DVector::from_fn(nh, |i, _| back[i] * f.h[i] * (1.0 - f.h[i]));
        let g_in = &delta_hid * f.x.transpose();
        (g_out, g_in)
    }

    /// eq 19: w(k+1) = w(k) - lr dE/dw(k).
    pub fn descend(&mut self, lr: f64, g_out: &DMatrix<f64>, g_in: &DMatrix<f64>) {
        self.w_out -= g_out * lr;
        self.w_in -= g_in * lr;
    }
}

/// dE/du of the normalised loss E = (e / E_N)^2 / 2 with the command in per unit (u / 100 %):
/// -e / E_N^2 * sign(dy/du) / 100 (eq 16's first three factors). Normalising makes the learning
/// rate dimensionless, so the paper's lr values (0.01 to 0.8) adapt the gains over seconds,
/// not within a few samples.
pub fn de_du(e: f64, jac: f64) -> f64 {
    -e / (INPUT_SCALE[0] * INPUT_SCALE[0]) * jac / 100.0
}

/// The NN-PID controller.
#[derive(Debug, Clone)]
pub struct NnPid {
    spec: NnPidSpec,
    ts_s: f64,
    net: Mlp,
    range: SVector<f64, 3>,
    mem: PidMemory,
}

impl NnPid {
    pub fn new(spec: &NnPidSpec, ts_s: f64) -> Result<Self, ControllerError> {
        spec.validate()?;
        let h = spec.hidden;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let a = spec.init_weight;
        let mut draw = || {
            if a > 0.0 {
                rng.random_range(-a..=a)
            } else {
                0.0
            }
        };
        let w_in = DMatrix::from_fn(h, INPUTS + 1, |_, _| draw());
        // Output weights scaled by 1/h: at the start the gains depend little on the inputs (they
        // are the initial gains wherever the inputs are); learning builds the dependence.
        let mut w_out = DMatrix::from_fn(3, h + 1, |_, _| draw() / h as f64);
        let range =
            SVector::<f64, 3>::new(spec.gain_range.kp, spec.gain_range.ki, spec.gain_range.kd);
        let mut net = Mlp {
            w_in,
            w_out: w_out.clone(),
        };
        // Output biases: o_j(0) = initial_j / range_j.
        let f0 = net.forward(&[0.0; INPUTS]);
        let m = spec.gain_min;
        let target = [
            spec.initial.kp - m.kp,
            spec.initial.ki - m.ki,
            spec.initial.kd - m.kd,
        ];
        for j in 0..3 {
            let without_bias: f64 = (0..h).map(|i| w_out[(j, i)] * f0.h[i]).sum();
            w_out[(j, h)] = target[j] / range[j] - without_bias;
        }
        net.w_out = w_out;
        Ok(Self {
            spec: spec.clone(),
            ts_s,
            net,
            range,
            mem: PidMemory::default(),
        })
    }

    pub fn network(&self) -> &Mlp {
        &self.net
    }

    /// The four inputs at sample k (see the module docs).
    pub fn inputs(&self, e: f64, u_prev_pct: f64) -> [f64; INPUTS] {
        let ts = self.ts_s;
        let raw = [
            e,
            (e - self.mem.e1) / ts,
            (e - 2.0 * self.mem.e1 + self.mem.e2) / (ts * ts),
            u_prev_pct,
        ];
        std::array::from_fn(|i| (raw[i] / INPUT_SCALE[i]).tanh())
    }

    /// K_j = gain_min_j + range_j o_j.
    fn gains_of(&self, o: &SVector<f64, 3>) -> PidGains {
        let m = self.spec.gain_min;
        PidGains {
            kp: m.kp + self.range[0] * o[0],
            ki: m.ki + self.range[1] * o[1],
            kd: m.kd + self.range[2] * o[2],
        }
    }

    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let e = input.v_ref_mps - input.v_mps;
        let x = self.inputs(e, input.u_prev_pct);
        let f = self.net.forward(&x);
        let gains = self.gains_of(&f.o);
        let y = input.v_mps;
        let du = self.mem.increment(gains, self.ts_s, e, y);
        let u = clamp_command(input.u_prev_pct + du);

        // Online learning (eq 15 to eq 19). The plant Jacobian sign uses the command change
        // this sample, u(k) - u(k-1), with u(k-1) the command actually applied.
        let dy = self.mem.y1.map_or(0.0, |y1| y - y1);
        let jac = match self.spec.jacobian {
            Jacobian::Sign => {
                let p = dy * (u - input.u_prev_pct);
                if p > 0.0 {
                    1.0
                } else if p < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            }
            Jacobian::Positive => 1.0,
        };
        if jac != 0.0 && self.spec.learning_rate > 0.0 {
            let de_do = self.de_do(e, y, jac);
            let (g_out, g_in) = self.net.gradients(&f, &de_do);
            if g_out.iter().chain(g_in.iter()).all(|g| g.is_finite()) {
                self.net.descend(self.spec.learning_rate, &g_out, &g_in);
            }
        }

        self.mem.push(e, y);
        ControllerOutput {
            u_pct: u,
            kp: gains.kp,
            ki: gains.ki,
            kd: gains.kd,
        }
    }

    /// dE/do_j = dE/de de/dy dy/du du/dK_j dK_j/do_j (eq 15, 16) with the normalised loss and
    /// command: = de_du(e, jac) du/dK_j range_j.
    fn de_do(&self, e: f64, y: f64, jac: f64) -> SVector<f64, 3> {
        let dk = SVector::<f64, 3>::from(self.mem.regressors(self.ts_s, e, y));
        dk.component_mul(&self.range) * de_du(e, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> NnPidSpec {
        NnPidSpec {
            hidden: 6,
            learning_rate: 0.01,
            seed: 3,
            init_weight: 0.5,
            initial: PidGains {
                kp: 30.0,
                ki: 5.0,
                kd: 0.5,
            },
            gain_range: PidGains {
                kp: 100.0,
                ki: 20.0,
                kd: 5.0,
            },
            jacobian: Jacobian::Sign,
            gain_min: PidGains::default(),
        }
    }

    #[test]
    fn starts_from_the_initial_gains_and_is_seeded() {
        let c = NnPid::new(&spec(), 0.01).unwrap();
        let f = c.net.forward(&[0.0; INPUTS]);
        let g = c.gains_of(&f.o);
        assert!(
            (g.kp - 30.0).abs() < 1e-9 && (g.ki - 5.0).abs() < 1e-9 && (g.kd - 0.5).abs() < 1e-9
        );
        let again = NnPid::new(&spec(), 0.01).unwrap();
        assert_eq!(c.net, again.net);
        let other = NnPid::new(&NnPidSpec { seed: 4, ..spec() }, 0.01).unwrap();
        assert_ne!(c.net, other.net);
    }

    /// The back-propagated gradient (eq 15 to eq 18) equals central finite differences of
    /// L(w) = dE/du * u(w), the loss linearised in u with the same Jacobian sign.
    #[test]
    fn gradient_matches_finite_differences() {
        let mut c = NnPid::new(&spec(), 0.01).unwrap();
        c.mem = PidMemory {
            e1: 0.19,
            e2: 0.18,
            y1: Some(9.81),
            y2: Some(9.79),
        };
        let (e, y, u_prev, jac) = (0.2, 9.8, 35.0, -1.0);
        let x = c.inputs(e, u_prev);
        let f = c.net.forward(&x);
        assert!(
            f.z.iter().all(|z| *z > 0.05),
            "stay away from the ReLU kink: {:?}",
            f.z
        );
        let (g_out, g_in) = c.net.gradients(&f, &c.de_do(e, y, jac));
        let loss = |net: &Mlp| {
            let o = net.forward(&x).o;
            let g = c.gains_of(&o);
            de_du(e, jac) * (u_prev + c.mem.increment(g, c.ts_s, e, y))
        };
        let eps = 1e-6;
        let check = |analytic: &DMatrix<f64>, which: usize| {
            for r in 0..analytic.nrows() {
                for col in 0..analytic.ncols() {
                    let mut plus = c.net.clone();
                    let mut minus = c.net.clone();
                    let (p, m) = if which == 0 {
                        (&mut plus.w_out, &mut minus.w_out)
                    } else {
                        (&mut plus.w_in, &mut minus.w_in)
                    };
                    p[(r, col)] += eps;
                    m[(r, col)] -= eps;
                    let fd = (loss(&plus) - loss(&minus)) / (2.0 * eps);
                    let a = analytic[(r, col)];
                    assert!(
                        (fd - a).abs() <= 1e-6 * (1.0 + a.abs()),
                        "layer {which} ({r},{col}): analytic {a} vs fd {fd}"
                    );
                }
            }
        };
        check(&g_out, 0);
        check(&g_in, 1);
        assert!(
            g_in.iter().any(|g| g.abs() > 1e-6),
            "hidden gradient must not vanish"
        );
    }

    #[test]
    fn a_descent_step_lowers_the_linearised_loss() {
        let mut c = NnPid::new(&spec(), 0.01).unwrap();
        c.mem.e1 = 0.9;
        let (e, y, jac) = (1.0, 0.0, 1.0);
        let x = c.inputs(e, 10.0);
        let f = c.net.forward(&x);
        let (go, gi) = c.net.gradients(&f, &c.de_do(e, y, jac));
        let du = |c: &NnPid| {
            let g = c.gains_of(&c.net.forward(&x).o);
            c.mem.increment(g, c.ts_s, e, y)
        };
        let before = du(&c);
        c.net.descend(1e-3, &go, &gi);
        // With a positive plant sign and e > 0, dE/du = -e < 0: learning must push u up.
        assert!(du(&c) > before, "{before} -> {}", du(&c));
    }

    #[test]
    fn the_known_sign_learns_where_the_paper_sign_cannot() {
        // Car held at rest (y constant) with a positive error: the paper's sign estimate is 0 so
        // nothing is learnt; with the known +1 sign the gains that raise u grow.
        let run = |jacobian| {
            let mut c = NnPid::new(
                &NnPidSpec {
                    jacobian,
                    learning_rate: 0.5,
                    ..spec()
                },
                0.01,
            )
            .unwrap();
            let mut u = 0.0;
            let mut out = ControllerOutput::default();
            for k in 0..200 {
                out = c.step(&ControllerInput {
                    step: k,
                    v_ref_mps: 2.0,
                    v_mps: 0.0,
                    u_prev_pct: u,
                    ..Default::default()
                });
                u = out.u_pct.min(50.0);
            }
            out
        };
        let sign = run(Jacobian::Sign);
        assert!((sign.ki - 5.0).abs() < 0.5, "{sign:?}");
        let known = run(Jacobian::Positive);
        assert!(known.ki > sign.ki + 0.5, "{known:?} vs {sign:?}");
    }

    #[test]
    fn zero_learning_rate_is_a_fixed_pid() {
        let c0 = NnPid::new(
            &NnPidSpec {
                learning_rate: 0.0,
                init_weight: 0.0,
                ..spec()
            },
            0.01,
        )
        .unwrap();
        let mut nn = c0;
        let mut pid = crate::Pid::new(spec().initial, 0.01).unwrap();
        let mut u = 0.0;
        for k in 0..50 {
            let input = ControllerInput {
                step: k,
                t_s: k as f64 * 0.01,
                v_ref_mps: 10.0,
                v_mps: 0.1 * k as f64,
                u_prev_pct: u,
                ..Default::default()
            };
            let a = nn.step(&input);
            let b = pid.step(&input);
            assert!((a.u_pct - b.u_pct).abs() < 1e-9, "k {k}: {a:?} vs {b:?}");
            u = a.u_pct;
        }
    }

    #[test]
    fn bad_settings_name_field_and_value() {
        let e = NnPid::new(
            &NnPidSpec {
                hidden: 0,
                ..spec()
            },
            0.01,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`hidden` = 0"), "{e}");
        let e = NnPid::new(
            &NnPidSpec {
                learning_rate: f64::NAN,
                ..spec()
            },
            0.01,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("learning_rate") && e.contains("NaN"), "{e}");
        let mut s = spec();
        s.gain_range.kd = 0.0;
        let e = NnPid::new(&s, 0.01).unwrap_err().to_string();
        assert!(e.contains("gain_range.kd"), "{e}");
    }
}

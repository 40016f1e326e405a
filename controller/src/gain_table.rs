//! The GA-PID gain table of scenario Sc3: GA-optimal gains over a grid of operating points
//! (v_ref, slope, wind), looked up at run time from the reference and the disturbance signals.
//!
//! The paper selects gains from a lookup table and names a smooth transition between gains as
//! future work; here the default is trilinear interpolation (multilinear over the three axes), so
//! the gains are a continuous, piecewise-linear function of the operating point and change
//! smoothly along a drive. Outside the grid the operating point is clamped to the grid's edge.
//! `nearest` reproduces the paper's plain lookup for comparison.

use crate::{ControllerError, PidGains};
use serde::{Deserialize, Serialize};

/// How gains between grid nodes are obtained.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    /// Trilinear interpolation between the 8 surrounding nodes (default).
    #[default]
    Linear,
    /// The gains of the nearest node (the paper's lookup table).
    Nearest,
}

/// Grid axes and gains. Node (i, j, l) = (v_ref_mps[i], slope_deg[j], wind_mps[l]) is at flat
/// index `(i * slope_deg.len() + j) * wind_mps.len() + l` of `kp`, `ki`, `kd`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainTable {
    pub v_ref_mps: Vec<f64>,
    pub slope_deg: Vec<f64>,
    pub wind_mps: Vec<f64>,
    pub kp: Vec<f64>,
    pub ki: Vec<f64>,
    pub kd: Vec<f64>,
}

impl GainTable {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.v_ref_mps.len() * self.slope_deg.len() * self.wind_mps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Flat index of node (i, j, l).
    pub fn index(&self, i: usize, j: usize, l: usize) -> usize {
        (i * self.slope_deg.len() + j) * self.wind_mps.len() + l
    }

    /// Checks axes are strictly increasing and finite and that every gain is a finite gain >= 0.
    /// Errors name the field (prefixed by `prefix`) and the value.
    pub fn validate(&self, prefix: &str) -> Result<(), ControllerError> {
        for (name, axis) in [
            ("v_ref_mps", &self.v_ref_mps),
            ("slope_deg", &self.slope_deg),
            ("wind_mps", &self.wind_mps),
        ] {
            let ok = !axis.is_empty()
                && axis.iter().all(|v| v.is_finite())
                && axis.windows(2).all(|w| w[0] < w[1]);
            if !ok {
                return Err(ControllerError::Param {
                    field: format!("{prefix}{name}"),
                    value: format!("{axis:?}"),
                    expected: "a non-empty, strictly increasing list of finite numbers",
                });
            }
        }
        for (name, g) in [("kp", &self.kp), ("ki", &self.ki), ("kd", &self.kd)] {
            if g.len() != self.len() {
                return Err(ControllerError::Param {
                    field: format!("{prefix}{name}"),
                    value: format!("{} values", g.len()),
                    expected: "one value per grid node (product of the axis lengths)",
                });
            }
            if let Some(v) = g.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(ControllerError::Param {
                    field: format!("{prefix}{name}"),
                    value: v.to_string(),
                    expected: "finite gains >= 0",
                });
            }
        }
        Ok(())
    }

    fn node(&self, n: usize) -> [f64; 3] {
        [self.kp[n], self.ki[n], self.kd[n]]
    }

    /// Gains at operating point (v_ref, slope in degrees, wind).
    pub fn gains(
        &self,
        mode: Interpolation,
        v_ref_mps: f64,
        slope_deg: f64,
        wind_mps: f64,
    ) -> PidGains {
        let bracket = [
            bracket(&self.v_ref_mps, v_ref_mps),
            bracket(&self.slope_deg, slope_deg),
            bracket(&self.wind_mps, wind_mps),
        ];
        let mut g = [0.0; 3];
        match mode {
            Interpolation::Nearest => {
                let pick = |(i, t): (usize, f64), len: usize| {
                    if t > 0.5 && i + 1 < len {
                        i + 1
                    } else {
                        i
                    }
                };
                let n = self.index(
                    pick(bracket[0], self.v_ref_mps.len()),
                    pick(bracket[1], self.slope_deg.len()),
                    pick(bracket[2], self.wind_mps.len()),
                );
                g = self.node(n);
            }
            Interpolation::Linear => {
                // Sum over the 8 corners of the cell, weight = product of 1-D hat weights.
                for corner in 0..8 {
                    let mut w = 1.0;
                    let mut idx = [0usize; 3];
                    let lens = [
                        self.v_ref_mps.len(),
                        self.slope_deg.len(),
                        self.wind_mps.len(),
                    ];
                    for d in 0..3 {
                        let (i, t) = bracket[d];
                        let upper = corner >> d & 1 == 1;
                        if upper {
                            if i + 1 >= lens[d] {
                                w = 0.0;
                                break;
                            }
                            w *= t;
                            idx[d] = i + 1;
                        } else {
                            w *= 1.0 - t;
                            idx[d] = i;
                        }
                    }
                    if w == 0.0 {
                        continue;
                    }
                    let node = self.node(self.index(idx[0], idx[1], idx[2]));
                    for k in 0..3 {
                        g[k] += w * node[k];
                    }
                }
            }
        }
        PidGains {
            kp: g[0],
            ki: g[1],
            kd: g[2],
        }
    }
}

/// Lower node index and fraction t in [0, 1] of `x` along `axis` (clamped to the axis ends).
fn bracket(axis: &[f64], x: f64) -> (usize, f64) {
    let n = axis.len();
    if n < 2 || x.is_nan() || x <= axis[0] {
        return (0, 0.0);
    }
    if x >= axis[n - 1] {
        return (n - 2, 1.0);
    }
    // First node strictly greater than x; x lies in [axis[i], axis[i + 1]).
    let upper = axis.partition_point(|a| *a <= x);
    let i = upper - 1;
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table whose gains are an affine function of the node coordinates: trilinear
    /// interpolation must reproduce an affine function exactly everywhere inside the grid.
    fn affine_table() -> (GainTable, impl Fn(f64, f64, f64) -> [f64; 3]) {
        let f =
            |v: f64, s: f64, w: f64| [30.0 + 2.0 * v + 0.5 * s + w, 1.0 + 0.1 * v, 3.0 + 0.2 * s];
        let (vs, ss, ws) = (
            vec![0.0, 10.0, 30.0],
            vec![-10.0, 0.0, 10.0],
            vec![-10.0, 15.0],
        );
        let mut t = GainTable {
            v_ref_mps: vs.clone(),
            slope_deg: ss.clone(),
            wind_mps: ws.clone(),
            kp: vec![],
            ki: vec![],
            kd: vec![],
        };
        for v in &vs {
            for s in &ss {
                for w in &ws {
                    let g = f(*v, *s, *w);
                    t.kp.push(g[0]);
                    t.ki.push(g[1]);
                    t.kd.push(g[2]);
                }
            }
        }
        (t, f)
    }

    fn close(a: PidGains, b: [f64; 3]) -> bool {
        (a.kp - b[0]).abs() < 1e-9 && (a.ki - b[1]).abs() < 1e-9 && (a.kd - b[2]).abs() < 1e-9
    }

    #[test]
    fn exact_at_nodes_and_linear_between() {
        let (t, f) = affine_table();
        t.validate("").unwrap();
        for mode in [Interpolation::Linear, Interpolation::Nearest] {
            for v in &t.v_ref_mps {
                for s in &t.slope_deg {
                    for w in &t.wind_mps {
                        assert!(close(t.gains(mode, *v, *s, *w), f(*v, *s, *w)));
                    }
                }
            }
        }
        for (v, s, w) in [(5.0, -3.0, 0.0), (21.7, 9.9, -9.0), (0.1, 0.0, 14.9)] {
            let g = t.gains(Interpolation::Linear, v, s, w);
            assert!(close(g, f(v, s, w)), "{v} {s} {w}: {g:?}");
        }
    }

    #[test]
    fn a_product_term_is_interpolated_by_its_hat_weights() {
        // One non-zero node: the interpolant is the product of 1-D hat functions.
        let mut t = GainTable {
            v_ref_mps: vec![0.0, 10.0],
            slope_deg: vec![0.0, 2.0],
            wind_mps: vec![0.0, 4.0],
            kp: vec![0.0; 8],
            ki: vec![0.0; 8],
            kd: vec![0.0; 8],
        };
        let n = t.index(1, 1, 1);
        t.kp[n] = 8.0;
        let g = t.gains(Interpolation::Linear, 2.5, 1.0, 1.0);
        assert!((g.kp - 8.0 * 0.25 * 0.5 * 0.25).abs() < 1e-12, "{g:?}");
        // Nearest picks the closest node along every axis.
        assert_eq!(t.gains(Interpolation::Nearest, 6.0, 1.5, 3.0).kp, 8.0);
        assert_eq!(t.gains(Interpolation::Nearest, 6.0, 0.5, 3.0).kp, 0.0);
    }

    #[test]
    fn clamps_outside_the_grid_and_is_continuous() {
        let (t, f) = affine_table();
        assert!(close(
            t.gains(Interpolation::Linear, 40.0, 20.0, -30.0),
            f(30.0, 10.0, -10.0)
        ));
        assert!(close(
            t.gains(Interpolation::Linear, -5.0, -20.0, 99.0),
            f(0.0, -10.0, 15.0)
        ));
        // Continuity across a node: left and right limits agree.
        let a = t.gains(Interpolation::Linear, 10.0 - 1e-9, 0.0, 0.0);
        let b = t.gains(Interpolation::Linear, 10.0 + 1e-9, 0.0, 0.0);
        assert!((a.kp - b.kp).abs() < 1e-6);
    }

    #[test]
    fn validation_names_field_and_value() {
        let (mut t, _) = affine_table();
        t.slope_deg = vec![0.0, 0.0, 1.0];
        let e = t.validate("table.").unwrap_err().to_string();
        assert!(e.contains("table.slope_deg"), "{e}");
        let (mut t, _) = affine_table();
        t.kd[3] = -1.0;
        let e = t.validate("table.").unwrap_err().to_string();
        assert!(e.contains("table.kd") && e.contains("-1"), "{e}");
        let (mut t, _) = affine_table();
        t.ki.pop();
        assert!(t.validate("").is_err());
    }
}

//! Scalar signals of time: constants, piecewise-linear profiles, seeded gusts, and sums of these.

use crate::gusts::{GustSpec, Gusts};
use crate::DisturbanceError;
use serde::{Deserialize, Serialize};

/// One term of a signal as written in a scenario (`[[wind_mps]]`, `[[slope_deg]]`): the unit is
/// the unit of the table it appears in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SignalSpec {
    /// A constant value.
    Constant { value: f64 },
    /// Piecewise-linear through `points = [[t_s, value], ...]`, held constant outside them.
    Points { points: Vec<[f64; 2]> },
    /// Seeded random (1 - cos) gusts.
    Gusts(GustSpec),
}

/// A realised term: gusts are drawn once from their seed, so evaluation is a pure function of t.
#[derive(Debug, Clone, PartialEq)]
enum Term {
    Constant(f64),
    Points(PiecewiseLinear),
    Gusts(Gusts),
}

/// A sum of terms, scaled by a unit conversion factor (degrees to radians for slope).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Signal {
    terms: Vec<Term>,
    scale: f64,
}

impl Signal {
    /// Builds the signal from its terms; `field` names it in errors (`wind_mps[1].points`),
    /// `horizon_s` bounds gust generation, `scale` converts file units to SI.
    pub fn new(
        specs: &[SignalSpec],
        field: &str,
        horizon_s: f64,
        scale: f64,
    ) -> Result<Self, DisturbanceError> {
        let mut terms = Vec::with_capacity(specs.len());
        for (i, spec) in specs.iter().enumerate() {
            let name = format!("{field}[{i}]");
            terms.push(match spec {
                SignalSpec::Constant { value } => {
                    finite(&format!("{name}.value"), *value)?;
                    Term::Constant(*value)
                }
                SignalSpec::Points { points } => {
                    Term::Points(PiecewiseLinear::new(points, &format!("{name}.points"))?)
                }
                SignalSpec::Gusts(g) => Term::Gusts(Gusts::new(g, &name, horizon_s)?),
            });
        }
        Ok(Self { terms, scale })
    }

    /// The zero signal.
    pub fn zero() -> Self {
        Self {
            terms: Vec::new(),
            scale: 1.0,
        }
    }

    /// Value at `t_s`, in SI units.
    pub fn at(&self, t_s: f64) -> f64 {
        // fold from +0.0: an empty f64 sum is -0.0, which would print as "-0".
        let sum = self
            .terms
            .iter()
            .map(|term| match term {
                Term::Constant(v) => *v,
                Term::Points(p) => p.at(t_s),
                Term::Gusts(g) => g.at(t_s),
            })
            .fold(0.0, |a, b| a + b);
        sum * self.scale
    }

    /// Largest |value| the signal can reach, in SI units (for range checks).
    pub fn bound(&self) -> f64 {
        let sum: f64 = self
            .terms
            .iter()
            .map(|term| match term {
                Term::Constant(v) => v.abs(),
                Term::Points(p) => p.values().fold(0.0_f64, |m, v| m.max(v.abs())),
                Term::Gusts(g) => g.bound(),
            })
            .sum();
        sum * self.scale
    }
}

pub(crate) fn finite(field: &str, value: f64) -> Result<f64, DisturbanceError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DisturbanceError::Value {
            field: field.to_string(),
            value: value.to_string(),
            expected: "a finite number",
        })
    }
}

/// Piecewise-linear interpolation through points with strictly increasing times, held constant
/// before the first and after the last point.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseLinear {
    t_s: Vec<f64>,
    v: Vec<f64>,
}

impl PiecewiseLinear {
    pub fn new(points: &[[f64; 2]], field: &str) -> Result<Self, DisturbanceError> {
        if points.is_empty() {
            return Err(DisturbanceError::Value {
                field: field.to_string(),
                value: "[]".into(),
                expected: "at least one [t_s, value] point",
            });
        }
        for (i, w) in points.windows(2).enumerate() {
            if w[1][0] <= w[0][0] {
                return Err(DisturbanceError::Value {
                    field: format!("{field}[{}][0]", i + 1),
                    value: w[1][0].to_string(),
                    expected: "times strictly increasing",
                });
            }
        }
        for (i, p) in points.iter().enumerate() {
            finite(&format!("{field}[{i}][0]"), p[0])?;
            finite(&format!("{field}[{i}][1]"), p[1])?;
        }
        Ok(Self {
            t_s: points.iter().map(|p| p[0]).collect(),
            v: points.iter().map(|p| p[1]).collect(),
        })
    }

    pub fn at(&self, t_s: f64) -> f64 {
        let n = self.t_s.len();
        if t_s <= self.t_s[0] {
            return self.v[0];
        }
        if t_s >= self.t_s[n - 1] {
            return self.v[n - 1];
        }
        // First index with t > t_s; the segment is [i-1, i].
        let i = self.t_s.partition_point(|&t| t <= t_s);
        let (t0, t1) = (self.t_s[i - 1], self.t_s[i]);
        let (v0, v1) = (self.v[i - 1], self.v[i]);
        v0 + (v1 - v0) * (t_s - t0) / (t1 - t0)
    }

    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.v.iter().copied()
    }

    pub fn end_s(&self) -> f64 {
        *self.t_s.last().expect("non-empty by construction")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piecewise_linear_interpolates_and_holds() {
        let p = PiecewiseLinear::new(&[[0.0, 0.0], [10.0, 5.0], [20.0, 5.0]], "p").unwrap();
        assert_eq!(p.at(-1.0), 0.0);
        assert_eq!(p.at(5.0), 2.5);
        assert_eq!(p.at(15.0), 5.0);
        assert_eq!(p.at(99.0), 5.0);
    }

    #[test]
    fn non_increasing_times_name_the_point() {
        let err =
            PiecewiseLinear::new(&[[0.0, 0.0], [0.0, 1.0]], "wind_mps[0].points").unwrap_err();
        assert!(
            err.to_string().contains("wind_mps[0].points[1][0]"),
            "{err}"
        );
    }

    #[test]
    fn terms_sum_and_scale() {
        let specs = [
            SignalSpec::Constant { value: 2.0 },
            SignalSpec::Points {
                points: vec![[0.0, 0.0], [10.0, 10.0]],
            },
        ];
        let s = Signal::new(&specs, "slope_deg", 10.0, 0.5).unwrap();
        assert_eq!(s.at(5.0), (2.0 + 5.0) * 0.5);
        assert_eq!(s.bound(), (2.0 + 10.0) * 0.5);
    }
}

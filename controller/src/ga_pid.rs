//! GA-PID: the PID of eq 9 with gains found by the GA (section III-B): fixed gains from a `tune`
//! result (scenarios Sc1, Sc2), or gains scheduled over (v_ref, slope, wind) from a `tune-table`
//! gain table (Sc3), which is why this controller reads the disturbance signals.

use crate::gain_table::{GainTable, Interpolation};
use crate::pid::PidMemory;
use crate::{clamp_command, ControllerError, ControllerInput, ControllerOutput, PidGains};
use serde::{Deserialize, Serialize};

/// `[controllers.NAME] kind = "ga-pid"`: exactly one source of gains.
///
/// `gains = "gains/sc2.json"` (a `tune` result) or `table = "gain-table.json"` (a `tune-table`
/// result), paths relative to the scenario file. The supervisor reads the file when it loads the
/// scenario and inlines its data into `fixed` / `table_data`, so the spec an ECU receives is
/// self-contained and controller processes do no file I/O. Both may also be written inline.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaPidSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<String>,
    /// How the table is read between nodes (`linear`, the default, or `nearest`).
    #[serde(default)]
    pub interpolation: Interpolation,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed: Option<PidGains>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_data: Option<GainTable>,
}

#[derive(Debug, Clone)]
enum Source {
    Fixed(PidGains),
    Table(Box<GainTable>, Interpolation),
}

/// The GA-PID controller.
#[derive(Debug, Clone)]
pub struct GaPid {
    source: Source,
    ts_s: f64,
    mem: PidMemory,
}

impl GaPid {
    pub fn new(spec: &GaPidSpec, ts_s: f64) -> Result<Self, ControllerError> {
        let source = match (&spec.fixed, &spec.table_data) {
            (Some(_), Some(_)) => {
                return Err(ControllerError::Param {
                    field: "table".into(),
                    value: format!("{:?}", spec.table.as_deref().unwrap_or("(inline)")),
                    expected: "either fixed gains (`gains`) or a gain table (`table`), not both",
                })
            }
            (Some(g), None) => {
                g.validate("fixed.")?;
                Source::Fixed(*g)
            }
            (None, Some(t)) => {
                t.validate("table_data.")?;
                Source::Table(Box::new(t.clone()), spec.interpolation)
            }
            (None, None) => {
                return Err(ControllerError::Param {
                    field: "gains".into(),
                    value: "(missing, and no `table` either)".into(),
                    expected: "a GA result file (`gains = \"gains/sc2.json\"`) or a gain table (`table = \"gain-table.json\"`)",
                })
            }
        };
        Ok(Self {
            source,
            ts_s,
            mem: PidMemory::default(),
        })
    }

    /// The gains in force at this input.
    pub fn gains(&self, input: &ControllerInput) -> PidGains {
        match &self.source {
            Source::Fixed(g) => *g,
            Source::Table(t, mode) => t.gains(
                *mode,
                input.v_ref_mps,
                input.slope_rad.to_degrees(),
                input.wind_mps,
            ),
        }
    }

    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let g = self.gains(input);
        let e = input.v_ref_mps - input.v_mps;
        let du = self.mem.increment(g, self.ts_s, e, input.v_mps);
        self.mem.push(e, input.v_mps);
        ControllerOutput {
            u_pct: clamp_command(input.u_prev_pct + du),
            kp: g.kp,
            ki: g.ki,
            kd: g.kd,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> GainTable {
        GainTable {
            v_ref_mps: vec![0.0, 20.0],
            slope_deg: vec![0.0],
            wind_mps: vec![0.0],
            kp: vec![10.0, 30.0],
            ki: vec![1.0, 3.0],
            kd: vec![0.0, 0.0],
        }
    }

    #[test]
    fn table_gains_follow_the_operating_point() {
        let c = GaPid::new(
            &GaPidSpec {
                table_data: Some(table()),
                ..Default::default()
            },
            0.01,
        )
        .unwrap();
        let at = |v| {
            c.gains(&ControllerInput {
                v_ref_mps: v,
                ..Default::default()
            })
        };
        assert_eq!(at(0.0).kp, 10.0);
        assert!((at(5.0).kp - 15.0).abs() < 1e-12);
        assert_eq!(at(25.0).kp, 30.0);
    }

    #[test]
    fn slope_is_read_in_degrees_and_wind_in_mps() {
        let t = GainTable {
            v_ref_mps: vec![0.0],
            slope_deg: vec![0.0, 10.0],
            wind_mps: vec![-10.0, 10.0],
            kp: vec![0.0, 20.0, 100.0, 120.0],
            ki: vec![0.0; 4],
            kd: vec![0.0; 4],
        };
        let c = GaPid::new(
            &GaPidSpec {
                table_data: Some(t),
                ..Default::default()
            },
            0.01,
        )
        .unwrap();
        let g = c.gains(&ControllerInput {
            slope_rad: 5f64.to_radians(),
            wind_mps: 0.0,
            ..Default::default()
        });
        // Half way along both axes: the mean of the four nodes.
        assert!((g.kp - 60.0).abs() < 1e-9, "{g:?}");
    }

    #[test]
    fn fixed_gains_behave_as_the_pid() {
        let g = PidGains {
            kp: 12.0,
            ki: 3.0,
            kd: 0.2,
        };
        let mut a = GaPid::new(
            &GaPidSpec {
                fixed: Some(g),
                ..Default::default()
            },
            0.01,
        )
        .unwrap();
        let mut b = crate::Pid::new(g, 0.01).unwrap();
        for k in 0..20 {
            let i = ControllerInput {
                v_ref_mps: 5.0,
                v_mps: 0.2 * k as f64,
                u_prev_pct: 3.0 * k as f64,
                ..Default::default()
            };
            assert_eq!(a.step(&i), b.step(&i));
        }
    }

    #[test]
    fn sources_are_checked() {
        let e = GaPid::new(&GaPidSpec::default(), 0.01)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`gains`"), "{e}");
        let both = GaPidSpec {
            fixed: Some(PidGains::default()),
            table_data: Some(table()),
            table: Some("t.json".into()),
            ..Default::default()
        };
        let e = GaPid::new(&both, 0.01).unwrap_err().to_string();
        assert!(e.contains("`table`") && e.contains("t.json"), "{e}");
    }
}

//! Speed controllers of the paper's section III as pure cores.
//!
//! Every controller is velocity-form: it computes an increment and adds it to the command that
//! was *actually applied* over the previous sample ([`ControllerInput::u_prev_pct`]). A standby
//! controller fed the same inputs therefore takes over without a bump, and saturation never
//! winds up an integrator.

pub mod baseline;
#[cfg(feature = "ecu")]
pub mod ecu;
pub mod ga;
pub mod ga_pid;
pub mod gain_table;
pub mod metrics;
pub mod nn_pid;
pub mod pid;

pub use baseline::{BaselineSpec, Fopdt};
pub use ga_pid::{validate_derivative_filter, GaPid, GaPidSpec};
pub use gain_table::{GainTable, Interpolation};
pub use nn_pid::{NnPid, NnPidSpec};
pub use pid::{Pid, PidGains};

use serde::{Deserialize, Serialize};

/// Everything a controller may read at sample k.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerInput {
    pub step: u64,
    pub t_s: f64,
    pub v_ref_mps: f64,
    pub v_mps: f64,
    /// Disturbance signals; only the gain-table GA-PID reads them.
    pub wind_mps: f64,
    pub slope_rad: f64,
    /// Command the plant actually applied over [t_{k-1}, t_k) (whoever sent it).
    pub u_prev_pct: f64,
}

/// A controller's answer at sample k.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerOutput {
    /// Command in percent of full pedal, in [-100, 100]: >= 0 accelerator, < 0 brake.
    pub u_pct: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("controller parameter `{field}` = {value}: expected {expected}")]
    Param {
        field: String,
        value: String,
        expected: &'static str,
    },
    /// `message` starts with the file's path.
    #[error("controller parameter `{field}` = {message}")]
    File { field: String, message: String },
}

/// A controller as configured in a scenario (`[controllers.NAME]`), tagged by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// Fixed-gain discrete PID (eq 9).
    Pid(PidGains),
    /// PID with GA-optimal gains, fixed (Sc1, Sc2) or scheduled from a gain table (Sc3).
    GaPid(GaPidSpec),
    /// PID whose gains an online-learning MLP sets every sample (eq 13 to eq 19).
    NnPid(NnPidSpec),
    /// PI tuned by the SIMC rule from an identified FOPDT model of the plant.
    Baseline(BaselineSpec),
    /// A co-simulation FMU (FMI 2.0 or 3.0), stepped once per sample by its own ECU process
    /// (the `fmu-host` crate); there is no in-process core for it.
    Fmu(fmu_ref::FmuRef),
}

/// The shipped GA and identification results the presets below are built from (compiled in, so
/// `run --controller ga-pid` works from any directory; cargo rebuilds when they change).
const SHIPPED_SC1: &str = include_str!("../../scenarios/gains/sc1.json");
const SHIPPED_SC2: &str = include_str!("../../scenarios/gains/sc2.json");
const SHIPPED_SC2_SMOOTH: &str = include_str!("../../scenarios/gains/sc2-smooth.json");
const SHIPPED_SC2_ROBUST: &str = include_str!("../../scenarios/gains/sc2-robust.json");
const SHIPPED_TABLE: &str = include_str!("../../scenarios/gain-table.json");
const SHIPPED_FOPDT: &str = include_str!("../../scenarios/gains/fopdt.json");

/// The part of a `tune` result file a GA-PID reads.
#[derive(Deserialize)]
struct GainsFile {
    kp: f64,
    ki: f64,
    kd: f64,
    /// Tuned with a D filter in the loop (`tune --derivative-filter-s`); absent = unfiltered.
    #[serde(default)]
    derivative_filter_s: f64,
}

/// The part of a `tune-table` result file a GA-PID reads.
#[derive(Deserialize)]
struct TableFile {
    table: GainTable,
    #[serde(default)]
    settings: TableFileSettings,
}

#[derive(Deserialize, Default)]
struct TableFileSettings {
    /// Tuned with a D filter in the loop (`tune-table --derivative-filter-s`); absent = unfiltered.
    #[serde(default)]
    derivative_filter_s: f64,
}

/// The part of an `identify` result file the baseline reads.
#[derive(Deserialize)]
struct FopdtFile {
    fit: Fopdt,
}

/// Largest gains, table or model file a scenario may name.
pub const MAX_DATA_FILE_BYTES: u64 = 16 << 20;

/// The gains of a `tune` result and the D-filter time constant it was tuned with (0 = none).
fn parse_gains(text: &str) -> Result<(PidGains, f64), String> {
    let f: GainsFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let g = PidGains {
        kp: f.kp,
        ki: f.ki,
        kd: f.kd,
    };
    // Checked here so the error names the file's own keys, not the spec's internal `fixed.kp`.
    g.validate("").map_err(|e| e.to_string())?;
    validate_derivative_filter("derivative_filter_s", f.derivative_filter_s)
        .map_err(|e| e.to_string())?;
    Ok((g, f.derivative_filter_s))
}

/// The table of a `tune-table` result and the D-filter time constant it was tuned with.
fn parse_table(text: &str) -> Result<(GainTable, f64), String> {
    let f: TableFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let filter_s = f.settings.derivative_filter_s;
    validate_derivative_filter("settings.derivative_filter_s", filter_s)
        .map_err(|e| e.to_string())?;
    Ok((f.table, filter_s))
}

fn parse_fopdt(text: &str) -> Result<Fopdt, String> {
    serde_json::from_str::<FopdtFile>(text)
        .map(|f| f.fit)
        .map_err(|e| e.to_string())
}

/// Default NN-PID of `run --controller nn-pid`: the paper's best setting h = 10, lr = 0.01 with
/// the paper's sign Jacobian. Initial gains Kp = 300, Ki = 150, Kd = 20 (the region the GA finds,
/// rounded down: "optimised initial weights"), gain = floor + range * o with range = the
/// initial gains and a floor of a tenth of them (see [`NnPidSpec::gain_min`]).
pub fn default_nn_pid() -> NnPidSpec {
    NnPidSpec {
        hidden: 10,
        learning_rate: 0.01,
        seed: 1,
        init_weight: 0.5,
        initial: PidGains {
            kp: 300.0,
            ki: 150.0,
            kd: 20.0,
        },
        gain_range: PidGains {
            kp: 300.0,
            ki: 150.0,
            kd: 20.0,
        },
        jacobian: nn_pid::Jacobian::Sign,
        gain_min: PidGains {
            kp: 30.0,
            ki: 15.0,
            kd: 0.0,
        },
    }
}

impl ControllerSpec {
    /// Names `run --controller NAME` accepts: the kinds, and presets of the shipped results
    /// (`ga-pid` = `ga-pid-sc2`; `-smooth` and `-robust` are tuned on Sc2 with the `effort` and
    /// `robust` GA objectives; `nn-pid-plus` is `nn-pid` with the known +1 plant sign).
    pub const KINDS: &'static [&'static str] = &[
        "pid",
        "ga-pid",
        "ga-pid-sc1",
        "ga-pid-sc2",
        "ga-pid-sc3",
        "ga-pid-smooth",
        "ga-pid-robust",
        "nn-pid",
        "nn-pid-plus",
        "baseline",
    ];

    /// The controller of `kind` with its documented defaults.
    pub fn default_of_kind(kind: &str) -> Option<Self> {
        let fixed = |text: &str, path: &str| {
            parse_gains(text).ok().map(|(g, filter_s)| {
                ControllerSpec::GaPid(GaPidSpec {
                    gains: Some(format!("(built in) scenarios/{path}")),
                    fixed: Some(g),
                    derivative_filter_s: filter_s,
                    ..Default::default()
                })
            })
        };
        match kind {
            "pid" => Some(ControllerSpec::Pid(PidGains {
                kp: 20.0,
                ki: 2.0,
                kd: 0.0,
            })),
            "ga-pid" | "ga-pid-sc2" => fixed(SHIPPED_SC2, "gains/sc2.json"),
            "ga-pid-sc1" => fixed(SHIPPED_SC1, "gains/sc1.json"),
            "ga-pid-smooth" => fixed(SHIPPED_SC2_SMOOTH, "gains/sc2-smooth.json"),
            "ga-pid-robust" => fixed(SHIPPED_SC2_ROBUST, "gains/sc2-robust.json"),
            "ga-pid-sc3" => parse_table(SHIPPED_TABLE).ok().map(|(t, filter_s)| {
                ControllerSpec::GaPid(GaPidSpec {
                    table: Some("(built in) scenarios/gain-table.json".into()),
                    table_data: Some(t),
                    derivative_filter_s: filter_s,
                    ..Default::default()
                })
            }),
            "nn-pid" => Some(ControllerSpec::NnPid(default_nn_pid())),
            "nn-pid-plus" => Some(ControllerSpec::NnPid(NnPidSpec {
                jacobian: nn_pid::Jacobian::Positive,
                ..default_nn_pid()
            })),
            "baseline" => parse_fopdt(SHIPPED_FOPDT).ok().map(|fit| {
                ControllerSpec::Baseline(BaselineSpec {
                    model: Some("(built in) scenarios/gains/fopdt.json".into()),
                    fit: Some(fit),
                    tau_c_s: None,
                })
            }),
            _ => None,
        }
    }

    /// Makes file paths in the spec absolute, relative to the scenario's directory `base`, and
    /// inlines the data they hold, so the spec is self-contained (it is sent to controller ECUs
    /// as JSON; they do no file I/O). This is the crate's only I/O, called by the supervisor
    /// when it loads a scenario. Data already inline is kept.
    pub fn resolve_paths(&mut self, base: &std::path::Path) -> Result<(), ControllerError> {
        fn load<T>(
            field: &str,
            path: &mut String,
            base: &std::path::Path,
            parse: fn(&str) -> Result<T, String>,
        ) -> Result<T, ControllerError> {
            let full = base.join(&*path);
            let full = std::path::absolute(&full).unwrap_or(full);
            *path = full.display().to_string();
            let err = |message: String| ControllerError::File {
                field: field.to_string(),
                message: format!("\"{path}\": {message}"),
            };
            // Bounded and regular: a FIFO or /dev/zero named here must not hang or fill memory.
            let meta = std::fs::metadata(&full).map_err(|e| err(format!("cannot read: {e}")))?;
            if !meta.is_file() || meta.len() > MAX_DATA_FILE_BYTES {
                return Err(err(format!(
                    "expected a regular file of at most {MAX_DATA_FILE_BYTES} bytes"
                )));
            }
            let text =
                std::fs::read_to_string(&full).map_err(|e| err(format!("cannot read: {e}")))?;
            parse(&text).map_err(|e| err(format!("not a valid {field} file: {e}")))
        }
        match self {
            ControllerSpec::Pid(_) | ControllerSpec::NnPid(_) => {}
            ControllerSpec::Fmu(f) => {
                let full = base.join(&f.path);
                f.path = std::path::absolute(&full).unwrap_or(full);
                if !f.path.is_file() {
                    return Err(ControllerError::File {
                        field: "path".into(),
                        message: format!("\"{}\": no such FMU file", f.path.display()),
                    });
                }
            }
            ControllerSpec::GaPid(s) => {
                if let (Some(p), None) = (s.gains.as_mut(), &s.fixed) {
                    let (g, filter_s) = load("gains", p, base, parse_gains)?;
                    s.fixed = Some(g);
                    // A file tuned with a D filter runs with it unless the scenario sets its own.
                    if s.derivative_filter_s == 0.0 {
                        s.derivative_filter_s = filter_s;
                    }
                }
                if let (Some(p), None) = (s.table.as_mut(), &s.table_data) {
                    let (t, filter_s) = load("table", p, base, parse_table)?;
                    s.table_data = Some(t);
                    if s.derivative_filter_s == 0.0 {
                        s.derivative_filter_s = filter_s;
                    }
                }
            }
            ControllerSpec::Baseline(s) => {
                if let (Some(p), None) = (s.model.as_mut(), &s.fit) {
                    s.fit = Some(load("model", p, base, parse_fopdt)?);
                }
            }
        }
        Ok(())
    }
}

/// A runnable controller (static dispatch: the GA clones thousands of them).
#[derive(Debug, Clone)]
pub enum Controller {
    Pid(Pid),
    GaPid(GaPid),
    NnPid(Box<NnPid>),
}

impl Controller {
    /// Builds the controller of `spec` for sample time `ts_s`.
    pub fn new(spec: &ControllerSpec, ts_s: f64) -> Result<Self, ControllerError> {
        Ok(match spec {
            ControllerSpec::Pid(g) => Controller::Pid(Pid::new(*g, ts_s)?),
            ControllerSpec::GaPid(s) => Controller::GaPid(GaPid::new(s, ts_s)?),
            ControllerSpec::NnPid(s) => Controller::NnPid(Box::new(NnPid::new(s, ts_s)?)),
            ControllerSpec::Baseline(s) => Controller::Pid(Pid::new(s.gains()?, ts_s)?),
            ControllerSpec::Fmu(_) => {
                return Err(ControllerError::Param {
                    field: "kind".into(),
                    value: "fmu".into(),
                    expected: "a network run: an FMU controller runs only as its own ECU process",
                })
            }
        })
    }

    pub fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        match self {
            Controller::Pid(c) => c.step(input),
            Controller::GaPid(c) => c.step(input),
            Controller::NnPid(c) => c.step(input),
        }
    }
}

/// Clamps a command to the pedal range; NaN maps to 0 (coast), never through.
pub fn clamp_command(u_pct: f64) -> f64 {
    if u_pct.is_nan() {
        0.0
    } else {
        u_pct.clamp(-100.0, 100.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_a_working_default_that_survives_json() {
        for kind in ControllerSpec::KINDS {
            let spec = ControllerSpec::default_of_kind(kind)
                .unwrap_or_else(|| panic!("no default for {kind}"));
            let mut c = Controller::new(&spec, 0.01).unwrap_or_else(|e| panic!("{kind}: {e}"));
            let out = c.step(&ControllerInput {
                v_ref_mps: 10.0,
                ..Default::default()
            });
            assert!(out.u_pct > 0.0, "{kind}: {out:?}");
            // The spec an ECU receives is JSON; it must round-trip and stay self-contained.
            let json = serde_json::to_string(&spec).unwrap();
            let back: ControllerSpec = serde_json::from_str(&json).unwrap();
            assert_eq!(back, spec, "{kind}");
        }
        assert!(ControllerSpec::default_of_kind("nope").is_none());
    }

    #[test]
    fn resolve_paths_inlines_files_and_names_missing_ones() {
        let dir = std::env::temp_dir().join(format!("ctrl-resolve-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("gains")).unwrap();
        std::fs::write(
            dir.join("gains/x.json"),
            r#"{"kp": 1.5, "ki": 0.25, "kd": 0.0, "mse": 3}"#,
        )
        .unwrap();
        let mut spec = ControllerSpec::GaPid(GaPidSpec {
            gains: Some("gains/x.json".into()),
            ..Default::default()
        });
        spec.resolve_paths(&dir).unwrap();
        let ControllerSpec::GaPid(s) = &spec else {
            unreachable!()
        };
        assert_eq!(
            s.fixed,
            Some(PidGains {
                kp: 1.5,
                ki: 0.25,
                kd: 0.0
            })
        );
        assert!(std::path::Path::new(s.gains.as_ref().unwrap()).is_absolute());
        let mut missing = ControllerSpec::GaPid(GaPidSpec {
            table: Some("nope.json".into()),
            ..Default::default()
        });
        let e = missing.resolve_paths(&dir).unwrap_err().to_string();
        assert!(e.contains("`table`") && e.contains("nope.json"), "{e}");
        // A corrupted gains file is named with its own key, not the spec's `fixed.kp`.
        std::fs::write(
            dir.join("gains/bad.json"),
            r#"{"kp": -3, "ki": 0, "kd": 0}"#,
        )
        .unwrap();
        let mut bad = ControllerSpec::GaPid(GaPidSpec {
            gains: Some("gains/bad.json".into()),
            ..Default::default()
        });
        let e = bad.resolve_paths(&dir).unwrap_err().to_string();
        assert!(
            e.contains("bad.json") && e.contains("`kp` = -3") && !e.contains("fixed."),
            "{e}"
        );
        // A device is refused, not read.
        let mut dev = ControllerSpec::GaPid(GaPidSpec {
            gains: Some("/dev/zero".into()),
            ..Default::default()
        });
        let e = dev.resolve_paths(&dir).unwrap_err().to_string();
        assert!(e.contains("regular file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let e = serde_json::from_str::<ControllerSpec>(r#"{"kind":"nn-pid","hidden":4,"learning_rate":0.1,"initial":{"kp":1,"ki":0,"kd":0},"gain_range":{"kp":1,"ki":1,"kd":1},"lr":3}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lr"), "{e}");
    }
}

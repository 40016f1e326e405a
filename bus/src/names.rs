//! Service naming: `cosim/<run-id>/<signal>`, so two runs on one host never see each other.

use std::fmt;

/// A run id: 1 to 64 characters of `[A-Za-z0-9_-]`, so it is safe inside a service name and a
/// file name.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

#[derive(Debug, thiserror::Error)]
#[error("invalid run id `{0}`: use 1 to 64 characters of letters, digits, `-` and `_`")]
pub struct InvalidRunId(pub String);

impl RunId {
    pub fn new(id: &str) -> Result<Self, InvalidRunId> {
        let ok = !id.is_empty()
            && id.len() <= 64
            && id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if ok {
            Ok(Self(id.to_string()))
        } else {
            Err(InvalidRunId(id.to_string()))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The data service name of `signal` in this run.
    pub fn service(&self, signal: &str) -> String {
        format!("cosim/{}/{}", self.0, signal)
    }

    /// The event service paired with the data service of `signal`.
    pub fn event_service(&self, signal: &str) -> String {
        format!("cosim/{}/{}/event", self.0, signal)
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Signal names used in service names.
pub mod signal {
    pub const REFERENCE: &str = "reference";
    pub const DISTURBANCE: &str = "disturbance";
    pub const PLANT_OUTPUT: &str = "plant_output";
    pub const COMMAND: &str = "command";
    pub const RUN_CONTROL: &str = "run_control";
    pub const HEARTBEAT: &str = "heartbeat";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_namespaced_by_run() {
        let a = RunId::new("run-a").unwrap();
        assert_eq!(a.service(signal::COMMAND), "cosim/run-a/command");
        assert_ne!(
            a.service(signal::COMMAND),
            RunId::new("run-b").unwrap().service(signal::COMMAND)
        );
    }

    #[test]
    fn bad_run_ids_are_rejected() {
        for bad in ["", "a/b", "a b", &"x".repeat(65)] {
            assert!(RunId::new(bad).is_err(), "{bad}");
        }
    }
}

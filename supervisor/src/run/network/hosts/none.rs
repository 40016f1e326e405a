//! Without the `hosts` feature a run stays on one host: placing an ECU elsewhere is an error
//! that says how to rebuild. The same names as the feature's module, so the network code has
//! no `cfg` of its own.

use crate::run::network::launch::{EcuCommand, EcuProcess, LaunchError};
use bus::lockstep::Role;
use std::path::Path;
use std::time::{Duration, Instant};

/// See the `hosts` feature's `HostsSpec`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostsSpec {
    pub listen: Option<String>,
    pub ecus: Vec<(String, String)>,
}

#[derive(Debug, thiserror::Error)]
pub enum HostsError {
    #[error("ECUs on other hosts need the `hosts` feature: this binary was built without it (rebuild with `cargo build --release --features hosts`)")]
    NotBuilt,
}

/// No value exists: without the feature no run has other hosts.
pub enum Hosts {}

impl Hosts {
    pub fn open(
        _run: &bus::RunId,
        _spec: &HostsSpec,
        _controllers: &[String],
        _timeout: Duration,
    ) -> Result<Self, HostsError> {
        Err(HostsError::NotBuilt)
    }

    pub fn wait_connected(&self, _timeout: Duration) -> Result<(), HostsError> {
        match *self {}
    }

    pub fn is_remote(&self, _role: Role) -> bool {
        match *self {}
    }

    pub fn env_of(&self, _role: Role) -> Vec<(String, String)> {
        match *self {}
    }

    pub fn start(
        &self,
        _cmd: &EcuCommand,
        _config: &Path,
        _opts: &crate::run::network::NetworkOptions,
        _cpu: Option<usize>,
        _sched: Option<&bus::rt_sched::SchedRequest>,
    ) -> Result<EcuProcess, LaunchError> {
        match *self {}
    }

    pub fn lost(&mut self) -> Option<(String, Vec<Role>, Instant)> {
        match *self {}
    }

    pub fn stop(&self) {
        match *self {}
    }
}

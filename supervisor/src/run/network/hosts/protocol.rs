//! What the supervisor and an agent say to each other over zenoh (JSON payloads).
//!
//! | key | kind | payload |
//! |---|---|---|
//! | `cosim/agent/<host>` | liveliness token of a running agent | |
//! | `cosim/agent/<host>/start` | query | [`StartRequest`] -> [`Reply`] with the pid |
//! | `cosim/agent/<host>/signal` | query | [`SignalRequest`] -> [`Reply`] |
//! | `cosim/agent/<host>/stop` | query | [`StopRequest`] -> [`Reply`] after every ECU of the run exited |
//! | `cosim/<run>/exit/<host>` | put by the agent | [`ExitReport`] of one ECU |
//! | `cosim/<run>/supervisor` | liveliness token of the run's supervisor | |
//!
//! An agent whose run's supervisor token disappears stops that run's ECUs and cleans up.

use bus::rt_sched::SchedRequest;
use serde::{Deserialize, Serialize};

/// A host name from an agent endpoint: `tcp/10.0.0.2:7447` -> `10-0-0-2-7447`.
pub fn host_name(endpoint: &str) -> String {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    addr.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect::<String>()
        .trim_matches('-')
        .to_string()
}

/// The address part of a TCP endpoint with port 0: where a process of that host listens.
pub fn listen_on_host(endpoint: &str) -> Result<String, String> {
    let (proto, addr) = endpoint
        .split_once('/')
        .ok_or_else(|| format!("endpoint `{endpoint}`: expected tcp/ADDRESS:PORT"))?;
    let (ip, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| format!("endpoint `{endpoint}`: expected tcp/ADDRESS:PORT"))?;
    if proto != "tcp" || ip.is_empty() || port.parse::<u16>().is_err() {
        return Err(format!("endpoint `{endpoint}`: expected tcp/ADDRESS:PORT"));
    }
    Ok(format!("tcp/{ip}:0"))
}

pub fn agent_key(host: &str, what: &str) -> String {
    match what {
        "" => format!("cosim/agent/{host}"),
        w => format!("cosim/agent/{host}/{w}"),
    }
}

/// This binary's build: the package version and, when built from a git checkout, the commit.
pub fn build_id() -> String {
    let version = env!("CARGO_PKG_VERSION");
    match option_env!("COSIM_GIT_COMMIT") {
        Some(commit) => format!("{version} ({commit})"),
        None => version.to_string(),
    }
}

/// Why an agent of build `own` (wire layout `own_wire`) refuses a start request, if it does:
/// a run across hosts is only byte-identical when every host runs one build, and another wire
/// layout would misread every sample.
pub fn build_mismatch(req: &StartRequest, own: &str, own_wire: &str) -> Option<String> {
    let fix = "build the same commit on every host and restart the agent";
    if req.build.is_empty() {
        return Some(format!(
            "the supervisor is an older build that does not name itself (agent {own}): {fix}"
        ));
    }
    if req.wire != own_wire {
        return Some(format!(
            "the supervisor's signals have another layout (supervisor {}, agent {own}): {fix}",
            req.build
        ));
    }
    (req.build != own).then(|| {
        format!(
            "the supervisor is build {}, this agent build {own}: {fix}",
            req.build
        )
    })
}

/// Start one ECU of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StartRequest {
    pub run_id: String,
    pub role_id: u32,
    pub label: String,
    /// `None`: the agent's own binary (`<exe> ecu <role>`); else the scenario's `command`.
    pub program: Option<String>,
    pub args: Vec<String>,
    pub config_file: String,
    pub config: String,
    pub wait: String,
    pub connect_timeout_ms: u64,
    /// The process contract's `COSIM_HOST`, `COSIM_PLACEMENT`, `COSIM_ZENOH_*`.
    pub env: Vec<(String, String)>,
    /// Lockstep: the CPU the supervisor pins its chain to. The agent pins the ECU to the same
    /// CPU number when its host has it, else to one of its own (a step is a serial chain: on
    /// each host it runs fastest on one CPU; see `launch::cpu_on_this_host`).
    #[serde(default)]
    pub cpu: Option<usize>,
    /// Realtime: the ECU's scheduling request, as a local ECU of that role gets it.
    #[serde(default)]
    pub sched: Option<SchedRequest>,
    /// The supervisor's [`build_id`] and `bus::wire_layout`: the agent refuses another build.
    #[serde(default)]
    pub build: String,
    #[serde(default)]
    pub wire: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SignalRequest {
    pub run_id: String,
    pub role_id: u32,
    pub signal: i32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StopRequest {
    pub run_id: String,
}

/// `Ok(value)` or the agent's error.
pub type Reply = Result<u64, String>;

/// How an ECU on an agent's host ended.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExitReport {
    pub role_id: u32,
    pub pid: i32,
    /// Exit status, or `None` when killed by `signal`.
    pub code: Option<i32>,
    pub signal: Option<i32>,
    pub cpu_ns: u64,
    /// The realtime statistics the ECU wrote beside its config, if any.
    pub stats: Option<String>,
    /// What the ECU ran with (`bus::rt_sched::SchedOutcome` JSON), if it wrote it.
    #[serde(default)]
    pub sched: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_names_and_listen_endpoints_come_from_the_endpoint() {
        assert_eq!(host_name("tcp/10.0.0.2:7447"), "10-0-0-2-7447");
        assert!(bus::net::valid_host(&host_name("tcp/[::1]:7447")));
        assert_eq!(
            listen_on_host("tcp/10.0.0.2:7447").unwrap(),
            "tcp/10.0.0.2:0"
        );
        assert!(listen_on_host("udp/10.0.0.2:7447").is_err());
        assert!(listen_on_host("tcp/10.0.0.2").is_err());
    }

    fn request(build: &str, wire: &str) -> StartRequest {
        StartRequest {
            run_id: "r".into(),
            role_id: 0,
            label: "plant".into(),
            program: None,
            args: Vec::new(),
            config_file: "plant.json".into(),
            config: "{}".into(),
            wait: "block".into(),
            connect_timeout_ms: 1000,
            env: Vec::new(),
            cpu: None,
            sched: None,
            build: build.into(),
            wire: wire.into(),
        }
    }

    #[test]
    fn an_agent_refuses_another_build_or_wire_layout() {
        let (own, wire) = (build_id(), bus::wire_layout());
        assert_eq!(build_mismatch(&request(&own, &wire), &own, &wire), None);
        let other = build_mismatch(&request("0.1.0 (abc)", &wire), &own, &wire).unwrap();
        assert!(
            other.contains("0.1.0 (abc)") && other.contains(&own),
            "{other}"
        );
        assert!(other.contains("same commit"), "{other}");
        let layout = build_mismatch(&request(&own, "le;x:1:1"), &own, &wire).unwrap();
        assert!(layout.contains("another layout"), "{layout}");
        // A supervisor too old to send its build is another build too.
        let old = build_mismatch(&request("", ""), &own, &wire).unwrap();
        assert!(old.contains("older build"), "{old}");
    }
}

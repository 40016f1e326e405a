//! Where `run` puts its ECUs: the scenario's `[hosts]` with `--host` and `--listen` on top,
//! checked before anything starts, so that a mistake names the flag or the file's key and its
//! value (and is not reported as a failed run with a trace).

use crate::run::network::hosts::HostsSpec;
use crate::scenario::Scenario;
use anyhow::{bail, Result};
use std::path::Path;

/// `--host` pairs and `--listen` of one `run`.
pub struct PlacementArgs<'a> {
    pub hosts: &'a [(String, String)],
    pub listen: Option<&'a str>,
    pub in_process: bool,
}

const ENDPOINT: &str = "tcp/ADDRESS:PORT";

/// The placement of a run of `sc` (read from `file`): an ECU named in both `[hosts]` and
/// `--host` goes where `--host` says; `--listen` overrides `hosts.listen`.
pub fn placement(sc: &Scenario, file: &Path, args: &PlacementArgs) -> Result<HostsSpec> {
    let file = file.display();
    if args.in_process && (!args.hosts.is_empty() || args.listen.is_some()) {
        bail!("--host and --listen place ECUs on other hosts, --in-process runs them all in this process: drop one");
    }
    let names: Vec<&str> = sc.controllers.iter().map(|c| c.name.as_str()).collect();
    for (i, (role, endpoint)) in args.hosts.iter().enumerate() {
        if !scenario::is_tcp_endpoint(endpoint) {
            bail!("--host {role}={endpoint}: `{endpoint}` is not an endpoint {ENDPOINT}, e.g. tcp/10.0.0.2:7447");
        }
        if !is_ecu(role, &names) {
            bail!(
                "--host {role}={endpoint}: `{role}` is not an ECU of {file} (plant, disturbance, or a controller: {})",
                names.join(", ")
            );
        }
        if let Some((_, first)) = args.hosts[..i].iter().find(|(r, _)| r == role) {
            bail!("--host {role} given twice ({first} and {endpoint}): an ECU runs on one host");
        }
    }
    // The table was checked against the file's controllers; `--controller KIND` replaces them.
    for (ecu, endpoint) in &sc.hosts.ecus {
        if !is_ecu(ecu, &names) {
            bail!(
                "{file}: `hosts.{ecu}` = \"{endpoint}\": this run has no ECU {ecu} (its controllers: {}; --controller replaced the file's)",
                names.join(", ")
            );
        }
    }
    if let Some(listen) = args.listen {
        if !scenario::is_tcp_endpoint(listen) {
            bail!("--listen {listen}: `{listen}` is not an endpoint {ENDPOINT}, e.g. tcp/10.0.0.1:7447");
        }
    }
    let mut ecus: Vec<(String, String)> = sc
        .hosts
        .ecus
        .iter()
        .filter(|(name, _)| !args.hosts.iter().any(|(n, _)| n == name))
        .cloned()
        .collect();
    ecus.extend(args.hosts.iter().cloned());
    let listen = args.listen.map(str::to_string).or(sc.hosts.listen.clone());
    if listen.is_none() && !ecus.is_empty() {
        let placed: Vec<&str> = ecus.iter().map(|(n, _)| n.as_str()).collect();
        let placed = placed.join(", ");
        if args.hosts.is_empty() {
            bail!("{file}: `[hosts]` places {placed} on another host but has no `listen` (nor is there --listen): the endpoint {ENDPOINT} where the other hosts reach this supervisor");
        }
        bail!("--host needs --listen {ENDPOINT} (or `listen` in the `[hosts]` of {file}): the endpoint where the other hosts reach this supervisor");
    }
    if let (Some(listen), true) = (args.listen, ecus.is_empty()) {
        bail!("--listen {listen}: no ECU is placed on another host (add --host ROLE=ENDPOINT, or a `[hosts]` table in {file})");
    }
    Ok(HostsSpec { listen, ecus })
}

/// `plant`, `disturbance`, a controller's name, or `controller/<i>` (the placement's own form).
fn is_ecu(role: &str, controllers: &[&str]) -> bool {
    role == "plant"
        || role == "disturbance"
        || controllers.contains(&role)
        || role
            .strip_prefix("controller/")
            .and_then(|i| i.parse::<usize>().ok())
            .is_some_and(|i| i < controllers.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SC: &str =
        "name = \"t\"\nduration_s = 1.0\n[reference]\nkind = \"step\"\nat_s = 0.5\nto_mps = 1.0\n\
        [controllers.ga]\nkind = \"pid\"\nkp = 1.0\nki = 0.0\nkd = 0.0\n";

    fn scenario(hosts: &str) -> Scenario {
        Scenario::parse(&format!("{SC}{hosts}"), Path::new("s.toml")).unwrap()
    }

    fn place(sc: &Scenario, hosts: &[(&str, &str)], listen: Option<&str>) -> Result<HostsSpec> {
        let hosts: Vec<(String, String)> = hosts
            .iter()
            .map(|(r, e)| (r.to_string(), e.to_string()))
            .collect();
        let args = PlacementArgs {
            hosts: &hosts,
            listen,
            in_process: false,
        };
        placement(sc, Path::new("s.toml"), &args)
    }

    fn err(r: Result<HostsSpec>) -> String {
        format!("{:#}", r.unwrap_err())
    }

    #[test]
    fn flags_go_over_the_table() {
        let sc = scenario("[hosts]\nlisten = \"tcp/10.0.0.1:7447\"\nga = \"tcp/10.0.0.2:7447\"\nplant = \"tcp/10.0.0.3:7447\"\n");
        let spec = place(&sc, &[("ga", "tcp/10.0.0.4:7447")], None).unwrap();
        assert_eq!(spec.listen.as_deref(), Some("tcp/10.0.0.1:7447"));
        assert_eq!(
            spec.ecus,
            vec![
                ("plant".into(), "tcp/10.0.0.3:7447".into()),
                ("ga".into(), "tcp/10.0.0.4:7447".into())
            ]
        );
        let spec = place(&scenario(""), &[], None).unwrap();
        assert_eq!(spec, HostsSpec::default());
    }

    #[test]
    fn bad_flags_name_the_flag_and_value() {
        let sc = scenario("");
        let l = Some("tcp/10.0.0.1:7447");
        let e = err(place(&sc, &[("ga", "10.0.0.2:7447")], l));
        assert!(
            e.starts_with("--host ga=10.0.0.2:7447: `10.0.0.2:7447` is not an endpoint"),
            "{e}"
        );
        let e = err(place(&sc, &[("pid", "tcp/10.0.0.2:7447")], l));
        assert!(
            e.contains("`pid` is not an ECU of s.toml") && e.contains("controller: ga"),
            "{e}"
        );
        let e = err(place(
            &sc,
            &[("ga", "tcp/10.0.0.2:7447"), ("ga", "tcp/10.0.0.3:7447")],
            l,
        ));
        assert!(
            e.contains("--host ga given twice (tcp/10.0.0.2:7447 and tcp/10.0.0.3:7447)"),
            "{e}"
        );
        let e = err(place(&sc, &[("ga", "tcp/10.0.0.2:7447")], Some("10.0.0.1")));
        assert!(
            e.starts_with("--listen 10.0.0.1: `10.0.0.1` is not an endpoint"),
            "{e}"
        );
        let e = err(place(&sc, &[("ga", "tcp/10.0.0.2:7447")], None));
        assert!(e.starts_with("--host needs --listen"), "{e}");
        let e = err(place(&sc, &[], l));
        assert!(e.contains("no ECU is placed on another host"), "{e}");
        let hosts = vec![("ga".to_string(), "tcp/10.0.0.2:7447".to_string())];
        let args = PlacementArgs {
            hosts: &hosts,
            listen: l,
            in_process: true,
        };
        let e = err(placement(&sc, Path::new("s.toml"), &args));
        assert!(e.contains("--in-process"), "{e}");
    }

    #[test]
    fn a_table_entry_for_a_controller_that_controller_replaced_names_the_key() {
        let mut sc =
            scenario("[hosts]\nlisten = \"tcp/10.0.0.1:7447\"\nga = \"tcp/10.0.0.2:7447\"\n");
        sc.select_controller("nn-pid").unwrap();
        let e = err(place(&sc, &[], None));
        assert!(
            e.starts_with("s.toml: `hosts.ga` = \"tcp/10.0.0.2:7447\": this run has no ECU ga"),
            "{e}"
        );
    }

    #[test]
    fn a_table_without_listen_names_the_file() {
        let sc = scenario("[hosts]\nga = \"tcp/10.0.0.2:7447\"\n");
        let e = err(place(&sc, &[], None));
        assert!(
            e.starts_with("s.toml: `[hosts]` places ga on another host but has no `listen`"),
            "{e}"
        );
        // --listen supplies what the table lacks.
        assert!(place(&sc, &[], Some("tcp/10.0.0.1:7447")).is_ok());
    }
}

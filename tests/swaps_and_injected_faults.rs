//! Controller swaps across processes and process faults injected from the scenario
//! (`[[faults]] kind = "kill" | "stall"`), in lockstep networks.

mod common;
use common::*;
use std::path::Path;

/// The u_pct column of a trace.
fn commands(trace: &[u8]) -> Vec<f64> {
    let text = std::str::from_utf8(trace).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "u_pct").unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

fn events(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The shipped swap scenario without its [[events]] (the same run with no swap), written to
/// `dir` with its result-file paths made absolute.
fn without_swaps(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario("swap.toml")).unwrap();
    let scenarios = scenario("");
    let kept: Vec<String> = text
        .split("\n\n")
        .filter(|block| !block.trim_start().starts_with("[[events]]"))
        .map(|block| {
            block
                .replace("\"gains/", &format!("\"{}/gains/", scenarios.display()))
                .replace(
                    "\"gain-table.json\"",
                    &format!("\"{}/gain-table.json\"", scenarios.display()),
                )
        })
        .collect();
    let path = dir.join("swap-no-events.toml");
    std::fs::write(&path, kept.join("\n\n")).unwrap();
    path
}

/// A 300-s speed step with one PID named `pid` and the given `[[faults]]`: long enough that the
/// faults land while the network is stepping, even on a loaded machine.
fn long_step_with(dir: &Path, faults: &str) -> std::path::PathBuf {
    let sc = step_scenario(dir, "");
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("duration_s = 30.0", "duration_s = 300.0")
        + "\n"
        + faults;
    std::fs::write(&sc, text).unwrap();
    sc
}

#[test]
fn ga_to_nn_swap_across_processes_is_bumpless() {
    let dir = tempfile::tempdir().unwrap();
    let swapped = dir.path().join("swapped");
    let plain = dir.path().join("plain");
    run_ok(
        &scenario("swap.toml"),
        &swapped,
        &["--run-id", &run_id("swap")],
    );
    let no_events = without_swaps(dir.path());
    run_ok(&no_events, &plain, &["--run-id", &run_id("noswap")]);

    let u = commands(&trace(&plain));
    let largest = u
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    let swaps: Vec<_> = events(&swapped)
        .into_iter()
        .filter(|e| e["event"] == "swap")
        .collect();
    assert_eq!(swaps.len(), 2, "{swaps:?}");
    assert_eq!(
        (swaps[0]["from"].as_str(), swaps[0]["to"].as_str()),
        (Some("ga"), Some("nn"))
    );
    assert_eq!(swaps[0]["step"], 6000);
    let swapped_u = commands(&trace(&swapped));
    for s in &swaps {
        let k = s["step"].as_u64().unwrap() as usize;
        let bump = (swapped_u[k] - swapped_u[k - 1]).abs();
        assert!((s["bump_pct"].as_f64().unwrap() - bump).abs() < 1e-9);
        assert!(
            bump <= largest,
            "bump {bump} % at step {k} exceeds the largest step-to-step change {largest} % without a swap"
        );
    }
    // The trace says which controller produced each sample.
    let text = String::from_utf8(trace(&swapped)).unwrap();
    let row = |k: usize| {
        text.lines()
            .nth(k + 1)
            .unwrap()
            .rsplit(',')
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(
        (row(5999), row(6000), row(12000)),
        ("ga".into(), "nn".into(), "table".into())
    );
}

#[test]
fn a_stalled_ecu_only_slows_a_lockstep_run_down() {
    let dir = tempfile::tempdir().unwrap();
    let sc = long_step_with(
        dir.path(),
        "[[faults]]\nkind = \"stall\"\necu = \"plant\"\nat_s = 20.0\nduration_s = 0.4\n\n[[faults]]\nkind = \"stall\"\necu = \"controllers.pid\"\nat_s = 60.0\nduration_s = 0.4\n",
    );
    let net = dir.path().join("net");
    let inproc = dir.path().join("inproc");
    run_ok(&sc, &net, &["--run-id", &run_id("stall")]);
    // The same scenario without its process faults, in one process (which cannot stall ECUs).
    let plain_dir = dir.path().join("plain");
    std::fs::create_dir_all(&plain_dir).unwrap();
    let plain = long_step_with(&plain_dir, "");
    run_ok(&plain, &inproc, &["--in-process"]);
    assert_eq!(
        trace(&net),
        trace(&inproc),
        "a stall must not change a lockstep trace"
    );
    let ev = events(&net);
    let what: Vec<String> = ev
        .iter()
        .map(|e| format!("{} {}", e["ecu"], e["what"]))
        .collect();
    assert!(
        what.iter()
            .any(|w| w.contains("plant") && w.contains("SIGSTOP")),
        "{what:?}"
    );
    assert!(
        what.iter().filter(|w| w.contains("SIGCONT")).count() == 2,
        "{what:?}"
    );
    assert_no_resources_of(&run_id("stall"));
}

#[test]
fn an_injected_kill_is_reported_and_the_trace_kept() {
    let dir = tempfile::tempdir().unwrap();
    let sc = long_step_with(
        dir.path(),
        "[[faults]]\nkind = \"kill\"\necu = \"controllers.pid\"\nat_s = 10.0\n",
    );
    let out = dir.path().join("out");
    let run = run_id("inject-kill");
    let o = supervisor()
        .arg("run")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .args(["--run-id", &run])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains("controller \"pid\"") && stderr.contains("signal 9"),
        "{stderr}"
    );
    let rows = contiguous_rows(&trace(&out));
    assert!(
        (1000..3000).contains(&rows),
        "trace kept up to the kill: {rows} rows"
    );
    let ev = events(&out);
    assert!(
        ev.iter().any(|e| e["event"] == "fault"
            && e["what"].as_str().unwrap().contains("SIGKILL")
            && e["step"].as_u64().unwrap() >= 1000),
        "{ev:?}"
    );
    let status = std::fs::read_to_string(out.join("status.json")).unwrap();
    assert!(status.contains("\"complete\": false"));
    assert_no_resources_of(&run);
}

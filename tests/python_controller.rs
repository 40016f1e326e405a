//! The Python example controller (examples/python) joins a network through the official
//! iceoryx2 Python package. Skipped (with a message) when python3 or `iceoryx2==0.10.*` is missing.

mod common;
use common::*;
use std::process::Command;

fn python_with_iceoryx2() -> bool {
    Command::new("python3")
        .args(["-c", "import importlib.metadata as m, iceoryx2; assert m.version('iceoryx2').startswith('0.10.')"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn the_python_pid_drives_the_car_to_the_reference() {
    if !python_with_iceoryx2() {
        eprintln!(
            "skipped: python3 with iceoryx2 0.10 not available (pip install iceoryx2==0.10.0)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = std::path::Path::new(ROOT).join("examples/python/pid_controller.py");
    let sc = step_scenario(
        dir.path(),
        &format!("command = [\"python3\", \"{}\"]", script.display()),
    );
    let run = run_id("python");
    let out = dir.path().join("out");
    run_ok(&sc, &out, &["--run-id", &run]);
    let t = String::from_utf8(trace(&out)).unwrap();
    assert_eq!(contiguous_rows(t.as_bytes()), 3000);
    // A PI law has no steady-state error on a step: 29 s after the 0 -> 10 m/s step the speed
    // is within 0.5 m/s of the reference, and the command is finite and inside the pedal range.
    let last: Vec<&str> = t.lines().last().unwrap().split(',').collect();
    let (v_ref, v, u): (f64, f64, f64) = (
        last[2].parse().unwrap(),
        last[3].parse().unwrap(),
        last[5].parse().unwrap(),
    );
    assert_eq!(v_ref, 10.0);
    assert!((v - v_ref).abs() < 0.5, "v = {v}");
    assert!(u.is_finite() && (-100.0..=100.0).contains(&u));
    assert!(t.lines().skip(1).all(|l| l.ends_with(",pid")));
    assert_no_resources_of(&run);
}

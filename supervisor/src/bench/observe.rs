//! `bench mcap`: what writing `trace.mcap` costs, measured as a user meets it, by running
//! `supervisor run` as a child process in pairs, interleaved (with, without; then without,
//! with; ...), so a drift of the machine's load hits both sides alike: a lockstep network run
//! (default WLTC) with and without `--no-mcap`, wall time of the whole command (start to exit,
//! `trace.mcap` finished and indexed), medians. `bench live` (`live.rs`) shares the helpers.

use anyhow::{bail, Context, Result};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

pub(super) fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    }
}

/// `run SCENARIO --out OUT EXTRA...` as a child, output discarded; its wall time.
fn run_child(exe: &Path, scenario: &Path, out: &Path, extra: &[&str]) -> Result<f64> {
    let started = Instant::now();
    let st = Command::new(exe)
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .context("starting the supervisor")?;
    let wall_s = started.elapsed().as_secs_f64();
    if !st.status.success() {
        bail!(
            "`run {} {}` failed: {}",
            scenario.display(),
            extra.join(" "),
            String::from_utf8_lossy(&st.stderr).trim()
        );
    }
    Ok(wall_s)
}

pub(super) fn work_dir(tag: &str) -> Result<tempfile::TempDir> {
    Ok(tempfile::Builder::new()
        .prefix(&format!("cosim-bench-{tag}-"))
        .tempdir()?)
}

/// `bench mcap`: `reps` interleaved pairs of the lockstep run with and without `trace.mcap`.
pub fn mcap(exe: &Path, scenario: &Path, reps: usize) -> Result<()> {
    let tmp = work_dir("mcap")?;
    println!(
        "{}: lockstep network run, wall time of `supervisor run` with and without --no-mcap",
        scenario.display()
    );
    println!("| rep | trace.mcap | wall (s) | trace.mcap size (MB) |");
    println!("|---|---|---|---|");
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for rep in 0..reps {
        // Alternate which goes first, so neither always runs on the warmer machine.
        let order: [bool; 2] = if rep % 2 == 0 {
            [true, false]
        } else {
            [false, true]
        };
        for mcap_on in order {
            let out = tmp.path().join(format!("r{rep}-{mcap_on}"));
            let extra: &[&str] = if mcap_on { &[] } else { &["--no-mcap"] };
            let wall_s = run_child(exe, scenario, &out, extra)?;
            let size_mb =
                std::fs::metadata(out.join("trace.mcap")).map_or(0.0, |m| m.len() as f64 / 1e6);
            let label = if mcap_on { "written" } else { "--no-mcap" };
            println!("| {rep} | {label} | {wall_s:.2} | {size_mb:.1} |");
            if mcap_on { &mut with } else { &mut without }.push(wall_s);
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    let (w, wo) = (median(&mut with), median(&mut without));
    let overhead_pct = 100.0 * (w / wo - 1.0);
    println!("| median | written | {w:.2} | |");
    println!("| median | --no-mcap | {wo:.2} | |");
    println!(
        "mcap_overhead_pct={overhead_pct:.1} wall_with_s={w:.2} wall_without_s={wo:.2} reps={reps}"
    );
    Ok(())
}

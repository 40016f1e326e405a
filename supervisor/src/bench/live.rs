//! `bench live`: what the dashboard costs the ECUs' path. A realtime run (default
//! `scenarios/live.toml`, 60 s) in interleaved pairs, plain and with `--live` (plain, live; then
//! live, plain; ...), both in a detached tmux session of 160x50 alike, so the only difference
//! is the flag. Per run: deadline misses, and every row's link latencies, read back from the
//! run's own `trace.mcap` (`/timing`), so pairs from several invocations pool exactly.
//!
//! A long measurement is taken in chunks (`--from-pair K --log FILE`: each run is appended to
//! FILE as a JSON line; the table and the last line cover every run in the file), so no chunk
//! holds a shared machine for long.

use super::observe::{median, work_dir};
use crate::report::latency::Latency;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The links compared, as `/timing` names them, and as the table heads them.
const LINKS: [(&str, &str); 3] = [
    ("plant_to_controller_us", "plant->controller"),
    ("controller_to_plant_us", "controller->plant"),
    ("sensor_to_actuator_us", "sensor->actuator"),
];

/// One run as the log keeps it.
#[derive(Debug, Serialize, Deserialize)]
struct RunRecord {
    pair: usize,
    live: bool,
    misses: u64,
    /// Per link (in [`LINKS`] order), every row's latency in ns.
    latency_ns: [Vec<u64>; 3],
}

impl RunRecord {
    fn p99_us(&self, link: usize) -> f64 {
        p99_us(self.latency_ns[link].iter())
    }
}

fn p99_us<'a>(ns: impl Iterator<Item = &'a u64>) -> f64 {
    let mut h = Latency::default();
    ns.for_each(|&n| h.record(n));
    h.percentiles().p99_us
}

/// Deadline misses from `timing.json`, the rows' latencies from `trace.mcap`'s `/timing`.
fn read_run(out: &Path, pair: usize, live: bool) -> Result<RunRecord> {
    let timing = out.join("timing.json");
    let text = std::fs::read_to_string(&timing)
        .with_context(|| format!("reading {} (did the run fail?)", timing.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", timing.display()))?;
    let misses = v["realtime"]["deadline_misses"]
        .as_u64()
        .with_context(|| format!("{}: no realtime.deadline_misses", timing.display()))?;
    let path = out.join(crate::report::mcap::MCAP_FILE);
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut latency_ns: [Vec<u64>; 3] = Default::default();
    let stream = mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
    for m in stream {
        let m = m.with_context(|| format!("reading {}", path.display()))?;
        if m.channel.topic != "/timing" {
            continue;
        }
        let t: serde_json::Value = serde_json::from_slice(&m.data)
            .with_context(|| format!("{}: a /timing message is not JSON", path.display()))?;
        for (i, (field, _)) in LINKS.iter().enumerate() {
            if let Some(us) = t[field].as_f64() {
                latency_ns[i].push((us * 1e3).round() as u64);
            }
        }
    }
    if latency_ns.iter().any(Vec::is_empty) {
        bail!("{}: no link latencies on /timing", path.display());
    }
    Ok(RunRecord {
        pair,
        live,
        misses,
        latency_ns,
    })
}

/// A tmux server of our own (its own socket), killed on drop.
struct Tmux {
    socket: String,
    /// Sessions started (each run gets a session of its own name: the last one may still be
    /// closing when the next starts).
    sessions: std::cell::Cell<usize>,
}

impl Tmux {
    fn new() -> Result<Self> {
        let ok = Command::new("tmux")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            bail!("bench live needs tmux (a terminal for the dashboard): apt-get install tmux");
        }
        Ok(Self {
            socket: format!("cosim-bench-live-{}", std::process::id()),
            sessions: Default::default(),
        })
    }

    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.arg("-L").arg(&self.socket);
        c
    }

    /// Runs `shell` in a detached 160x50 session and waits until it exits: one `wait-for`
    /// client blocks on a channel the session signals at its end (no polling process per
    /// tick, which would land beside one arm's ECUs).
    fn run(&self, shell: &str, limit: Duration) -> Result<()> {
        let n = self.sessions.get() + 1;
        self.sessions.set(n);
        let (session, channel) = (format!("run{n}"), format!("run{n}-done"));
        let script = format!("{shell}; tmux -L {} wait-for -S {channel}", self.socket);
        let st = self
            .cmd()
            .args(["new-session", "-d", "-s", &session, "-x", "160", "-y", "50"])
            .arg(script)
            .status()
            .context("starting tmux")?;
        if !st.success() {
            bail!("tmux new-session failed ({st})");
        }
        let mut waiter = self
            .cmd()
            .args(["wait-for", &channel])
            .spawn()
            .context("starting tmux wait-for")?;
        let started = Instant::now();
        while waiter.try_wait()?.is_none() {
            if started.elapsed() > limit {
                let _ = waiter.kill();
                bail!("the run in tmux did not end within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(500));
        }
        Ok(())
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").stderr(Stdio::null()).status();
        // tmux leaves its socket file behind when the server ends; the bench owns that name.
        let _ = std::fs::remove_file(tmux_socket_path(&self.socket));
    }
}

/// Where tmux puts the socket of `-L name`: $TMUX_TMPDIR (or /tmp)/tmux-<uid>/name.
fn tmux_socket_path(name: &str) -> std::path::PathBuf {
    use std::os::unix::fs::MetadataExt;
    let uid = std::fs::metadata("/proc/self")
        .map(|m| m.uid())
        .unwrap_or(0);
    let base = std::env::var_os("TMUX_TMPDIR").unwrap_or_else(|| "/tmp".into());
    Path::new(&base).join(format!("tmux-{uid}")).join(name)
}

fn shell_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// What `bench live` measures.
pub struct LiveBench<'a> {
    pub exe: &'a Path,
    pub scenario: &'a Path,
    /// Pairs to run now (0: only summarise `log`).
    pub pairs: usize,
    /// Index of the first pair (its parity sets which run goes first).
    pub from_pair: usize,
    /// Appended with every run; the summary covers every run in it.
    pub log: Option<&'a Path>,
}

/// `bench live`: runs the pairs, then prints the table and the last line.
pub fn live(b: &LiveBench) -> Result<()> {
    let mut runs = match b.log {
        Some(log) if log.exists() => read_log(log)?,
        _ => Vec::new(),
    };
    if b.pairs > 0 {
        let tmux = Tmux::new()?;
        let tmp = work_dir("live")?;
        for pair in b.from_pair..b.from_pair + b.pairs {
            let order = if pair % 2 == 0 {
                [false, true]
            } else {
                [true, false]
            };
            for live in order {
                let out = tmp.path().join(format!("p{pair}-{live}"));
                let flag = if live { " --live" } else { "" };
                // Both print to the pane as a user's run would (the plain one its banner and
                // summary lines, the other its dashboard).
                let shell = format!(
                    "{} run {} --out {}{flag}",
                    shell_quote(b.exe),
                    shell_quote(b.scenario),
                    shell_quote(&out)
                );
                tmux.run(&shell, Duration::from_secs(600))?;
                let r = read_run(&out, pair, live)
                    .with_context(|| format!("pair {pair}, the {} run", label(live)))?;
                eprintln!(
                    "pair {pair} {}: misses {}, p99 {:.0} / {:.0} / {:.0} us",
                    label(live),
                    r.misses,
                    r.p99_us(0),
                    r.p99_us(1),
                    r.p99_us(2)
                );
                if let Some(log) = b.log {
                    append_log(log, &r)?;
                }
                runs.push(r);
                let _ = std::fs::remove_dir_all(&out);
            }
        }
    }
    summarise(b.scenario, &runs)
}

fn label(live: bool) -> &'static str {
    if live {
        "--live"
    } else {
        "plain"
    }
}

fn read_log(log: &Path) -> Result<Vec<RunRecord>> {
    let text =
        std::fs::read_to_string(log).with_context(|| format!("reading {}", log.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{} line {}: not a bench live run", log.display(), i + 1))
        })
        .collect()
}

fn append_log(log: &Path, r: &RunRecord) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("opening {}", log.display()))?;
    writeln!(f, "{}", serde_json::to_string(r)?)
        .with_context(|| format!("writing {}", log.display()))
}

/// Per pair the p99 of both runs and their ratio; then the median of the ratios, the pooled
/// p99 (every row of every run of one kind) and the misses.
fn summarise(scenario: &Path, runs: &[RunRecord]) -> Result<()> {
    let mut pairs: Vec<usize> = runs.iter().map(|r| r.pair).collect();
    pairs.sort_unstable();
    pairs.dedup();
    let find = |p: usize, live: bool| runs.iter().find(|r| r.pair == p && r.live == live);
    let whole: Vec<(&RunRecord, &RunRecord)> = pairs
        .iter()
        .filter_map(|&p| Some((find(p, false)?, find(p, true)?)))
        .collect();
    if whole.is_empty() {
        bail!("no whole pair of runs to compare (run with --reps N)");
    }
    println!(
        "{}: realtime run plain and with --live (tmux 160x50); link latency p99 (us) from each run's trace.mcap",
        scenario.display()
    );
    let heads: Vec<&str> = LINKS.iter().map(|(_, h)| *h).collect();
    println!(
        "| pair | misses plain / live | {} |",
        heads
            .iter()
            .map(|h| format!("{h} plain / live (ratio)"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---|---|---|---|---|");
    let mut ratios: [Vec<f64>; 3] = Default::default();
    for (plain, live) in &whole {
        let cells: Vec<String> = (0..3)
            .map(|i| {
                let (a, b) = (plain.p99_us(i), live.p99_us(i));
                ratios[i].push(b / a);
                format!("{a:.0} / {b:.0} ({:.2})", b / a)
            })
            .collect();
        println!(
            "| {} | {} / {} | {} |",
            plain.pair,
            plain.misses,
            live.misses,
            cells.join(" | ")
        );
    }
    let pooled = |live: bool, i: usize| {
        p99_us(
            whole
                .iter()
                .map(|(p, l)| if live { l } else { p })
                .flat_map(|r| r.latency_ns[i].iter()),
        )
    };
    let med: Vec<f64> = ratios.iter_mut().map(|r| median(r)).collect();
    let pool: Vec<(f64, f64)> = (0..3)
        .map(|i| (pooled(false, i), pooled(true, i)))
        .collect();
    println!(
        "| median of the pair ratios | | {} |",
        med.iter()
            .map(|r| format!("{r:.2}"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!(
        "| pooled p99, plain / live (ratio) | | {} |",
        pool.iter()
            .map(|(a, b)| format!("{a:.0} / {b:.0} ({:.2})", b / a))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let misses = |live: bool| {
        whole
            .iter()
            .map(|(p, l)| if live { l.misses } else { p.misses })
            .sum::<u64>()
    };
    let pr: Vec<f64> = pool.iter().map(|(a, b)| b / a).collect();
    println!(
        "misses_plain={} misses_live={} pairs={} pooled_p99_ratio_p2c={:.2} pooled_p99_ratio_c2p={:.2} pooled_p99_ratio_s2a={:.2} median_pair_ratio_p2c={:.2} median_pair_ratio_c2p={:.2} median_pair_ratio_s2a={:.2} worst_link_pooled_p99_ratio={:.2}",
        misses(false),
        misses(true),
        whole.len(),
        pr[0],
        pr[1],
        pr[2],
        med[0],
        med[1],
        med[2],
        pr.iter().copied().fold(0.0, f64::max)
    );
    Ok(())
}

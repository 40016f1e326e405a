//! ECUs on two hosts, on one machine: each "host" a network namespace with its own mount
//! namespace (private /dev/shm and /tmp), joined by a veth pair (`bench::netns`). The
//! supervisor runs in host A, an agent in host B. Needs root: skipped with a message only when
//! not root (namespaces not permitted) and not under CI; as root any failure fails the test.
#![cfg(feature = "hosts")]

mod common;

use common::*;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use supervisor::bench::netns::{NsHost, TwoHosts};

/// One test at a time: they time losses to the second and run realtime deadlines, which two
/// busy networks on 2 cores would blur.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const AGENT: &str = "tcp/10.77.0.2:7447";
const LISTEN: &str = "tcp/10.77.0.1:7448";

fn work(tag: &str) -> PathBuf {
    Path::new(ROOT)
        .join("target")
        .join("hosts-tests")
        .join(format!("{tag}-{}", std::process::id()))
}

fn running_as_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0)
}

fn two_hosts(tag: &str) -> Option<TwoHosts> {
    let exe = Path::new(env!("CARGO_BIN_EXE_supervisor"));
    match TwoHosts::new(tag, exe, &work(tag)) {
        Ok(h) => Some(h),
        // Namespaces need root (the issue: skip, with a message, where they are not
        // permitted); as root a failure is a broken set-up and fails the test.
        Err(e) if !running_as_root() && std::env::var_os("CI").is_none() => {
            eprintln!("skipping: namespace-hosts need root (run the tests as root): {e}");
            None
        }
        Err(e) => panic!(
            "namespace-hosts must work as root (needs `ip` from iproute2 and `unshare`): {e}"
        ),
    }
}

/// An agent in host B, killed when dropped (a failed test must not leave it running: it would
/// hold the test's stderr open).
struct Agent(Child);

impl std::ops::Deref for Agent {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Agent {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Agent {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the agent in host B and waits for it to listen.
fn start_agent(h: &TwoHosts) -> Agent {
    let mut child = h
        .supervisor(&h.b)
        .args(["agent", "--listen", AGENT])
        .env("COSIM_LOG", "warn")
        // Its files in host B's private /tmp, not in a runtime directory the hosts share.
        .env_remove("XDG_RUNTIME_DIR")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.contains("listening"), "agent: {line}");
    Agent(child)
}

/// `run SCENARIO --out OUT` in host A with `extra` arguments.
fn run_in_a(h: &TwoHosts, sc: &Path, out: &Path, extra: &[&str]) -> std::process::Command {
    let mut c = h.supervisor(&h.a);
    c.arg("run")
        .arg(sc)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("COSIM_LOG", "warn");
    c
}

fn assert_clean_host(h: &TwoHosts, host: &NsHost) {
    let left = h.iceoryx_files(host);
    assert!(left.is_empty(), "{} kept {left:?}", host.netns);
}

fn assert_clean(h: &TwoHosts) {
    assert_clean_host(h, &h.a);
    assert_clean_host(h, &h.b);
}

fn steps_per_s(out: &Path) -> f64 {
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    t["steps_per_s"].as_f64().unwrap()
}

#[test]
fn lockstep_with_the_controller_or_the_plant_on_the_other_host_is_byte_identical() {
    let _serial = serial();
    let Some(h) = two_hosts("eq") else { return };
    let mut agent = start_agent(&h);
    let sc = scenario("sc2-wind-slope.toml");
    let dir = work("eq");
    let reference = dir.join("in-process");
    run_ok(&sc, &reference, &["--in-process"]);
    for ecu in ["ga", "plant"] {
        let out = dir.join(format!("{ecu}-remote"));
        let placed = format!("{ecu}={AGENT}");
        let o = run_in_a(&h, &sc, &out, &["--host", &placed, "--listen", LISTEN])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{ecu} on host B: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            trace(&out) == trace(&reference),
            "{ecu} on host B: trace.csv differs from --in-process"
        );
        let timing = std::fs::read_to_string(out.join("timing.json")).unwrap();
        assert!(
            timing.contains(&format!("zenoh tcp between hosts ({ecu} on {AGENT})")),
            "timing.json names the crossing: {timing}"
        );
        eprintln!("{ecu} on host B: {:.0} steps/s", steps_per_s(&out));
        assert_clean(&h);
    }
    let _ = agent.kill();
    let _ = agent.wait();
    assert_clean(&h);
}

/// Sc2 with the controller on host B; mid-run `lose` takes host B away. Checks that the loss is
/// logged within a second with the host and the ECU named, that the run then ends within a
/// second with the same report and the trace up to the loss kept; returns the output directory.
fn lose_host_b_mid_run(h: &TwoHosts, tag: &str, lose: impl FnOnce()) -> PathBuf {
    let sc = scenario("sc2-wind-slope.toml");
    let out = work(tag).join("out");
    let placed = format!("ga={AGENT}");
    let mut child = run_in_a(h, &sc, &out, &["--host", &placed, "--listen", LISTEN])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The supervisor's stderr, line by line with the instant each arrived.
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let lines = std::thread::spawn(move || {
        stderr
            .lines()
            .map_while(Result::ok)
            .map(|l| (Instant::now(), l))
            .collect::<Vec<_>>()
    });
    // Mid-run: the trace has some rows on disk (it is written in 64 KiB blocks).
    let trace_bytes = || std::fs::metadata(out.join("trace.csv")).map_or(0, |m| m.len());
    assert!(wait_until(Duration::from_secs(20), || trace_bytes() > 150_000));
    let lost = Instant::now();
    lose();
    let status = child.wait().unwrap();
    let ended = lost.elapsed();
    let lines = lines.join().unwrap();
    let text: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    let text = text.join("\n");
    assert!(!status.success(), "the run fails when a host is lost");
    let named = format!("host {AGENT} lost");
    let (seen, _) = lines
        .iter()
        .find(|(_, l)| l.contains(&named) && l.contains("controller \"ga\""))
        .unwrap_or_else(|| panic!("the host and its ECU are named: {text}"));
    let detected = seen.duration_since(lost);
    eprintln!("{tag}: host B lost -> named after {detected:?}, run ended after {ended:?}");
    assert!(
        detected < Duration::from_secs(1),
        "named {detected:?} after the loss: {text}"
    );
    assert!(
        ended < detected + Duration::from_secs(1),
        "the run ended {ended:?} after the loss: {text}"
    );
    assert!(
        text.lines().last().is_some_and(|l| l.contains(&named)),
        "the run's error names the host: {text}"
    );
    let rows = contiguous_rows(&trace(&out));
    assert!(
        rows > 500 && rows < 18_001,
        "the trace up to the loss is kept: {rows} rows"
    );
    let status = std::fs::read_to_string(out.join("status.json")).unwrap();
    assert!(status.contains("lost"), "{status}");
    out
}

#[test]
fn a_killed_remote_agent_is_named_within_a_second_and_leaves_nothing_behind() {
    let _serial = serial();
    let Some(h) = two_hosts("kill") else { return };
    let mut agent = start_agent(&h);
    lose_host_b_mid_run(&h, "kill", || agent.kill().unwrap());
    let _ = agent.wait();
    // The remote controller ended on its agent's death (PDEATHSIG) and dropped its ports.
    assert!(
        wait_until(Duration::from_secs(2), || h.iceoryx_files(&h.b).is_empty()),
        "host B kept {:?}",
        h.iceoryx_files(&h.b)
    );
    assert_clean(&h);
    // The killed agent could not remove its run's directory; the next agent does.
    assert!(!h.agent_files(&h.b, 0).is_empty(), "the killed agent's run");
    let mut next = start_agent(&h);
    assert!(
        h.agent_files(&h.b, 0).is_empty(),
        "a new agent removes a dead one's files: {:?}",
        h.agent_files(&h.b, 0)
    );
    let _ = next.kill();
    let _ = next.wait();
}

#[test]
fn a_cut_link_is_named_within_a_second_and_both_sides_clean_up() {
    let _serial = serial();
    let Some(h) = two_hosts("cut") else { return };
    let mut agent = start_agent(&h);
    lose_host_b_mid_run(&h, "cut", || h.cut_link(&h.b).unwrap());
    assert_clean_host(&h, &h.a);
    // Host B sees the supervisor go silent (the same lease), stops the run's ECUs (500 ms
    // grace), cleans up, and keeps serving: about a second after the cut. (Closing the lost
    // link may block up to zenoh's TCP linger, 1 s by `.cargo/config.toml`; with zenoh's
    // default 10 s it took ~10 s in most runs.)
    let cut_at = Instant::now();
    assert!(
        wait_until(Duration::from_secs(5), || h.iceoryx_files(&h.b).is_empty()),
        "host B kept {:?}",
        h.iceoryx_files(&h.b)
    );
    eprintln!("cut: host B clean after {:?}", cut_at.elapsed());
    assert!(
        agent.try_wait().unwrap().is_none(),
        "the agent outlives the cut"
    );
    assert!(
        wait_until(Duration::from_secs(3), || h.agent_files(&h.b, 1).is_empty()),
        "the agent removed the run's directory: {:?}",
        h.agent_files(&h.b, 1)
    );
    let _ = agent.kill();
    let _ = agent.wait();
}

#[test]
fn realtime_failover_from_a_remote_active_controller_to_a_local_standby_misses_no_sample() {
    let _serial = serial();
    let Some(h) = two_hosts("rt") else { return };
    let mut agent = start_agent(&h);
    let dir = work("rt");
    let pid = "kind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n";
    let sc = dir.join("rt-failover.toml");
    std::fs::write(
        &sc,
        format!(
            "name = \"rt\"\nduration_s = 4.0\nactive = \"a\"\n[reference]\nkind = \"step\"\nat_s = 0.5\nfrom_mps = 0.0\nto_mps = 10.0\n[controllers.a]\n{pid}[controllers.b]\n{pid}[timing]\nmode = \"realtime\"\ndeadline_policy = \"failover\"\n"
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let placed = format!("a={AGENT}");
    let child = run_in_a(&h, &sc, &out, &["--host", &placed, "--listen", LISTEN])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    agent.kill().unwrap();
    let o = child.wait_with_output().unwrap();
    let _ = agent.wait();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "the run survives: {stderr}");
    let text = String::from_utf8(trace(&out)).unwrap();
    assert_eq!(
        contiguous_rows(text.as_bytes()),
        400,
        "no sample is missing"
    );
    // The commanding controller's column, by name (columns get added).
    let column = text
        .lines()
        .next()
        .and_then(|h| h.split(',').position(|c| c == "controller"))
        .expect("trace.csv has a controller column");
    let who: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap())
        .collect();
    let k = who.iter().position(|c| *c != "a").expect("a failover");
    assert!(k > 50, "a (remote) commanded the start: {k}");
    assert!(who[k..].iter().all(|c| *c == "b"), "b from the failover on");
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    assert!(events.contains("\"failover\""), "{events}");
    assert!(
        events.contains(&format!("host {AGENT} lost")),
        "the lost host is logged: {events}"
    );
    assert_clean(&h);
}

#[test]
fn no_agent_at_the_endpoint_is_named_and_no_step_runs() {
    let _serial = serial();
    let Some(h) = two_hosts("noa") else { return };
    let out = work("noa").join("out");
    let placed = format!("ga={AGENT}");
    let args = [
        "--host",
        &placed,
        "--listen",
        LISTEN,
        "--connect-timeout-ms",
        "1000",
    ];
    let o = run_in_a(&h, &scenario("sc2-wind-slope.toml"), &out, &args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("no step ran (status in {}", out.display()))
            && stderr.contains(&format!("no agent answers at {AGENT}")),
        "{stderr}"
    );
    assert_clean(&h);
}

#[test]
fn a_swap_from_another_terminal_is_refused_with_the_plant_on_the_other_host() {
    let _serial = serial();
    let Some(h) = two_hosts("swp") else { return };
    let agent = start_agent(&h);
    let dir = work("swp");
    let pid = "kind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n";
    let sc = dir.join("rt-swap.toml");
    std::fs::write(
        &sc,
        format!(
            "name = \"rt\"\nduration_s = 2.0\nactive = \"a\"\n[reference]\nkind = \"step\"\nat_s = 0.5\nfrom_mps = 0.0\nto_mps = 10.0\n[controllers.a]\n{pid}[controllers.b]\n{pid}[timing]\nmode = \"realtime\"\n"
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let run_id = format!("swp{}", std::process::id());
    let placed = format!("plant={AGENT}");
    let args = ["--host", &placed, "--listen", LISTEN, "--run-id", &run_id];
    let child = run_in_a(&h, &sc, &out, &args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    // The SWAP of `swap` goes over host A's shared memory, which the plant on host B never
    // reads: refused, naming the plant's host, rather than "requested" and lost.
    let swap = h
        .supervisor(&h.a)
        .args(["swap", "--run", &run_id, "--to", "b"])
        .output()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    drop(agent);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&swap.stderr);
    assert!(!swap.status.success(), "the swap is refused: {said}");
    assert!(
        said.contains(&format!("has its plant on host {AGENT}")),
        "{said}"
    );
    assert_clean(&h);
}

/// The namespaces `ip netns list` shows for tag `tag` of process `pid`.
fn namespaces_of(pid: u32, tag: &str) -> Vec<String> {
    let out = std::process::Command::new("ip")
        .args(["netns", "list"])
        .output()
        .unwrap();
    let prefix = format!("cosim-{pid}{tag}-");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| n.starts_with(&prefix))
        .map(str::to_string)
        .collect()
}

/// The processes inside namespace `netns`.
fn processes_in(netns: &str) -> Vec<String> {
    let out = std::process::Command::new("ip")
        .args(["netns", "pids", netns])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

#[test]
fn a_remote_realtime_controller_runs_with_the_scheduling_of_its_role() {
    let _serial = serial();
    let Some(h) = two_hosts("sch") else { return };
    let mut agent = start_agent(&h);
    let dir = work("sch");
    let sc = dir.join("rt-remote.toml");
    std::fs::write(
        &sc,
        "name = \"rt\"\nduration_s = 1.0\n[reference]\nkind = \"step\"\nat_s = 0.2\nfrom_mps = 0.0\nto_mps = 10.0\n[controllers.pid]\nkind = \"pid\"\nkp = 20.0\nki = 2.0\nkd = 0.0\n[timing]\nmode = \"realtime\"\npriority = 40\n[timing.cpus]\nactive = [1000]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let placed = format!("pid={AGENT}");
    let o = run_in_a(&h, &sc, &out, &["--host", &placed, "--listen", LISTEN])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    let ecus = t["ecus"].as_array().unwrap();
    let remote = ecus
        .iter()
        .find(|e| e["name"].as_str().unwrap().contains("on host"))
        .expect("the remote controller is listed");
    // As root the active controller gets SCHED_FIFO at base + 2 and its `[timing.cpus]` on
    // its host, as a local one would; what host B ran it with comes back in the exit report.
    assert_eq!(remote["sched"]["policy"], "fifo", "{remote}");
    assert_eq!(remote["sched"]["priority"], 42, "{remote}");
    assert_eq!(remote["sched"]["memory_locked"], true, "{remote}");
    // A CPU host B lacks is refused there, and the supervisor says so after the run.
    let refused = remote["sched"]["refused"].to_string();
    assert!(refused.contains("CPU set [1000]"), "{remote}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("on other hosts: realtime set-up refused") && stderr.contains("[1000]"),
        "{stderr}"
    );
    // Its zenoh threads, and the local ECUs' (the plant sends y(k) over zenoh), run above
    // every ECU of the run: base + 4.
    for e in ecus {
        assert_eq!(e["sched"]["transport_priority"], 44, "{e}");
    }
    let _ = agent.kill();
    let _ = agent.wait();
    assert_clean(&h);
}

#[test]
fn a_killed_bench_leaves_no_namespace_host_behind() {
    let _serial = serial();
    // Root and namespaces are checked by making a pair first (it also sweeps dead runs' pairs).
    let Some(first) = two_hosts("kb") else { return };
    drop(first);
    let mut bench = supervisor()
        .args(["bench", "hosts", "--steps", "3000000", "--duration-s", "1"])
        .current_dir(work("kb"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = bench.id();
    // Killed mid-run: the pair exists and its lockstep run is going.
    assert!(
        wait_until(Duration::from_secs(20), || namespaces_of(pid, "bh").len()
            == 2),
        "bench hosts made its pair"
    );
    let a = format!("cosim-{pid}bh-a");
    assert!(
        wait_until(Duration::from_secs(20), || processes_in(&a).len() >= 3),
        "the lockstep run started in host A: {:?}",
        processes_in(&a)
    );
    std::thread::sleep(Duration::from_millis(500));
    bench.kill().unwrap();
    bench.wait().unwrap();
    // Everything it started dies with it: holders, agent, supervisor, ECUs.
    for ns in namespaces_of(pid, "bh") {
        assert!(
            wait_until(Duration::from_secs(3), || processes_in(&ns).is_empty()),
            "{ns} still runs {:?}",
            processes_in(&ns)
        );
    }
    // The next pair made on this machine removes the dead run's namespaces.
    let next = two_hosts("kb").unwrap();
    assert!(
        namespaces_of(pid, "bh").is_empty(),
        "left behind: {:?}",
        namespaces_of(pid, "bh")
    );
    drop(next);
}

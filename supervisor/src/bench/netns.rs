//! Two "hosts" on one machine, for `bench hosts` and the hosts tests: each a network namespace
//! with its own mount namespace, private /dev/shm and /tmp (so shared memory cannot leak
//! across), joined by a veth pair with test-made addresses (10.77.0.1 and 10.77.0.2, on the
//! veth only; the namespaces have no other interface but their own loopback, so nothing
//! routes outside). Needs root (`ip netns`, `unshare -m`, `mount`); [`TwoHosts::new`] says
//! why when it cannot.

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// One namespace-host: a holder process keeps its mount namespace (and tmpfs mounts) alive.
pub struct NsHost {
    pub netns: String,
    pub addr: String,
    /// Its end of the veth pair.
    pub veth: String,
    holder: Child,
}

/// Host A (the supervisor's) and host B.
pub struct TwoHosts {
    pub a: NsHost,
    pub b: NsHost,
    /// The binary, linked (or copied) outside /tmp (the hosts' /tmp is private); removed on drop.
    pub exe: PathBuf,
}

fn sh(args: &[&str]) -> Result<(), String> {
    let out = Command::new(args[0])
        .args(&args[1..])
        .output()
        .map_err(|e| format!("`{}`: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`{}`: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// `signal` to the child when the thread that spawned it ends (PR_SET_PDEATHSIG).
fn die_with_parent(c: &mut Command, signal: libc::c_int) {
    // SAFETY: the closure makes one system call.
    unsafe {
        c.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, signal as libc::c_ulong, 0, 0, 0);
            Ok(())
        });
    }
}

fn holder(netns: &str) -> Result<Child, String> {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", netns, "unshare", "-m", "--propagation", "private"])
        .args(["sh", "-c"])
        .arg("mount -t tmpfs cosim-shm /dev/shm && mount -t tmpfs cosim-tmp /tmp && echo ready && exec sleep 86400")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // The holder dies with us even when Drop does not run (a killed or aborted test binary):
    // `ip netns exec`, `unshare` and `sh` exec in place, so the signal reaches `sleep`.
    die_with_parent(&mut c, libc::SIGKILL);
    let mut child = c
        .spawn()
        .map_err(|e| format!("starting the holder of {netns}: {e}"))?;
    let mut line = String::new();
    let stdout = child.stdout.take().expect("piped");
    BufReader::new(stdout).read_line(&mut line).ok();
    if line.trim() != "ready" {
        let _ = child.kill();
        let out = child.wait_with_output().ok();
        let err = out.map(|o| String::from_utf8_lossy(&o.stderr).into_owned());
        return Err(format!(
            "namespace-host {netns}: {}",
            err.unwrap_or_default().trim()
        ));
    }
    Ok(child)
}

/// The namespaces `cosim-<pid><tag>-a|b` of processes no longer alive (a run killed before
/// its Drop): removed, so they do not pile up in `ip netns list`.
fn remove_stale_namespaces() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        let Some(rest) = name.strip_prefix("cosim-") else {
            continue;
        };
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        let Ok(pid) = digits.parse::<u32>() else {
            continue;
        };
        // A live process with that pid (ours, or a reuse) keeps it: removal errs on the safe side.
        if !Path::new(&format!("/proc/{pid}")).exists() {
            tracing::info!(netns = name, "removing a dead run's namespace-host");
            // What still runs in it was started by that run (before PR_SET_PDEATHSIG was set).
            if let Ok(out) = Command::new("ip").args(["netns", "pids", name]).output() {
                for p in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    if let Ok(p) = p.parse::<libc::pid_t>() {
                        // SAFETY: kill has no memory preconditions.
                        unsafe { libc::kill(p, libc::SIGKILL) };
                    }
                }
            }
            let _ = sh(&["ip", "netns", "del", name]);
        }
    }
}

impl TwoHosts {
    /// Creates both hosts (names from `tag`, unique per process) and copies `exe` to `work`.
    pub fn new(tag: &str, exe: &Path, work: &Path) -> Result<Self, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("namespace-hosts need root (ip netns, unshare -m, mount)".into());
        }
        remove_stale_namespaces();
        let id = format!("{}{}", std::process::id(), tag);
        let (na, nb) = (format!("cosim-{id}-a"), format!("cosim-{id}-b"));
        let (va, vb) = (format!("cv{id}a"), format!("cv{id}b"));
        if va.len() > 15 {
            return Err(format!("tag `{tag}` too long for an interface name"));
        }
        let cleanup = |_: &str| {
            let _ = sh(&["ip", "netns", "del", &na]);
            let _ = sh(&["ip", "netns", "del", &nb]);
        };
        let setup = || -> Result<(NsHost, NsHost), String> {
            sh(&["ip", "netns", "add", &na])?;
            sh(&["ip", "netns", "add", &nb])?;
            sh(&[
                "ip", "link", "add", &va, "type", "veth", "peer", "name", &vb,
            ])?;
            sh(&["ip", "link", "set", &va, "netns", &na])?;
            sh(&["ip", "link", "set", &vb, "netns", &nb])?;
            for (ns, dev, addr) in [(&na, &va, "10.77.0.1/24"), (&nb, &vb, "10.77.0.2/24")] {
                sh(&["ip", "-n", ns, "addr", "add", addr, "dev", dev])?;
                sh(&["ip", "-n", ns, "link", "set", dev, "up"])?;
                sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
            }
            let a = NsHost {
                holder: holder(&na)?,
                netns: na.clone(),
                addr: "10.77.0.1".into(),
                veth: va.clone(),
            };
            let b = NsHost {
                holder: holder(&nb)?,
                netns: nb.clone(),
                addr: "10.77.0.2".into(),
                veth: vb.clone(),
            };
            Ok((a, b))
        };
        let (a, b) = setup().inspect_err(|_| cleanup(""))?;
        std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
        // A hard link costs no space (a copy of a release binary is about 200 MB per run).
        let copy = work.join("supervisor");
        let _ = std::fs::remove_file(&copy);
        std::fs::hard_link(exe, &copy)
            .or_else(|_| std::fs::copy(exe, &copy).map(|_| ()))
            .map_err(|e| format!("copying {}: {e}", exe.display()))?;
        Ok(Self { a, b, exe: copy })
    }

    /// A command run inside `host` (its network and mount namespaces); it gets SIGTERM when
    /// the thread that started it ends (`nsenter` without `-p` execs in place).
    pub fn command(host: &NsHost, program: &Path) -> Command {
        let mut c = Command::new("nsenter");
        c.arg("-t")
            .arg(host.holder.id().to_string())
            .args(["-m", "-n", "--"])
            .arg(program);
        die_with_parent(&mut c, libc::SIGTERM);
        c
    }

    /// The supervisor binary run inside `host`.
    pub fn supervisor(&self, host: &NsHost) -> Command {
        Self::command(host, &self.exe)
    }

    /// Cuts the link between the hosts: `host`'s end of the veth goes down (no packet crosses
    /// from then on; nothing closes a connection, so only silence tells the other side).
    pub fn cut_link(&self, host: &NsHost) -> Result<(), String> {
        sh(&["ip", "-n", &host.netns, "link", "set", &host.veth, "down"])
    }

    /// The iceoryx2 files in `host`'s /dev/shm and /tmp/iceoryx2 (the `*global_mgmt` file,
    /// one per iceoryx2 version, stays by design and is not listed).
    pub fn iceoryx_files(&self, host: &NsHost) -> Vec<String> {
        self.find(host, "/dev/shm /tmp/iceoryx2 -type f")
            .into_iter()
            .filter(|l| !l.ends_with("global_mgmt"))
            .collect()
    }

    /// What agents keep in `host`'s /tmp (`cosim-<uid>/agent-<pid>/<run>/...`), below `depth`
    /// 0 (the agents' own directories) or 1 (their runs).
    pub fn agent_files(&self, host: &NsHost, depth: usize) -> Vec<String> {
        self.find(host, &format!("/tmp/cosim-*/agent-* -mindepth {depth}"))
    }

    /// `find ARGS` in `host` (errors, e.g. a missing directory, give no lines).
    fn find(&self, host: &NsHost, args: &str) -> Vec<String> {
        let out = Self::command(host, Path::new("sh"))
            .args(["-c", &format!("find {args} 2>/dev/null; true")])
            .output();
        out.map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default()
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        for h in [&mut self.a, &mut self.b] {
            let _ = h.holder.kill();
            let _ = h.holder.wait();
            let _ = sh(&["ip", "netns", "del", &h.netns]);
        }
        let _ = std::fs::remove_file(&self.exe);
    }
}

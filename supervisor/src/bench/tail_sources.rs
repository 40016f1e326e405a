//! The host's known latency-tail sources, read (never changed) before `bench realtime` and
//! `bench soak`: what this host runs that is known to stall a SCHED_FIFO thread for
//! milliseconds, each with how to turn it off. Changing them is the user's set-up (see
//! docs/realtime.md, "Host set-up"), as in the guides of cyclictest and rt-tests: a benchmark
//! that retunes the host it measures would measure a different host.
//!
//! Every check reads below a root directory (`/` on a host, a fake tree in the tests) and
//! reports what it found, also when a file is missing (an older kernel, no permission).

use std::path::{Path, PathBuf};

/// Whether a source adds to the tail on this host as configured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Risk {
    /// Active: known to stall realtime threads by milliseconds.
    Tail,
    /// Present but not a tail source as configured (or handled by the ECUs themselves).
    Fine,
    /// Could not be read.
    Unknown,
}

impl Risk {
    fn name(self) -> &'static str {
        match self {
            Self::Tail => "yes",
            Self::Fine => "no",
            Self::Unknown => "?",
        }
    }
}

/// One known tail source as found on this host.
#[derive(Debug, Clone, PartialEq)]
pub struct TailSource {
    /// Short key, used in a bench's last line when the source is active.
    pub key: &'static str,
    pub what: &'static str,
    /// What this host has.
    pub state: String,
    pub risk: Risk,
    /// How to turn it off (or why nothing is needed).
    pub fix: String,
}

fn read(root: &Path, path: &str) -> Option<String> {
    std::fs::read_to_string(root.join(path.trim_start_matches('/')))
        .ok()
        .map(|s| s.trim().to_string())
}

/// The bracketed choice of a sysfs multiple-choice file (`always [madvise] never`).
fn chosen(text: &str) -> Option<&str> {
    let start = text.find('[')? + 1;
    let end = start + text[start..].find(']')?;
    Some(&text[start..end])
}

fn subdirs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|it| {
            it.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_dir())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// DAMON (data access monitoring) running a scheme that acts on memory (pageout and the
/// like): its kernel thread reclaims in bursts; measured here beside a bare timer.
pub fn damon(root: &Path) -> TailSource {
    let admin = root.join("sys/kernel/mm/damon/admin/kdamonds");
    let mut active = Vec::new();
    let mut seen = 0;
    for kd in subdirs(&admin) {
        seen += 1;
        let state = read(&kd, "state").unwrap_or_default();
        let mut actions: Vec<String> = subdirs(&kd.join("contexts"))
            .iter()
            .flat_map(|c| subdirs(&c.join("schemes")))
            .filter_map(|s| read(&s, "action"))
            .filter(|a| a != "stat")
            .collect();
        actions.dedup();
        if state == "on" && !actions.is_empty() {
            let n = kd.file_name().map(|n| n.to_string_lossy().into_owned());
            active.push((n.unwrap_or_default(), actions.join("+")));
        }
    }
    let reclaim = read(root, "sys/module/damon_reclaim/parameters/enabled");
    let reclaim_on = reclaim.as_deref() == Some("Y");
    let (state, risk) = if !active.is_empty() || reclaim_on {
        let mut parts: Vec<String> = active
            .iter()
            .map(|(n, a)| format!("kdamond {n} on, scheme {a}"))
            .collect();
        if reclaim_on {
            parts.push("DAMON_RECLAIM enabled".into());
        }
        (parts.join("; "), Risk::Tail)
    } else if seen > 0 {
        ("off (no scheme acting on memory)".into(), Risk::Fine)
    } else {
        ("not running".into(), Risk::Fine)
    };
    let fix = if active.is_empty() && !reclaim_on {
        "-".into()
    } else {
        let mut f: Vec<String> = active
            .iter()
            .map(|(n, _)| format!("`echo off > /sys/kernel/mm/damon/admin/kdamonds/{n}/state`"))
            .collect();
        if reclaim_on {
            f.push("`echo N > /sys/module/damon_reclaim/parameters/enabled`".into());
        }
        f.join(", ") + " (and stop what starts it)"
    };
    TailSource {
        key: "damon",
        what: "DAMON memory scheme",
        state,
        risk,
        fix,
    }
}

/// The kernel's preemption model: under `none` or `voluntary`, kernel code of any task
/// (a kthread reclaiming, a build's file system work) runs on until its next `cond_resched`,
/// however urgent the real-time thread it delays.
pub fn preemption(root: &Path, kernel_log: Option<&str>, uname_version: &str) -> TailSource {
    let from_debugfs = read(root, "sys/kernel/debug/sched/preempt").and_then(|t| {
        t.split_whitespace().find_map(|w| {
            w.strip_prefix('(')
                .and_then(|w| w.strip_suffix(')'))
                .map(str::to_string)
        })
    });
    let from_cmdline = read(root, "proc/cmdline").and_then(|c| {
        c.split_whitespace()
            .find_map(|w| w.strip_prefix("preempt=").map(str::to_string))
    });
    let from_log = kernel_log.and_then(|log| {
        log.lines().rev().find_map(|l| {
            l.split_once("Dynamic Preempt: ")
                .map(|(_, m)| m.trim().to_string())
        })
    });
    let model = if uname_version.contains("PREEMPT_RT") {
        Some("rt (PREEMPT_RT)".to_string())
    } else {
        from_debugfs.or(from_log).or(from_cmdline)
    };
    let dynamic = uname_version.contains("PREEMPT_DYNAMIC");
    let (state, risk) = match model.as_deref() {
        Some(m @ ("none" | "voluntary")) => (m.to_string(), Risk::Tail),
        Some(m) => (m.to_string(), Risk::Fine),
        None => (format!("unknown ({uname_version})"), Risk::Unknown),
    };
    let fix = match risk {
        Risk::Fine => "-".to_string(),
        _ if dynamic => {
            "boot with `preempt=full` (this kernel is PREEMPT_DYNAMIC), or a PREEMPT_RT kernel"
                .into()
        }
        _ => "a kernel built with CONFIG_PREEMPT or PREEMPT_RT".into(),
    };
    TailSource {
        key: "preempt",
        what: "kernel preemption",
        state,
        risk,
        fix,
    }
}

/// RT throttling: SCHED_FIFO threads together get at most runtime of every period. Every wait
/// of the realtime path is bounded, so it only bites a runaway thread; left on.
pub fn rt_throttling(root: &Path) -> TailSource {
    let runtime = read(root, "proc/sys/kernel/sched_rt_runtime_us");
    let period = read(root, "proc/sys/kernel/sched_rt_period_us");
    let (state, risk) = match (runtime.as_deref(), period.as_deref()) {
        (Some("-1"), _) => ("off".to_string(), Risk::Fine),
        (Some(r), Some(p)) => (format!("{r} of every {p} us"), Risk::Fine),
        _ => ("unknown".into(), Risk::Unknown),
    };
    TailSource {
        key: "rt_throttle",
        what: "RT throttling",
        state,
        risk,
        fix: "keep it (our spins are bounded; it stops only a runaway FIFO thread); off: `sysctl -w kernel.sched_rt_runtime_us=-1`".into(),
    }
}

/// Transparent huge pages: `always` makes page faults compact memory and khugepaged collapse
/// pages in the background.
pub fn thp(root: &Path) -> TailSource {
    let enabled = read(root, "sys/kernel/mm/transparent_hugepage/enabled");
    let defrag = read(root, "sys/kernel/mm/transparent_hugepage/defrag");
    let (e, d) = (
        enabled.as_deref().and_then(chosen),
        defrag.as_deref().and_then(chosen),
    );
    let risk = match (e, d) {
        (None, _) => Risk::Unknown,
        (Some("always"), _) | (_, Some("always")) => Risk::Tail,
        _ => Risk::Fine,
    };
    TailSource {
        key: "thp",
        what: "transparent huge pages",
        state: format!("enabled {}, defrag {}", e.unwrap_or("?"), d.unwrap_or("?")),
        risk,
        fix: if risk == Risk::Tail {
            "`echo never > /sys/kernel/mm/transparent_hugepage/enabled` (or `madvise`), same for `defrag`".into()
        } else {
            "-".into()
        },
    }
}

/// CPU idle states and the zero wake-up latency request the ECUs hold.
pub fn cpuidle(root: &Path, dma_latency_us: Option<i32>) -> TailSource {
    let driver = read(root, "sys/devices/system/cpu/cpuidle/current_driver");
    let governor = read(root, "sys/devices/system/cpu/cpuidle/current_governor_ro")
        .or_else(|| read(root, "sys/devices/system/cpu/cpuidle/current_governor"));
    let states: Vec<String> = subdirs(&root.join("sys/devices/system/cpu/cpu0/cpuidle"))
        .iter()
        .filter(|s| read(s, "disable").as_deref() != Some("1"))
        .filter_map(|s| Some(format!("{} {} us", read(s, "name")?, read(s, "latency")?)))
        .collect();
    let held = match dma_latency_us {
        Some(0) => "0 us requested now".to_string(),
        Some(v) if v >= 2_000_000_000 => "no request now".into(),
        Some(v) => format!("{v} us requested now"),
        None => "unreadable".into(),
    };
    let state = format!(
        "{} / {}; states {}; /dev/cpu_dma_latency: {held}",
        driver.as_deref().unwrap_or("none"),
        governor.as_deref().unwrap_or("-"),
        if states.is_empty() {
            "-".into()
        } else {
            states.join(", ")
        }
    );
    TailSource {
        key: "cpuidle",
        what: "CPU idle states",
        state,
        // Every SCHED_FIFO ECU (and the floor) holds a 0-us request while it runs.
        risk: Risk::Fine,
        fix: "the ECUs hold `/dev/cpu_dma_latency` = 0 while they run (root); system-wide: boot with `idle=poll` or `cpuidle.off=1`".into(),
    }
}

/// Free page reporting: freed guest memory handed back to the hypervisor (virtio-balloon), so
/// touching it again faults in the host.
pub fn page_reporting(root: &Path) -> TailSource {
    let order = read(
        root,
        "sys/module/page_reporting/parameters/page_reporting_order",
    );
    let balloon = subdirs(&root.join("sys/bus/virtio/drivers/virtio_balloon"))
        .iter()
        .any(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("virtio"))
        });
    let (state, risk) = match (order, balloon) {
        (Some(o), true) => (
            format!("virtio-balloon bound, reporting order {o}"),
            Risk::Tail,
        ),
        (_, false) => ("no virtio-balloon".to_string(), Risk::Fine),
        (None, true) => ("virtio-balloon bound, no page reporting".into(), Risk::Fine),
    };
    TailSource {
        key: "page_reporting",
        what: "free page reporting",
        state,
        risk,
        fix: if risk == Risk::Tail {
            "on the hypervisor: the balloon device without free page reporting".into()
        } else {
            "-".into()
        },
    }
}

/// Time the hypervisor ran something else on our virtual CPUs, since boot (`/proc/stat`).
pub fn steal(root: &Path) -> TailSource {
    let stat = read(root, "proc/stat").unwrap_or_default();
    let mut parts = Vec::new();
    let mut total_steal = 0u64;
    for l in stat
        .lines()
        .filter(|l| l.starts_with("cpu") && !l.starts_with("cpu "))
    {
        let f: Vec<u64> = l
            .split_whitespace()
            .skip(1)
            .filter_map(|x| x.parse().ok())
            .collect();
        if f.len() >= 8 {
            let all: u64 = f.iter().take(8).sum();
            total_steal += f[7];
            let name = l.split_whitespace().next().unwrap_or("cpu");
            parts.push(format!(
                "{name} {:.2} %",
                100.0 * f[7] as f64 / all.max(1) as f64
            ));
        }
    }
    TailSource {
        key: "steal",
        what: "hypervisor steal since boot",
        state: if parts.is_empty() {
            "unknown".into()
        } else {
            parts.join(", ")
        },
        risk: if parts.is_empty() {
            Risk::Unknown
        } else if total_steal > 0 {
            Risk::Tail
        } else {
            Risk::Fine
        },
        fix: "on the hypervisor: dedicated (pinned, not overcommitted) vCPUs".into(),
    }
}

/// The current `/dev/cpu_dma_latency` target in us (reading it adds no request of its own
/// beyond the default).
fn dma_latency_us() -> Option<i32> {
    use std::io::Read;
    let mut b = [0u8; 4];
    std::fs::File::open("/dev/cpu_dma_latency")
        .and_then(|mut f| f.read_exact(&mut b))
        .ok()
        .map(|_| i32::from_ne_bytes(b))
}

/// The kernel log (`/dev/kmsg`, root only), where the boot's preemption model is printed.
fn kernel_log() -> Option<String> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open("/dev/kmsg")
        .ok()?;
    let mut log = String::new();
    let mut buf = vec![0u8; 8192];
    // One record per read; EAGAIN at the end of the buffer.
    while let Ok(n) = f.read(&mut buf) {
        if n == 0 {
            break;
        }
        log.push_str(&String::from_utf8_lossy(&buf[..n]));
    }
    Some(log)
}

fn uname_version() -> String {
    // SAFETY: uname fills the struct we own.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return String::new();
    }
    // SAFETY: uname NUL-terminates its fields.
    unsafe { std::ffi::CStr::from_ptr(u.version.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

/// Every known tail source of this host.
pub fn check() -> Vec<TailSource> {
    let root = Path::new("/");
    vec![
        damon(root),
        preemption(root, kernel_log().as_deref(), &uname_version()),
        page_reporting(root),
        steal(root),
        thp(root),
        rt_throttling(root),
        cpuidle(root, dma_latency_us()),
    ]
}

/// The table `bench realtime` and `bench soak` print first.
pub fn table(sources: &[TailSource]) -> String {
    let mut s = String::from("host tail sources (read only; see docs/realtime.md, \"Host set-up\"):\n| source | this host | adds to the tail | to turn off |\n|---|---|---|---|\n");
    for t in sources {
        s += &format!(
            "| {} | {} | {} | {} |\n",
            t.what,
            t.state,
            t.risk.name(),
            t.fix
        );
    }
    s
}

/// Keys of the active sources, comma-separated (`none` if there are none).
pub fn active_keys(sources: &[TailSource]) -> String {
    let keys: Vec<&str> = sources
        .iter()
        .filter(|t| t.risk == Risk::Tail)
        .map(|t| t.key)
        .collect();
    if keys.is_empty() {
        "none".into()
    } else {
        keys.join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn put(root: &Path, path: &str, text: &str) {
        let p = root.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }

    #[test]
    fn a_damon_pageout_scheme_that_is_on_is_a_tail_source_and_off_is_not() {
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        let kd = "sys/kernel/mm/damon/admin/kdamonds/0";
        put(r, &format!("{kd}/state"), "on\n");
        put(r, &format!("{kd}/contexts/0/schemes/0/action"), "pageout\n");
        let d = damon(r);
        assert_eq!(d.risk, Risk::Tail, "{d:?}");
        assert!(d.state.contains("pageout"), "{d:?}");
        assert!(d.fix.contains("kdamonds/0/state"), "{d:?}");
        put(r, &format!("{kd}/state"), "off\n");
        assert_eq!(damon(r).risk, Risk::Fine);
        // A monitoring-only scheme does not touch memory.
        put(r, &format!("{kd}/state"), "on\n");
        put(r, &format!("{kd}/contexts/0/schemes/0/action"), "stat\n");
        assert_eq!(damon(r).risk, Risk::Fine);
    }

    #[test]
    fn the_preemption_model_comes_from_the_boot_log_and_none_is_a_tail_source() {
        let root = tempfile::tempdir().unwrap();
        let log = "6,1,0,-;rcu: x\n6,2,0,-;Dynamic Preempt: none\n";
        let p = preemption(root.path(), Some(log), "#1 SMP PREEMPT_DYNAMIC");
        assert_eq!((p.state.as_str(), p.risk), ("none", Risk::Tail));
        assert!(p.fix.contains("preempt=full"), "{p:?}");
        put(root.path(), "proc/cmdline", "quiet preempt=full\n");
        let p = preemption(root.path(), None, "#1 SMP PREEMPT_DYNAMIC");
        assert_eq!((p.state.as_str(), p.risk), ("full", Risk::Fine));
        let p = preemption(root.path(), Some(log), "#1 SMP PREEMPT_RT");
        assert_eq!(p.risk, Risk::Fine);
    }

    #[test]
    fn thp_always_is_a_tail_source_and_madvise_is_not() {
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        put(
            r,
            "sys/kernel/mm/transparent_hugepage/enabled",
            "[always] madvise never\n",
        );
        put(
            r,
            "sys/kernel/mm/transparent_hugepage/defrag",
            "always defer [madvise] never\n",
        );
        assert_eq!(thp(r).risk, Risk::Tail);
        put(
            r,
            "sys/kernel/mm/transparent_hugepage/enabled",
            "always [madvise] never\n",
        );
        let t = thp(r);
        assert_eq!(
            (t.risk, t.state.as_str()),
            (Risk::Fine, "enabled madvise, defrag madvise")
        );
        assert_eq!(active_keys(&[t, damon(r)]), "none");
    }
}

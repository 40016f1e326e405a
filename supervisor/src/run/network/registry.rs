//! The run registry: which run ids are live on this host, for this user.
//!
//! Everything lives in the user's private base directory ([`safe_fs::private_base`]:
//! `$XDG_RUNTIME_DIR/cosim` or `$TMPDIR/cosim-<uid>`, mode 0700, checked before every use), so
//! no other user can plant files or links there. A run id is claimed by an exclusive `flock` on
//! `<base>/<id>.lock`, held for the whole run: of two runs with one id exactly one gets it, and
//! the other is refused before it touches anything. The claimed run's directory `<base>/<id>/`
//! holds a marker (`.cosim-run`, the owner's pid) and `run.json` (what `swap` reads), written
//! by exclusive create and rename.
//!
//! A lock the kernel lets us take proves that its last holder is gone (killed with SIGKILL, or
//! the machine rebooted into a persistent `$TMPDIR`), so the stale-run cleanup removes only
//! directories that are ours (owner, not a link), carry the marker, and whose lock is free.

use crate::safe_fs::{self, FileLock, SafeFsError};
use bus::RunId;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a running network tells other processes about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Registry {
    pub run_id: String,
    pub pid: u32,
    pub mode: String,
    pub controllers: Vec<String>,
    pub t0_ns: u64,
    pub ts_ns: u64,
    /// The agent endpoint whose host runs the plant, when that is another host: `swap`
    /// publishes on this host's shared memory only, which a remote plant does not read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_host: Option<String>,
}

/// Largest registry read back (a real one is a few hundred bytes).
pub const MAX_REGISTRY_BYTES: u64 = 64 * 1024;
/// Marks a directory as a run directory this program made.
const MARKER: &str = ".cosim-run";

#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    #[error("run id `{run}` is in use by a running supervisor{}; choose another --run-id", holder.map_or(String::new(), |p| format!(" (pid {p})")))]
    InUse { run: String, holder: Option<u32> },
    #[error("run registry: {0}")]
    Fs(#[from] SafeFsError),
}

/// The run directories and locks of one user (one private base directory).
#[derive(Debug, Clone)]
pub struct Runs {
    base: PathBuf,
}

impl Runs {
    /// This user's runs: in [`safe_fs::private_base`].
    pub fn of_this_user() -> Result<Self, SafeFsError> {
        Ok(Self {
            base: safe_fs::private_base()?,
        })
    }

    /// The runs kept in `base` (created 0700 if missing, checked).
    pub fn in_dir(base: &Path) -> Result<Self, SafeFsError> {
        safe_fs::ensure_private_dir(base)?;
        Ok(Self {
            base: base.to_path_buf(),
        })
    }

    /// The run-scoped directory of `run` (registry, marker).
    pub fn run_dir(&self, run: &RunId) -> PathBuf {
        self.base.join(run.to_string())
    }

    pub fn registry_path(&self, run: &RunId) -> PathBuf {
        self.run_dir(run).join("run.json")
    }

    fn lock_path(&self, run: &RunId) -> PathBuf {
        self.base.join(format!("{run}.lock"))
    }

    /// Claims `run` for this process, or says who holds it. A directory left by a killed
    /// holder of the id is replaced.
    pub fn claim(&self, run: &RunId) -> Result<RunClaim, ClaimError> {
        safe_fs::check_private(&self.base)?;
        let lock_path = self.lock_path(run);
        let lock = FileLock::try_lock(&lock_path)?.ok_or_else(|| ClaimError::InUse {
            run: run.to_string(),
            holder: FileLock::holder(&lock_path),
        })?;
        let dir = self.run_dir(run);
        if std::fs::symlink_metadata(&dir).is_ok() {
            // Inside our private base and under our lock: a previous holder's leftovers.
            remove_path(&dir).map_err(|source| SafeFsError::Io {
                path: dir.display().to_string(),
                source,
            })?;
        }
        safe_fs::ensure_private_dir(&dir)?;
        let mut marker = safe_fs::create_new(&dir.join(MARKER), 0o600)?;
        use std::io::Write as _;
        let _ = writeln!(marker, "{}", std::process::id());
        Ok(RunClaim {
            dir,
            lock: Some(lock),
        })
    }

    /// Removes the run directories (and lock files) of supervisors that died without cleaning
    /// up: a directory of ours with the marker whose lock nobody holds. Returns how many.
    pub fn remove_stale(&self) -> usize {
        if safe_fs::check_private(&self.base).is_err() {
            return 0;
        }
        let Ok(entries) = std::fs::read_dir(&self.base) else {
            return 0;
        };
        let mut removed = 0;
        for e in entries.flatten() {
            let dir = e.path();
            let Some(id) = e.file_name().to_str().map(str::to_owned) else {
                continue;
            };
            if id.ends_with(".lock") || !safe_fs::is_own_dir(&dir) {
                continue;
            }
            let marked = std::fs::symlink_metadata(dir.join(MARKER)).is_ok_and(|m| m.is_file());
            if !marked {
                continue;
            }
            let Ok(Some(lock)) = FileLock::try_lock(&self.base.join(format!("{id}.lock"))) else {
                continue;
            };
            if std::fs::remove_dir_all(&dir).is_ok() {
                removed += 1;
            }
            lock.remove();
        }
        removed
    }

    /// True if some process holds the lock of `run` (without creating a lock file).
    pub fn is_claimed(&self, run: &RunId) -> bool {
        let path = self.lock_path(run);
        std::fs::symlink_metadata(&path).is_ok() && matches!(FileLock::try_lock(&path), Ok(None))
    }

    /// Reads the registry of `run` (bounded, no links, no FIFOs).
    pub fn read(&self, run: &RunId) -> Result<Registry, ReadError> {
        let path = self.registry_path(run);
        let bytes = match safe_fs::read_bounded(&path, MAX_REGISTRY_BYTES) {
            Ok(b) => b,
            Err(SafeFsError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                return Err(ReadError::Missing(path))
            }
            Err(e) => return Err(ReadError::Fs(e)),
        };
        serde_json::from_slice(&bytes).map_err(|e| ReadError::Parse {
            path,
            message: e.to_string(),
        })
    }
}

/// A claimed run id: the lock and the run directory, both removed on drop.
#[derive(Debug)]
pub struct RunClaim {
    dir: PathBuf,
    lock: Option<FileLock>,
}

impl RunClaim {
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Publishes the registry `swap` reads.
    pub fn write_registry(&self, reg: &Registry) -> Result<(), SafeFsError> {
        let mut text = serde_json::to_string_pretty(reg).expect("a registry serialises");
        text.push('\n');
        safe_fs::write_atomic(&self.dir.join("run.json"), text.as_bytes())
    }
}

impl Drop for RunClaim {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        if let Some(lock) = self.lock.take() {
            lock.remove();
        }
    }
}

/// A directory with its contents, or a file or link (never followed).
fn remove_path(p: &Path) -> std::io::Result<()> {
    if std::fs::symlink_metadata(p)?.is_dir() {
        std::fs::remove_dir_all(p)
    } else {
        std::fs::remove_file(p)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("no {}", .0.display())]
    Missing(PathBuf),
    #[error("{0}")]
    Fs(SafeFsError),
    #[error("{}: {message}", path.display())]
    Parse { path: PathBuf, message: String },
}

/// A run id no other process can predict: `prefix` with the pid and 64 random bits.
pub fn unique_run_id(prefix: &str) -> RunId {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(bus::monotonic_ns());
    RunId::new(&format!(
        "{prefix}{}x{:016x}",
        std::process::id(),
        h.finish()
    ))
    .expect("a prefix of id characters gives a valid id")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs() -> (tempfile::TempDir, Runs) {
        let dir = tempfile::tempdir().unwrap();
        let runs = Runs::in_dir(&dir.path().join("base")).unwrap();
        (dir, runs)
    }

    #[test]
    fn one_id_is_claimed_once_and_the_refused_claim_leaves_the_first_alone() {
        let (_tmp, runs) = runs();
        let id = RunId::new("demo").unwrap();
        let first = runs.claim(&id).unwrap();
        first
            .write_registry(&Registry {
                run_id: "demo".into(),
                pid: std::process::id(),
                mode: "lockstep".into(),
                controllers: vec![],
                t0_ns: 0,
                ts_ns: 10_000_000,
                plant_host: None,
            })
            .unwrap();
        let e = runs.claim(&id).unwrap_err().to_string();
        let pid = std::process::id().to_string();
        assert!(e.contains("in use") && e.contains(&pid), "{e}");
        assert!(
            runs.read(&id).is_ok(),
            "the refused claim removed the live registry"
        );
        assert!(runs.is_claimed(&id));
        drop(first);
        assert!(!runs.is_claimed(&id));
        assert!(matches!(runs.read(&id), Err(ReadError::Missing(_))));
    }

    #[test]
    fn cleanup_removes_only_marked_unlocked_dirs_of_ours() {
        let (tmp, runs) = runs();
        let base = tmp.path().join("base");
        // A killed supervisor's leftovers: marker, no lock holder.
        let stale = base.join("stale");
        std::fs::create_dir(&stale).unwrap();
        std::fs::write(stale.join(MARKER), "1").unwrap();
        // A user's own directory without the marker, and a live run.
        let mine = base.join("results");
        std::fs::create_dir(&mine).unwrap();
        let live = runs.claim(&RunId::new("live").unwrap()).unwrap();
        assert_eq!(runs.remove_stale(), 1);
        assert!(!stale.exists());
        assert!(mine.exists());
        assert!(live.dir().exists());
    }

    #[test]
    fn a_base_directory_open_to_others_or_a_link_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let base = tmp.path().join(format!("cosim-{}", safe_fs::euid()));
        std::fs::create_dir(&base).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = safe_fs::private_base_in(tmp.path(), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("refusing to use") && e.contains("0777"), "{e}");
        std::fs::remove_dir(&base).unwrap();
        std::os::unix::fs::symlink("/", &base).unwrap();
        let e = safe_fs::private_base_in(tmp.path(), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("symlink"), "{e}");
        // An XDG_RUNTIME_DIR that is not ours is skipped for the checked fallback.
        std::fs::remove_file(&base).unwrap();
        let got = safe_fs::private_base_in(tmp.path(), Some(Path::new("/tmp"))).unwrap();
        assert_eq!(got, base);
    }
}

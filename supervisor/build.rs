//! Records the git commit this binary is built from (`COSIM_GIT_COMMIT`): an agent on another
//! host refuses to start ECUs for a supervisor of another build, whose models, configs or
//! signals may differ (a run across hosts is only byte-identical with one build everywhere).
//! Outside a git checkout (a source tarball) the variable is unset and the package version
//! stands alone.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let Some(commit) = git(&["rev-parse", "HEAD"]) else {
        return;
    };
    println!("cargo:rustc-env=COSIM_GIT_COMMIT={commit}");
    // Rerun when HEAD moves: its file, the branch's ref, and the packed refs (only paths that
    // exist; a missing one would rerun this script on every build).
    let mut paths = vec![git(&["rev-parse", "--git-path", "HEAD"])];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        paths.push(git(&["rev-parse", "--git-path", &branch]));
    }
    paths.push(git(&["rev-parse", "--git-path", "packed-refs"]));
    for p in paths.into_iter().flatten() {
        if Path::new(&p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
}

//! Records the git revision the binary is built from (`p2sim --version`): `P2SIM_GIT_REV`, the
//! short commit hash, or `unknown` outside a git checkout.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn main() {
    let rev = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=P2SIM_GIT_REV={rev}");
    // Rebuild when HEAD moves: the HEAD file, the branch it names, and the packed refs.
    // A watched file that does not exist makes cargo rerun this script on every build: watch
    // only the ones there are.
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        // refs/heads as a folder: a commit on a packed branch writes a new file there.
        let mut watched = vec![
            format!("{dir}/HEAD"),
            format!("{dir}/packed-refs"),
            format!("{dir}/refs/heads"),
        ];
        if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
            watched.push(format!("{dir}/{head}"));
        }
        for f in watched {
            if std::path::Path::new(&f).exists() {
                println!("cargo:rerun-if-changed={f}");
            }
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}

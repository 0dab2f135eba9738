//! Records which commit the binary was built from, for `walker --version` and run reports.

use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
    let commit = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|out| out.status.success())
        .and_then(|out| String::from_utf8(out.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=WALKER_GIT_COMMIT={commit}");
    let backend = std::env::var("DEP_WALKER_BOX2D_BACKEND").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=WALKER_PHYSICS_BACKEND={backend}");
}

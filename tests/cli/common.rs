//! Helpers: run the binary, short scenarios.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The built binary.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spacemanip"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `configs/<name>`.
pub fn config(name: &str) -> PathBuf {
    root().join("configs").join(name)
}

/// Runs `spacemanip sim` on `scenario` with `args`, quietly, into `out`.
pub fn sim(scenario: &Path, out: &Path, args: &[&str]) -> Output {
    bin()
        .arg("sim")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(args)
        .output()
        .expect("run spacemanip")
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

//! Stamps the program with its source revision (`SPACEMANIP_SOURCE_REVISION`): a sweep's
//! journal (`journal.rs`) is only continued by the program that started it, since
//! another program may compute other numbers.

use std::path::Path;
use std::process::Command;

fn git(root: &Path, args: &[&str]) -> Option<Vec<u8>> {
    let out = Command::new("git")
        .args(args)
        .current_dir(root)
        .output()
        .ok()?;
    out.status.success().then_some(out.stdout)
}

fn text(bytes: Vec<u8>) -> String {
    String::from_utf8_lossy(&bytes).trim().to_string()
}

fn main() {
    // The workspace's root, two levels above this crate.
    let root = &Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    // The sources that make up the program.
    let sources = ["crates", "Cargo.toml", "Cargo.lock"];
    for s in sources {
        println!("cargo:rerun-if-changed={}", root.join(s).display());
    }
    let revision = match git(root, &["rev-parse", "--short=12", "HEAD"]).map(text) {
        Some(rev) => {
            if let Some(git_dir) = git(root, &["rev-parse", "--git-dir"]).map(text) {
                let git_dir = root.join(git_dir);
                println!("cargo:rerun-if-changed={}", git_dir.join("HEAD").display());
                println!(
                    "cargo:rerun-if-changed={}",
                    git_dir.join("logs/HEAD").display()
                );
            }
            let mut diff_args = vec!["diff", "HEAD", "--"];
            diff_args.extend(sources);
            match git(root, &diff_args) {
                Some(diff) if !diff.is_empty() => {
                    // FNV-1a of the uncommitted changes: two different edits of one commit
                    // are two programs.
                    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
                    for b in diff {
                        h ^= u64::from(b);
                        h = h.wrapping_mul(0x0000_0100_0000_01b3);
                    }
                    format!("{rev}+modified.{h:016x}")
                }
                _ => rev,
            }
        }
        None => "source revision unknown".to_string(),
    };
    println!("cargo:rustc-env=SPACEMANIP_SOURCE_REVISION={revision}");
}

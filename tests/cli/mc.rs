//! `spacemanip mc` and `merge`: deterministic for any thread count and any sharding.

use crate::common::{bin, config};
use std::path::Path;

const ARGS: &[&str] = &[
    "--set",
    "integrator.t_end=0.3",
    "--set",
    "output.figures=false",
    "--quiet",
];

fn mc(out: &Path, extra: &[&str]) {
    let o = bin()
        .arg("mc")
        .arg(config("paper.toml"))
        .args(["--runs", "5", "--out"])
        .arg(out)
        .args(ARGS)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The file without the wall-time column/field, which is the only non-deterministic part.
fn without_wall(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    if path.extension().is_some_and(|e| e == "json") {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v.as_object_mut().unwrap().remove("wall_s");
        return v.to_string();
    }
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    match header.iter().position(|h| *h == "wall_s") {
        None => text,
        Some(k) => text
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(k);
                f.join(",")
            })
            .collect::<Vec<_>>()
            .join("\n"),
    }
}

#[test]
fn same_outputs_for_any_threads_and_sharding() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("t1");
    let two = dir.path().join("t2");
    let s0 = dir.path().join("s0");
    let s1 = dir.path().join("s1");
    let merged = dir.path().join("merged");
    mc(&one, &["--threads", "1"]);
    mc(&two, &["--threads", "2"]);
    mc(&s0, &["--shard", "0/2", "--threads", "1"]);
    mc(&s1, &["--shard", "1/2", "--threads", "2"]);
    let o = bin()
        .arg("merge")
        .arg(&s1)
        .arg(&s0)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for file in ["runs.csv", "enorm_grid.csv", "summary.json"] {
        let reference = without_wall(&one.join(file));
        assert_eq!(reference, without_wall(&two.join(file)), "{file}: threads");
        assert_eq!(
            reference,
            without_wall(&merged.join(file)),
            "{file}: shards"
        );
    }
    let runs = std::fs::read_to_string(one.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 6);
    // Runs differ from each other (each redraws force and model error).
    let seeds: std::collections::BTreeSet<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(seeds.len(), 5);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 5);
    assert!(summary["success"]["thrust_in_0_1_N"]["wilson95"].is_array());
}

#[test]
fn merge_refuses_incomplete_shards() {
    let dir = tempfile::tempdir().unwrap();
    let s0 = dir.path().join("s0");
    mc(&s0, &["--shard", "0/2"]);
    let o = bin()
        .arg("merge")
        .arg(&s0)
        .arg("--out")
        .arg(dir.path().join("m"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exactly once"));
}

#[test]
fn redraw_none_repeats_the_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("same");
    mc(&out, &["--redraw", "none"]);
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rest: std::collections::BTreeSet<String> = runs
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[1..11].join(",")
        })
        .collect();
    assert_eq!(rest.len(), 1, "{runs}");
}

//! `spacemanip mc` and `merge`: deterministic for any thread count and any sharding.

use crate::common::{ON_OFF_50_HZ, bin, config, without_wall};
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
    // The divergence rate counts runs.csv's `diverged` statuses.
    let status = runs
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "status")
        .unwrap();
    let diverged = runs
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(status) == Some("diverged"))
        .count();
    assert_eq!(summary["divergence"]["diverged"], diverged);
    assert_eq!(summary["divergence"]["n"], 5);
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

fn merge(dirs: &[&Path], out: &Path) -> std::process::Output {
    bin()
        .arg("merge")
        .args(dirs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `merge` joins shards of ONE Monte Carlo: a shard of another scenario, run count or
/// redraw set is refused with what differs, and nothing is written.
#[test]
fn merge_refuses_shards_of_another_monte_carlo() {
    let dir = tempfile::tempdir().unwrap();
    let s0 = dir.path().join("s0");
    mc(&s0, &["--shard", "0/2"]);
    for (name, extra, what) in [
        (
            "seed",
            &["--shard", "1/2", "--set", "seed=2"][..],
            "scenario",
        ),
        (
            "eps",
            &["--shard", "1/2", "--set", "controller.eps=0.02"],
            "scenario",
        ),
        (
            "redraw",
            &["--shard", "1/2", "--redraw", "force"],
            "--redraw (force vs force,uncertainty,initial)",
        ),
    ] {
        let s1 = dir.path().join(name);
        mc(&s1, extra);
        let out = dir.path().join(format!("m-{name}"));
        let o = merge(&[&s0, &s1], &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains("is a shard of a different Monte Carlo") && err.contains(what),
            "{name}: {err}"
        );
        assert!(!out.join("runs.csv").exists(), "{name}: nothing written");
    }
    // Another run count: 5 runs split 0/2 (runs 0, 2, 4) against 7 runs 1/2.
    let s7 = dir.path().join("seven");
    let o = bin()
        .arg("mc")
        .arg(config("paper.toml"))
        .args(["--runs", "7", "--shard", "1/2", "--out"])
        .arg(&s7)
        .args(ARGS)
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = merge(&[&s0, &s7], &dir.path().join("m7"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--runs (7 vs 5)"));
}

/// A shard whose `enorm_grid.csv` lost rows (a copy cut short) or whose rows belong to other
/// runs is refused — not joined with its `runs.csv` truncated to the shorter file.
#[test]
fn merge_refuses_a_shard_whose_files_disagree() {
    let dir = tempfile::tempdir().unwrap();
    let (s0, s1) = (dir.path().join("s0"), dir.path().join("s1"));
    mc(&s0, &["--shard", "0/2"]);
    mc(&s1, &["--shard", "1/2"]);
    let grid = s1.join("enorm_grid.csv");
    let text = std::fs::read_to_string(&grid).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "header and runs 1, 3");
    std::fs::write(&grid, lines[..2].join("\n") + "\n").unwrap();
    let o = merge(&[&s0, &s1], &dir.path().join("m1"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("1 rows, runs.csv has 2"), "{err}");
    // The same rows in another order: row 1 is run 3, runs.csv's row 1 is run 1.
    std::fs::write(&grid, [lines[0], lines[2], lines[1]].join("\n") + "\n").unwrap();
    let o = merge(&[&s0, &s1], &dir.path().join("m2"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("row 1 is run \"3\""), "{err}");
    // A runs.csv that is not ours.
    std::fs::write(s1.join("runs.csv"), "a,b\n1,2\n").unwrap();
    let o = merge(&[&s0, &s1], &dir.path().join("m3"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not that of a runs.csv"));
}

/// Valve timing (issue 27, `flight.thrusters.on_time_sigma`) is redrawn by every run, as the
/// sensor noise is: with `--redraw none` and no sensor noise the runs differ by it alone (each
/// run's propellant its own), they are all one run without it, and the same seed gives the
/// same bytes.
#[test]
fn valve_timing_is_redrawn_by_every_run() {
    let dir = tempfile::tempdir().unwrap();

    let propellant = |out: &Path| -> Vec<String> {
        let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        let mut lines = runs.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == "propellant_kg").unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().to_string())
            .collect()
    };
    let run = |name: &str, sigma: &str| {
        let out = dir.path().join(name);
        let sigma = format!("flight.thrusters.on_time_sigma={sigma}");
        let args = [
            "--redraw",
            "none",
            "--set",
            "controller={kind=\"transpose-pd\", kp=25, kd=10}",
            "--set",
            ON_OFF_50_HZ,
            "--set",
            "flight.isp=65",
            "--set",
            &sigma,
        ];
        mc(&out, &args);
        out
    };
    let jittered = run("jittered", "2e-4");
    let values = propellant(&jittered);
    let distinct: std::collections::BTreeSet<&String> = values.iter().collect();
    assert_eq!((values.len(), distinct.len()), (5, 5), "{values:?}");
    let exact = propellant(&run("exact", "0"));
    assert!(exact.iter().all(|p| *p == exact[0]), "{exact:?}");
    let again = run("again", "2e-4");
    for file in ["runs.csv", "summary.json"] {
        assert_eq!(
            without_wall(&jittered.join(file)),
            without_wall(&again.join(file)),
            "{file}"
        );
    }
}

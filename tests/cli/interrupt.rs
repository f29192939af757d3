//! Ctrl-C (SIGINT) during a long run: the run stops, the outputs recorded so far are written
//! and `summary.json` says the run was interrupted; exit code 1. Unix: the signal is sent
//! with `kill -s INT` (no `unsafe` for `libc::kill`).
#![cfg(unix)]

use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::{bin, config};

#[test]
fn sigint_leaves_a_consistent_directory_marked_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // 5 million RK4 steps: far longer than the test waits.
    let mut child = bin()
        .arg("sim")
        .arg(config("paper.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .args([
            "--set",
            "integrator.method=rk4",
            "--set",
            "integrator.dt=5e-6",
            "--set",
            "integrator.t_end=25",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The output directory is prepared after loading: the run is under way once it exists.
    let start = Instant::now();
    while !out.exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "no output dir");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_secs(1));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before the signal"
    );
    let sent = Instant::now();
    let kill = std::process::Command::new("kill")
        .args(["-s", "INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        sent.elapsed() < Duration::from_secs(30),
        "the run took {:?} to stop",
        sent.elapsed()
    );
    assert!(err.contains("interrupted"), "{err}");
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "interrupted");
    assert_eq!(s["error_kind"], "interrupted");
    let t = s["error_time"].as_f64().unwrap();
    assert!(t > 0.0 && t < 25.0, "stopped at t = {t}");
    // The counters survive the interruption: the steps up to t were counted.
    let steps = s["steps"].as_u64().unwrap();
    assert!(
        steps > 0 && s["rhs_evaluations"].as_u64().unwrap() > steps,
        "{steps}"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!(rows >= 2, "{rows} rows");
    // The last row is the state at the stop (serde_json reads floats to within an ulp).
    let last_t: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((last_t - t).abs() <= 1e-12, "{last_t} vs {t}");
    // Every file is complete: no temporary files are left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "left over: {name}");
    }
    assert!(out.join("fig02_log10_e_norm.png").exists());
}

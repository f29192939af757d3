//! Benchmark of issue 7's target: a 1,000-run Monte Carlo of the paper scenario in ≤ 120 s on
//! this 2-core machine. Runs the release binary (`spacemanip mc`) and prints its figure.
//!
//! `cargo bench --bench monte_carlo` (env `MC_RUNS`, default 1000; `MC_THREADS`, default 2),
//! at the library's default Rosenbrock tolerances (rtol 1e-4, atol 1e-8; their agreement with
//! the paper config's 1e-5/1e-9 over the same runs is in docs/results.md).

use std::process::Command;
use std::time::Instant;

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not: then only a smoke run.
    let smoke = !std::env::args().any(|a| a == "--bench");
    // A filter argument that does not match skips the run.
    if let Some(filter) = std::env::args().skip(1).find(|a| !a.starts_with("--"))
        && !"monte_carlo".contains(&filter)
    {
        return;
    }
    let runs: u64 = if smoke {
        2
    } else {
        std::env::var("MC_RUNS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1000)
    };
    let threads: usize = std::env::var("MC_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let out = std::env::temp_dir().join(format!("spacemanip-bench-mc-{}", std::process::id()));
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml");
    let start = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_spacemanip"))
        .args([
            "mc",
            config,
            "--runs",
            &runs.to_string(),
            "--threads",
            &threads.to_string(),
            "--quiet",
            "--force",
        ])
        .args(if smoke {
            &["--set", "integrator.t_end=0.2"][..]
        } else {
            &[]
        })
        // The library's default tolerances (`Method::rosenbrock_default`), as in docs/results.md.
        .args([
            "--set",
            "integrator.rtol=1e-4",
            "--set",
            "integrator.atol=1e-8",
        ])
        .args(["--set", "output.figures=false", "--out"])
        .arg(&out)
        .status()
        .expect("run spacemanip mc");
    let wall = start.elapsed().as_secs_f64();
    assert!(status.success(), "spacemanip mc failed");
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let _ = std::fs::remove_dir_all(&out);
    println!(
        "monte_carlo{}: {runs} runs of configs/paper.toml ({} s each) on {threads} threads: {wall:.1} s wall, \
         {:.3} s per run per thread (target: 1000 runs <= 120 s)",
        if smoke {
            " (smoke run under cargo test)"
        } else {
            ""
        },
        if smoke { 0.2 } else { 25.0 },
        wall * threads as f64 / runs as f64
    );
    let doc: serde_json::Value = serde_json::from_str(&summary).expect("JSON");
    println!(
        "  success: ||e|| <= 1e-6 after 3 s {:.3}, 0 <= v <= 1 N {:.3}, both {:.3}; failed runs {}",
        doc["success"]["e_norm_le_1e-6_after_3s"]["rate"]
            .as_f64()
            .unwrap_or(f64::NAN),
        doc["success"]["thrust_in_0_1_N"]["rate"]
            .as_f64()
            .unwrap_or(f64::NAN),
        doc["success"]["both"]["rate"].as_f64().unwrap_or(f64::NAN),
        doc["failed"]
    );
}

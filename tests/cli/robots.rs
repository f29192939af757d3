//! The example robots of `configs/` (issue 18): each converges under the closed loop, `check`
//! and `mc` run on a 3-D robot, and the paper's robot through the URDF path reproduces the
//! specialised planar model.

use std::path::Path;

use crate::common::{bin, config, sim, stderr};

fn summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// `‖e‖` at `t = 0`, from the first row of `timeseries.csv`.
fn e_norm_initial(out: &Path) -> f64 {
    let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "e_norm").unwrap();
    lines
        .next()
        .unwrap()
        .split(',')
        .nth(k)
        .unwrap()
        .parse()
        .unwrap()
}

/// Each example starts a few centimetres and degrees off its task and is pulled in: after
/// 3 s `‖e‖` is below half of `‖e(0)‖` (measured: 0.0866 → 0.0244 for freeflyer-arm3,
/// 0.1225 → 0.0375 arm7-spacecraft, 0.1221 → 0.0358 two-arm-hub, each under the paper's force
/// and model error), with one impulse per thruster and no joint-limit violation.
#[test]
fn every_example_robot_is_pulled_onto_its_task() {
    let dir = tempfile::tempdir().unwrap();
    for (name, thrusters, nv) in [
        ("freeflyer-arm3", 12, 9),
        ("arm7-spacecraft", 12, 13),
        ("two-arm-hub", 12, 16),
    ] {
        let out = dir.path().join(name);
        let o = sim(
            &config(&format!("{name}.toml")),
            &out,
            &[
                "--set",
                "integrator.t_end=3.0",
                "--set",
                "output.figures=false",
            ],
        );
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["status"], "ok", "{name}");
        let e0 = e_norm_initial(&out);
        let e3 = s["e_norm_final"].as_f64().unwrap();
        // The offsets of the scenario: a few cm and degrees, so ‖e(0)‖ is some 0.05–0.15.
        assert!((0.05..0.15).contains(&e0), "{name}: ||e(0)|| = {e0}");
        assert!(e3 < e0 / 2.0, "{name}: ||e|| {e0} -> {e3} in 3 s");
        let impulse = s["impulse"]["per_thruster"].as_object().unwrap();
        assert_eq!(impulse.len(), thrusters, "{name}");
        assert_eq!(s["joint_limits"]["steps_outside"], 0, "{name}");
        let header = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let header = header.lines().next().unwrap();
        assert!(header.contains(&format!(",e{nv},")), "{name}: {header}");
        assert!(
            !header.contains(&format!(",e{},", nv + 1)),
            "{name}: {header}"
        );
    }
}

/// `check` evaluates Theorem 1's hypotheses along a run of the 3-D free-flyer, and `mc`
/// runs it twice with different draws.
#[test]
fn check_and_mc_run_on_the_3d_free_flyer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("check");
    let o = bin()
        .arg("check")
        .arg(config("freeflyer-arm3.toml"))
        .args(["--set", "integrator.t_end=0.3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("check.json")).unwrap()).unwrap();
    let lambda = doc["lambda_min_range"].as_array().unwrap();
    let (lo, hi) = (lambda[0].as_f64().unwrap(), lambda[1].as_f64().unwrap());
    assert!(lo > 0.0 && lo <= hi && hi.is_finite(), "{lambda:?}");
    assert!(doc["hypotheses_hold"].is_boolean());

    let out = dir.path().join("mc");
    let o = bin()
        .arg("mc")
        .arg(config("freeflyer-arm3.toml"))
        .args(["--runs", "2", "--quiet", "--out"])
        .arg(&out)
        .args([
            "--set",
            "integrator.t_end=0.5",
            "--set",
            "output.figures=false",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rows: Vec<Vec<&str>> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{runs}");
    for r in &rows {
        assert_eq!(r[3], "ok", "{runs}");
    }
    // Each run draws its own force and model error.
    assert_ne!(rows[0][1], rows[1][1], "{runs}");
    assert_ne!(rows[0][2], rows[1][2], "{runs}");
}

/// `configs/paper-urdf.toml` is `configs/paper.toml` through the URDF path: with RK4 at
/// dt = 5e-6 (a fixed step sequence), `‖e‖` at 1 s agrees to 1e-9 relative, and the states of the
/// two runs agree sample by sample.
#[test]
fn the_papers_robot_as_urdf_reproduces_the_planar_model() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "--set",
        "integrator.method=\"rk4\"",
        "--set",
        "integrator.dt=5e-6",
        "--set",
        "integrator.t_end=1.0",
        "--set",
        "output.figures=false",
    ];
    let mut e = Vec::new();
    let mut series = Vec::new();
    for name in ["paper", "paper-urdf"] {
        let out = dir.path().join(name);
        let o = sim(&config(&format!("{name}.toml")), &out, &args);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        e.push(summary(&out)["e_norm_at"]["1"].as_f64().unwrap());
        series.push(std::fs::read_to_string(out.join("timeseries.csv")).unwrap());
    }
    let rel = (e[0] - e[1]).abs() / e[0];
    assert!(rel < 1e-9, "||e(1 s)|| {} vs {}: {rel:e}", e[0], e[1]);
    // The q columns (x_e, y_e, φ_3 … against the URDF's x_c, y_c, θ, q1..q3 differ in
    // order, so compare e and its norm, which both define identically).
    let col = |text: &str, name: &str| -> Vec<f64> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
            .collect()
    };
    for c in ["e_norm", "e1", "e4"] {
        let (a, b) = (col(&series[0], c), col(&series[1], c));
        assert_eq!(a.len(), b.len(), "{c}");
        let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!((x - y).abs() <= 1e-9 * scale, "{c}[{i}]: {x} vs {y}");
        }
    }
}

/// Issue 25: a vendor-style arm (a massless `world` root link) flown on a bus given in the
/// scenario, the URDF untouched: the bus carries the thrusters and the loop pulls the robot
/// onto its task; the report's root box is the bus's `size`.
#[test]
fn issue_25_a_vendor_arm_flies_on_a_bus_from_the_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bus");
    let scenario = crate::common::root().join("tests/robots/vendor-arm-on-bus.toml");
    let o = sim(
        &scenario,
        &out,
        &[
            "--set",
            "integrator.t_end=1.0",
            "--set",
            "output.figures=false",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["status"], "ok");
    assert_eq!(s["scenario"]["robot"]["bus"]["mass"], 120.0);
    let (e0, e1) = (
        s["e_norm_initial"].as_f64().unwrap(),
        s["e_norm_final"].as_f64().unwrap(),
    );
    assert!(e1 < e0, "||e|| {e0} -> {e1}");
    // The 3-D default force: (0.3, 0.5, 0) N, a column per component.
    assert_eq!(
        s["scenario"]["disturbance"]["mean"],
        serde_json::json!([0.3, 0.5, 0.0])
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",F3"), "a 3-D force");
}

/// Issue 25: a run whose loop loses the error it started with is `diverged` in `sim`'s
/// summary and in a Monte Carlo's `runs.csv` and counts; no claim holds on it.
#[test]
fn issue_25_a_diverging_loop_is_reported_as_diverged() {
    let dir = tempfile::tempdir().unwrap();
    // The PD baseline lags the moving trajectory: ‖e‖ grows from 2.7e-4 m.
    let args = [
        "--set",
        "integrator.t_end=1.0",
        "--set",
        "output.figures=false",
    ];
    let out = dir.path().join("pd");
    let o = sim(&config("baseline-transpose-pd.toml"), &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["status"], "diverged");
    assert!(
        s["e_norm_final"].as_f64() > s["e_norm_initial"].as_f64(),
        "{s}"
    );
    assert_eq!(s["claims"]["thrust_in_0_1_N"], false);
    let mc = dir.path().join("mc");
    let o = bin()
        .arg("mc")
        .arg(config("baseline-transpose-pd.toml"))
        .args(["--runs", "2", "--quiet", "--out"])
        .arg(&mc)
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = summary(&mc);
    assert_eq!(m["statuses"]["diverged"], 2, "{m}");
    assert_eq!(m["success"]["both"]["successes"], 0);
    let runs = std::fs::read_to_string(mc.join("runs.csv")).unwrap();
    let header: Vec<&str> = runs.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "status").unwrap();
    assert!(header.contains(&"e_norm_initial") && header.contains(&"e_norm_at_1"));
    assert!(
        !header.iter().any(|h| h.starts_with("e_norm_at_25")),
        "{header:?}"
    );
    for row in runs.lines().skip(1) {
        assert_eq!(row.split(',').nth(k), Some("diverged"), "{row}");
    }
}

//! Numerical faults provoked through scenarios: each is a named error with the time and the
//! state, exit code 3, the time series up to the fault is written and `summary.json` says
//! `"status": "failed"` with the reason.

use std::path::Path;

use serde_json::Value;

use crate::common::{bin, config, sim, stderr};

/// The paper's `q(0)`.
const Q0: &str = "0,0,0,-0.458,2.19,-0.161";

/// `spacemanip model` at the paper's initial state.
fn model_at_q0() -> Value {
    let o = bin()
        .args(["model", "--q", Q0, "--qd", "0,0,0,0,0,0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `-m` as a TOML matrix literal.
fn negated(m: &Value) -> String {
    let rows: Vec<String> = m
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let r: Vec<String> = r
                .as_array()
                .unwrap()
                .iter()
                .map(|x| format!("{:?}", -x.as_f64().unwrap()))
                .collect();
            format!("[{}]", r.join(","))
        })
        .collect();
    format!("[{}]", rows.join(","))
}

fn zeros(rows: usize, cols: usize) -> String {
    let row = format!("[{}]", vec!["0"; cols].join(","));
    format!("[{}]", vec![row; rows].join(","))
}

/// Runs the paper scenario on a short horizon with `sets`, expecting a numerical failure;
/// returns stderr, summary.json and the number of data rows of timeseries.csv.
fn failing_run(out: &Path, sets: &[String]) -> (String, Value, usize) {
    let mut args: Vec<&str> = vec!["--set", "integrator.t_end=0.05"];
    for s in sets {
        args.extend(["--set", s.as_str()]);
    }
    let o = sim(&config("paper.toml"), out, &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("numerical failure"), "{err}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // A state that stops being finite is a divergence; any other fault, a failure.
    let diverged = summary["error_kind"] == "non_finite";
    assert_eq!(
        summary["status"],
        if diverged { "diverged" } else { "failed" },
        "{summary}"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(csv.starts_with("t,q1,"), "timeseries.csv has its header");
    (err, summary, csv.lines().count() - 1)
}

#[test]
fn rank_deficient_b_hat_is_a_named_fault_at_t0() {
    // ΔB = −B(q0): B̂ = 0 at t = 0, so the pseudo-inverse of (9) does not exist.
    let b = &model_at_q0()["B"];
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s, _) = failing_run(
        &out,
        &[
            format!("uncertainty.dB={}", negated(b)),
            format!("uncertainty.dJ={}", zeros(6, 6)),
            "plant.thrusters=bidirectional".into(),
        ],
    );
    assert!(
        err.contains("B̂ is rank deficient") && err.contains("at t = 0 s"),
        "{err}"
    );
    assert!(err.contains("state (q, q̇, z) = ["), "{err}");
    assert_eq!(s["error_time"], 0.0);
    assert!(s["error"].as_str().unwrap().contains("rank deficient"));
    assert_eq!(s["error_kind"], "b_hat_rank_deficient");
    // Figures of the (empty) record are skipped, not drawn from nothing.
    assert!(!out.join("fig02_log10_e_norm.png").exists());
}

#[test]
fn singular_j_hat_is_a_named_fault_at_t0() {
    // ΔJ = −J(q0): Ĵ = 0 at q0, found before the first step.
    let j = &model_at_q0()["J"];
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s, rows) = failing_run(
        &out,
        &[
            format!("uncertainty.dJ={}", negated(j)),
            format!("uncertainty.dB={}", zeros(6, 11)),
            "output.figures=false".into(),
        ],
    );
    assert!(
        err.contains("estimated Jacobian Ĵ is singular (|det| = 0e0) at t = 0 s"),
        "{err}"
    );
    assert!(
        err.contains("state (q, q̇, z) = [0.0, 0.0, 0.0, -0.458"),
        "{err}"
    );
    assert_eq!(s["error_time"], 0.0);
    assert!(s["error"].as_str().unwrap().contains("singular"));
    assert_eq!(s["error_kind"], "j_hat_singular");
    assert_eq!(rows, 0);
}

/// An absurd constant end-effector force on fixed-step RK4 (no stability guard): the rates
/// overflow within the first step.
fn absurd_force(controller: &str) -> Vec<String> {
    [
        "disturbance.kind=constant",
        "disturbance.f0=[1e300,0]",
        "integrator.method=rk4",
        "integrator.dt=1e-5",
        "integrator.on_unstable=ignore",
        "output.record_interval=1e-5",
    ]
    .into_iter()
    .map(String::from)
    // The whole section: the TSM keys of paper.toml are not the baseline's.
    .chain([format!("controller={{kind = \"{controller}\"}}")])
    .collect()
}

#[test]
fn non_finite_state_derivative_is_a_named_fault_and_the_record_is_kept() {
    // The PD baseline passes the huge rates on: C(q, q̇)q̇ overflows at the second stage
    // of the first step, t = dt/2.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s, rows) = failing_run(&out, &absurd_force("transpose-pd"));
    assert!(
        err.contains("non-finite state derivative at t = 0.000005 s"),
        "{err}"
    );
    assert!(
        err.contains("state (q, q̇, z) = [0.0, 0.0, 0.0, -0.458"),
        "{err}"
    );
    assert_eq!(s["error_time"], 5e-6);
    assert!(
        s["error"]
            .as_str()
            .unwrap()
            .contains("non-finite state derivative")
    );
    assert_eq!(s["error_kind"], "non_finite");
    assert_eq!(rows, 1, "the row at t = 0 is kept");
    // The figures of a record with overflowing values are still drawn.
    let svg = std::fs::read_to_string(out.join("fig02_log10_e_norm.svg")).unwrap();
    assert!(svg.contains("<svg") && !svg.contains("NaN"));
}

#[test]
fn non_finite_law_input_is_a_named_fault() {
    // The TSM law sees ‖q̇‖² = ∞ in its bound W (14) first and says so.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s, _) = failing_run(&out, &absurd_force("tsm"));
    assert!(
        err.contains("control law failed at t = 0.000005 s: non-finite input"),
        "{err}"
    );
    assert_eq!(s["error_time"], 5e-6);
    assert!(s["error"].as_str().unwrap().contains("non-finite input"));
    assert_eq!(s["error_kind"], "control_non_finite");
}

#[test]
fn mass_matrix_not_positive_definite_is_a_named_fault() {
    // Each mass is finite, their sum is not: M(q0) holds ∞ and its Cholesky factor fails.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s, rows) = failing_run(
        &out,
        &[
            "plant.m0=1e308".into(),
            "plant.m=[1e308,1e308,1e308]".into(),
            "output.figures=false".into(),
        ],
    );
    assert!(
        err.contains("mass matrix M(q) not positive definite at t = 0 s"),
        "{err}"
    );
    assert_eq!(s["error_time"], 0.0);
    assert!(
        s["error"]
            .as_str()
            .unwrap()
            .contains("not positive definite")
    );
    assert_eq!(s["error_kind"], "mass_matrix_not_positive_definite");
    assert_eq!(rows, 0, "no state was accepted");
}

/// Runs `config` for 1 s with `sets`, expecting a numerical failure; returns stderr and
/// summary.json.
fn failing_robot_run(out: &Path, config_name: &str, sets: &[&str]) -> (String, Value) {
    let mut args = vec![
        "--set",
        "integrator.t_end=1",
        "--set",
        "output.figures=false",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let o = sim(&config(config_name), out, &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (err, summary)
}

#[test]
fn a_path_through_a_singularity_names_the_task_jacobian_and_the_joint() {
    // The end-effector asked to reach 6 m out: the arm stretches, its elbow straightens
    // (joint2 → 0) and the loop runs away there (the error's rate passes the cut-off's;
    // without it the step size underflows at the same instant). The cause is read where it
    // stopped.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s) = failing_robot_run(
        &out,
        "paper-urdf.toml",
        &[r#"task[0].trajectory={kind="constant", value=[6.0, 0.0]}"#],
    );
    assert!(
        err.contains("error: diverged: the loop ran away at t = 0.85"),
        "{err}"
    );
    assert_eq!(s["error_kind"], "runaway");
    assert!(
        err.contains("\n  likely cause: the task Jacobian became singular near t = 0.85"),
        "{err}"
    );
    assert!(err.contains("mostly `joint(joint2)`"), "{err}");
    let d = &s["diagnosis"];
    assert_eq!(d["cause"], "task_jacobian_singular", "{d}");
    assert_eq!(d["velocity_weakest"], "joint(joint2)", "{d}");
    let ratio = d["task_sigma_min"].as_f64().unwrap() / d["task_sigma_max"].as_f64().unwrap();
    assert!(ratio <= spacemanip_sim::SINGULAR_RATIO, "{d}");
    // The elbow is straight at the fault.
    let q = d["q"].as_array().unwrap();
    assert_eq!(q.len(), 6);
    assert!(q[4].as_f64().unwrap().abs() < 0.05, "{d}");
    assert_eq!(d["t"], s["error_time"]);
}

#[test]
fn a_free_flyer_fault_reports_the_configuration_not_the_chart() {
    // The end-effector driven 5 m up in 1 s: the thrusters saturate at 10 N and the loop
    // fails. Its state is (q, v, z) with q = (base position, unit quaternion, joints): 10 +
    // 9 + 9 numbers, not the 9 chart coordinates δ (zero at every step's start). (Without
    // the runaway cut-off, which stops the diverging loop a step before the integrator's
    // fault and reports no state.)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (err, s) = failing_robot_run(
        &out,
        "freeflyer-arm3.toml",
        &[
            r#"task[1].trajectory={kind="quintic", by=[0.0, 0.0, 5.0], duration=1.0}"#,
            "integrator.runaway=inf",
        ],
    );
    assert!(err.contains("\n  likely cause: "), "{err}");
    let message = s["error"].as_str().unwrap();
    let state: Vec<f64> = message
        .split("state (q, q̇, z) = [")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .unwrap_or_else(|| panic!("{message}"))
        .split(", ")
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(state.len(), 28, "{message}");
    let quaternion_norm = state[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((quaternion_norm - 1.0).abs() < 1e-9, "{quaternion_norm}");
    let d = &s["diagnosis"];
    let q: Vec<f64> = d["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(q.len(), 10, "{d}");
    assert!(
        (q[3..7].iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9,
        "{d}"
    );
    assert_eq!(d["cause"], "actuators_saturated", "{d}");
    let saturated = d["saturated"].as_array().unwrap();
    assert!(!saturated.is_empty(), "{d}");
    assert!(
        saturated
            .iter()
            .all(|n| n.as_str().unwrap().starts_with("thruster ")),
        "{d}"
    );
    assert!(err.contains(d["message"].as_str().unwrap()), "{err}");
}

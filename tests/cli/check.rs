//! `spacemanip check`: Theorem 1's hypotheses along a run.

use crate::common::{bin, config};

fn check(out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let o = bin()
        .arg("check")
        .arg(config("paper.toml"))
        .args(["--set", "integrator.t_end=0.3", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("first failure"));
    serde_json::from_str(&std::fs::read_to_string(out.join("check.json")).unwrap()).unwrap()
}

#[test]
fn the_papers_numbers_do_not_satisfy_the_hypotheses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let doc = check(&out, &["--estimate-a"]);
    for key in [
        "lambda_min_range",
        "b1_range",
        "b2_range",
        "r_over_w_max",
        "d_over_alpha_max",
        "hypotheses_hold",
    ] {
        assert!(doc.get(key).is_some(), "check.json lacks {key}");
    }
    assert_eq!(doc["hypotheses_hold"], false);
    // (7) fails: λ_min(Ĵ M⁻¹ Ĵᵀ) stays below a = 0.1 — even the nominal estimate of a is
    // bounded by (M⁻¹)_{x_c x_c} ≈ 0.016, since two rows of J select x_c and y_c.
    assert!(doc["lambda_min_range"][1].as_f64().unwrap() < 0.1);
    assert!(doc["a_estimate"]["a"].as_f64().unwrap() < 1.0 / 60.0);
    assert_eq!(doc["first_failure"]["eq7_a"], 0.0);
    assert!(out.join("check.csv").exists() && out.join("check_hypotheses.svg").exists());
}

#[test]
fn a_small_model_error_with_matching_constants_satisfies_them() {
    let dir = tempfile::tempdir().unwrap();
    let doc = check(
        &dir.path().join("small"),
        &[
            "--set",
            "uncertainty.sigma=1e-5",
            "--set",
            "controller.a=0.01",
            "--set",
            "controller.b1=1e-3",
            "--set",
            "controller.b2=1e-3",
            "--set",
            "controller.w1=10",
            "--set",
            "controller.w2=1",
        ],
    );
    assert_eq!(doc["hypotheses_hold"], true, "{doc}");
    assert!(doc["r_over_w_max"].as_f64().unwrap() <= 1.0);
    assert!(doc["first_failure"]["eq7_a"].is_null());
}

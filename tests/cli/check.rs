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

/// A matrix of JSON rows.
fn matrix<const R: usize, const C: usize>(v: &serde_json::Value) -> nalgebra::SMatrix<f64, R, C> {
    nalgebra::SMatrix::from_fn(|r, c| v[r][c].as_f64().unwrap())
}

/// `λ_min((A + Aᵀ)/2)`.
fn lambda_min_sym(a: &nalgebra::Matrix6<f64>) -> f64 {
    ((a + a.transpose()) * 0.5)
        .symmetric_eigen()
        .eigenvalues
        .min()
}

/// `check`'s numbers at t = 0 against the hypotheses computed here, independently, from the
/// model's `M`, `J`, `B` (`spacemanip model`, checked against Pinocchio), an explicit ΔJ, ΔB
/// and a constant force: (7) `λ_min(Ĵ M⁻¹ Ĵᵀ)`, (8) both terms, (14) `‖R‖` and `W`, (2) `‖d‖`
/// and `α`. The ranges of check.json bound every row of check.csv.
#[test]
fn check_reports_the_hypotheses_as_computed_from_the_model() {
    let q0 = "0,0,0,-0.458,2.19,-0.161";
    let o = bin()
        .args(["model", "--q", q0, "--qd", "0,0,0,0,0,0"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (mass, j, b) = (
        matrix::<6, 6>(&m["M"]),
        matrix::<6, 6>(&m["J"]),
        matrix::<6, 11>(&m["B"]),
    );
    let p = nalgebra::Vector6::from_iterator(
        m["p"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap()),
    );
    let dj = nalgebra::Matrix6::from_fn(|r, c| 0.01 * ((7 * r + c) as f64).sin());
    let db = nalgebra::SMatrix::<f64, 6, 11>::from_fn(|r, c| 0.02 * ((3 * r + 5 * c) as f64).cos());
    let toml_rows = |rows: Vec<Vec<f64>>| {
        let rows: Vec<String> = rows
            .iter()
            .map(|r| {
                format!(
                    "[{}]",
                    r.iter()
                        .map(|x| format!("{x:e}"))
                        .collect::<Vec<_>>()
                        .join(",")
                )
            })
            .collect();
        format!("[{}]", rows.join(","))
    };
    let dj_set = format!(
        "uncertainty.dJ={}",
        toml_rows(
            (0..6)
                .map(|r| (0..6).map(|c| dj[(r, c)]).collect())
                .collect()
        )
    );
    let db_set = format!(
        "uncertainty.dB={}",
        toml_rows(
            (0..6)
                .map(|r| (0..11).map(|c| db[(r, c)]).collect())
                .collect()
        )
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("explicit");
    let doc = check(
        &out,
        &[
            "--set",
            &dj_set,
            "--set",
            &db_set,
            "--set",
            "disturbance.kind=constant",
            "--set",
            "disturbance.f0=[0.3,-0.4]",
        ],
    );

    // The hypotheses at t = 0, q̇ = 0, s = 0.
    let (j_hat, b_hat) = (j + dj, b + db);
    let m_inv = mass.try_inverse().unwrap();
    let b_pinv = b_hat.transpose() * (b_hat * b_hat.transpose()).try_inverse().unwrap();
    let lambda_min = lambda_min_sym(&(j_hat * m_inv * j_hat.transpose()));
    let b1 = lambda_min_sym(&((j - j_hat) * m_inv * j_hat.transpose())).abs();
    let b2 = lambda_min_sym(&(j * m_inv * (b - b_hat) * b_pinv * j_hat.transpose())).abs();
    let j_exy = j.fixed_rows::<2>(0).into_owned();
    let force = nalgebra::Vector2::new(0.3, -0.4);
    let d = j_exy.transpose() * force;
    let alpha = j_exy.svd(false, false).singular_values.max() * 1.0;
    // (26) at t = 0: p_d = (0.7077, 0.5538, π/2, 0, 0, 0), ṗ_d = 0,
    // p̈_d = (0.02, 2 · 0.05 · π 0.02 / 6, 0, 0.02, 0, 0); ė(0) = 0, so ż = ω0 sig(e)^{3/5}.
    let pd = nalgebra::Vector6::new(0.7077, 0.5538, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
    let pdd = nalgebra::Vector6::new(
        0.02,
        0.1 * std::f64::consts::PI * 0.02 / 6.0,
        0.0,
        0.02,
        0.0,
        0.0,
    );
    let z_dot = (p - pd).map(|e| 2.0 * e.signum() * e.abs().powf(0.6));
    let r = j * m_inv * d - pdd + z_dot;
    let w = 0.02 * alpha + (z_dot - pdd).norm();

    let csv = std::fs::read_to_string(out.join("check.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let first = &rows[0];
    assert_eq!(first[col("t")], 0.0);
    let close = |got: f64, want: f64, what: &str| {
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1e-12),
            "{what}: check says {got:e}, computed {want:e}"
        );
    };
    close(first[col("lambda_min")], lambda_min, "(7) λ_min");
    close(first[col("b1_term")], b1, "(8) b1 term");
    close(first[col("b2_term")], b2, "(8) b2 term");
    close(first[col("d_norm")], d.norm(), "(2) ‖d‖");
    close(first[col("alpha")], alpha, "(2) α");
    close(first[col("r_norm")], r.norm(), "(14) ‖R‖");
    close(first[col("W")], w, "(14) W");
    close(
        first[col("tight_margin")],
        lambda_min - b1 - b2,
        "λ_min − b1 − b2",
    );
    assert_eq!(
        (first[col("a")], first[col("b1")], first[col("b2")]),
        (0.1, 0.03, 0.06)
    );

    // The summary's ranges bound every recorded row, and its ratios are the rows' maxima at
    // least; (2) holds with ‖F‖ = 0.5 N < F_bound = 1 N, (7) does not (λ_min ≈ 0.01 < a).
    let range = |key: &str| (doc[key][0].as_f64().unwrap(), doc[key][1].as_f64().unwrap());
    for (key, column) in [
        ("lambda_min_range", "lambda_min"),
        ("b1_range", "b1_term"),
        ("b2_range", "b2_term"),
    ] {
        let (lo, hi) = range(key);
        for row in &rows {
            assert!(lo <= row[col(column)] && row[col(column)] <= hi, "{key}");
        }
    }
    let max_ratio = |a: &str, b: &str| {
        rows.iter()
            .map(|r| r[col(a)] / r[col(b)])
            .fold(0.0, f64::max)
    };
    assert!(doc["r_over_w_max"].as_f64().unwrap() >= max_ratio("r_norm", "W"));
    let d_over_alpha = doc["d_over_alpha_max"].as_f64().unwrap();
    assert!(d_over_alpha >= max_ratio("d_norm", "alpha") && d_over_alpha <= 0.5 + 1e-12);
    assert_eq!(doc["first_failure"]["eq2_alpha"], serde_json::Value::Null);
    assert_eq!(doc["first_failure"]["eq7_a"], 0.0);
}

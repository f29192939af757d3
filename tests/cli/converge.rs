//! `spacemanip converge`: the table and files, on a short horizon.

use crate::common::{bin, config};

#[test]
fn converge_reports_every_setting_against_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("conv");
    let o = bin()
        .arg("converge")
        .arg(config("paper.toml"))
        .args([
            "--set",
            "integrator.t_end=1",
            "--reference-dt",
            "4e-6",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("converge.json")).unwrap()).unwrap();
    let settings = doc["settings"].as_array().unwrap();
    // The reference, its cross-check, six Rosenbrock, three RK4 and two DOPRI5 settings.
    assert_eq!(settings.len(), 13);
    assert_eq!(settings[0]["role"], "reference");
    assert_eq!(settings[0]["setting"], "rk4 dt=4e-6");
    assert_eq!(settings[1]["role"], "cross-check");
    assert_eq!(settings[1]["setting"], "rk4 dt=8e-6");
    assert_eq!(settings[0]["rel_diff_at"]["1"], 0.0);
    assert!(
        doc["reference"]["disagreement"].as_f64().unwrap() <= 1e-4,
        "{}",
        doc["reference"]
    );
    // The tightest Rosenbrock setting agrees with the reference at t = 1 s to 0.1 %.
    let tight = settings
        .iter()
        .find(|s| s["setting"].as_str().unwrap().contains("rtol=1e-7"))
        .unwrap();
    assert!(
        tight["rel_diff_at"]["1"].as_f64().unwrap() < 1e-3,
        "{tight}"
    );
    // RK4 just outside its stability region (1.1 times the stable step) is flagged as
    // unstable, with the guard's warning printed, not silently accepted.
    let rk4: Vec<&serde_json::Value> = settings
        .iter()
        .filter(|s| s["role"] == "setting" && s["setting"].as_str().unwrap().starts_with("rk4"))
        .collect();
    assert_eq!(rk4.len(), 3);
    assert_eq!(rk4[0]["status"], "unstable", "{}", rk4[0]);
    assert!(!rk4[0]["warnings"].as_array().unwrap().is_empty());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("outside the stability region"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for inside in &rk4[1..] {
        assert_ne!(inside["status"], "unstable", "{inside}");
    }
    // DOPRI5 on this stiff loop: both tolerances run stable, agree with the reference to
    // 0.1 % at t = 1 s, and say that stability sets their step (its guard's stable step
    // under its own key).
    let dopri5: Vec<&serde_json::Value> = settings
        .iter()
        .filter(|s| s["setting"].as_str().unwrap().starts_with("dopri5"))
        .collect();
    assert_eq!(dopri5.len(), 2);
    for s in &dopri5 {
        assert_eq!(s["status"], "ok", "{s}");
        assert!(s["rel_diff_at"]["1"].as_f64().unwrap() < 1e-3, "{s}");
        assert!(s["dt_stable_dopri5"].as_f64().unwrap() > 0.0, "{s}");
        let warnings = s["warnings"].as_array().unwrap();
        assert!(
            warnings.iter().any(|w| w["message"]
                .as_str()
                .unwrap()
                .starts_with("dopri5: the step is limited by stability")),
            "{s}"
        );
    }
    // The scenario's own warning (its absolute σ against J(q0)) is said once, not per run.
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        stderr.matches("uncertainty.sigma = 0.1 is 18 %").count(),
        1,
        "{stderr}"
    );
    assert!(
        std::fs::read_to_string(out.join("converge.csv"))
            .unwrap()
            .lines()
            .count()
            == 14
    );
}

/// Issue 25: a reference step outside RK4's stability region is refused with the guard's
/// stable step (exit 2), and without `--reference-dt` the step is chosen inside it.
#[test]
fn issue_25_converge_refuses_an_unstable_reference_and_chooses_a_stable_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("unstable");
    let o = bin()
        .arg("converge")
        .arg(config("paper.toml"))
        .args([
            "--set",
            "integrator.t_end=0.5",
            "--reference-dt",
            "3e-5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--reference-dt")
            && err.contains("stability region")
            && err.contains("stable step is"),
        "{err}"
    );
    // Chosen: half the guard's stable step at t = 0, which the run confirms.
    let out = dir.path().join("auto");
    let o = bin()
        .arg("converge")
        .arg(config("paper.toml"))
        .args(["--set", "integrator.t_end=0.2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("converge.json")).unwrap()).unwrap();
    let reference = &doc["settings"][0];
    let dt: f64 = reference["setting"].as_str().unwrap()["rk4 dt=".len()..]
        .parse()
        .unwrap();
    let stable = doc["reference"]["dt_stable_rk4"].as_f64().unwrap();
    assert!(2.0 * dt <= stable, "dt {dt} vs stable step {stable}");
    assert!(
        dt > 0.2 * stable,
        "dt {dt} needlessly small against {stable}"
    );
}

/// Issue 25: when the RK4 reference would exceed its budget, the reference is the tight
/// Rosenbrock pair, cross-checked.
#[test]
fn issue_25_converge_falls_back_to_a_rosenbrock_reference_beyond_the_budget() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("budget");
    let o = bin()
        .arg("converge")
        .arg(config("paper.toml"))
        .args([
            "--set",
            "integrator.t_end=0.2",
            "--reference-max-steps",
            "1000",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--reference-max-steps 1000"));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("converge.json")).unwrap()).unwrap();
    assert_eq!(
        doc["reference"]["setting"],
        "rosenbrock rtol=1e-10 atol=1e-14"
    );
    assert_eq!(
        doc["reference"]["cross_check"],
        "rosenbrock rtol=1e-9 atol=1e-13"
    );
}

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
    assert_eq!(settings.len(), 10);
    assert_eq!(settings[0]["rel_diff_at"]["1"], 0.0);
    // The tightest Rosenbrock setting agrees with the reference at t = 1 s to 0.1 %.
    let tight = settings
        .iter()
        .find(|s| s["setting"].as_str().unwrap().contains("rtol=1e-7"))
        .unwrap();
    assert!(
        tight["rel_diff_at"]["1"].as_f64().unwrap() < 1e-3,
        "{tight}"
    );
    // RK4 just outside its stability region is flagged, not silently accepted.
    let outside = settings
        .iter()
        .find(|s| s["setting"] == "rk4 dt=1.2e-5")
        .unwrap();
    assert!(
        !outside["warnings"].as_array().unwrap().is_empty(),
        "{outside}"
    );
    assert!(
        std::fs::read_to_string(out.join("converge.csv"))
            .unwrap()
            .lines()
            .count()
            == 11
    );
}

//! `spacemanip compare`: the paper's law against the baselines on a short horizon.

use crate::common::{bin, config};

#[test]
fn compare_writes_table_and_overlays() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let o = bin()
        .arg("compare")
        .arg(config("paper.toml"))
        .arg(config("baseline-transpose-pd.toml"))
        .arg(config("baseline-computed-torque.toml"))
        .args([
            "--set",
            "integrator.t_end=0.5",
            "--set",
            "uncertainty.sigma=0",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    for name in ["paper", "baseline-transpose-pd", "baseline-computed-torque"] {
        assert!(table.contains(name), "{table}");
    }
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 4);
    assert!(rows[1].starts_with("paper,tsm,ok"));
    assert!(rows[2].starts_with("baseline-transpose-pd,transpose-pd,ok"));
    assert!(rows[3].starts_with("baseline-computed-torque,computed-torque,ok"));
    for f in ["compare_log10_e_norm", "compare_thrust_max"] {
        assert!(out.join(format!("{f}.svg")).exists() && out.join(format!("{f}.png")).exists());
    }
    // The three controllers produce different closed loops.
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let finals: Vec<f64> = doc["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["e_norm_final"].as_f64().unwrap())
        .collect();
    assert!(finals[0] != finals[1] && finals[1] != finals[2]);
}

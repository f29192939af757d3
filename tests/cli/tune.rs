//! `spacemanip tune`: a tiny random search, ranked by margin.

use crate::common::{bin, config};

#[test]
fn tune_ranks_candidates_by_margin() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tune");
    let o = bin()
        .arg("tune")
        .arg(config("paper.toml"))
        .args(["--samples", "2", "--seeds", "1"])
        .args([
            "--set",
            "integrator.t_end=3.2",
            "--set",
            "integrator.rtol=1e-4",
            "--set",
            "integrator.atol=1e-8",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("tune.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 3, "the scenario's gains and two samples");
    assert!(rows.iter().any(|r| r[1] == "scenario"));
    let margins: Vec<f64> = rows.iter().map(|r| r[7].parse().unwrap()).collect();
    assert!(margins.windows(2).all(|w| w[0] >= w[1]), "{margins:?}");
    // A non-TSM scenario is bad input.
    let o = bin()
        .arg("tune")
        .arg(config("baseline-transpose-pd.toml"))
        .arg("--out")
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        !dir.path().join("x").exists(),
        "nothing written on bad input"
    );
}

//! `spacemanip model`: the JSON keys and values against the Pinocchio reference.

use crate::common::bin;

#[test]
fn model_json_matches_pinocchio_state() {
    let text = std::fs::read_to_string(
        crate::common::root().join("crates/model/tests/data/dynamics_pinocchio.json"),
    )
    .unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let st = &reference["states"][3];
    let join = |v: &serde_json::Value| {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let o = bin()
        .args(["model", "--q", &join(&st["q"]), "--qd", &join(&st["qd"])])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "M",
        "c_qd",
        "p",
        "J",
        "Jdot_qd",
        "B",
        "momentum",
        "kinetic_energy",
    ] {
        assert!(doc.get(key).is_some(), "missing {key}");
    }
    for r in 0..6 {
        for c in 0..6 {
            let got = doc["M"][r][c].as_f64().unwrap();
            let want = st["M"][r][c].as_f64().unwrap();
            assert!((got - want).abs() < 1e-12);
        }
        let got = doc["c_qd"][r].as_f64().unwrap();
        assert!((got - st["c_qd"][r].as_f64().unwrap()).abs() < 1e-12);
    }
    assert_eq!(doc["B"].as_array().unwrap().len(), 6);
    assert_eq!(doc["B"][0].as_array().unwrap().len(), 11);
}

#[test]
fn bad_state_is_exit_2() {
    let o = bin()
        .args(["model", "--q", "1,2,3", "--qd", "0,0,0,0,0,0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--q"));
}

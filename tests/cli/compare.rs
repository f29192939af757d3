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
    // Neither baseline holds the error it starts with (2.7e-4 m; the unknown force pushes
    // them off): by the divergence rule of `RunEnd`, they diverged.
    assert!(
        rows[2].starts_with("baseline-transpose-pd,transpose-pd,diverged"),
        "{}",
        rows[2]
    );
    assert!(
        rows[3].starts_with("baseline-computed-torque,computed-torque,diverged"),
        "{}",
        rows[3]
    );
    for f in ["compare_log10_e_norm", "compare_thrust_max"] {
        assert!(out.join(format!("{f}.svg")).exists() && out.join(format!("{f}.png")).exists());
    }
    // Each column is the scenario's own run: compare.json's entries are what `sim` writes
    // for the same scenario and overrides (apart from the wall time and the label).
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let entries = doc["scenarios"].as_array().unwrap();
    for (entry, name) in entries.iter().zip([
        "paper.toml",
        "baseline-transpose-pd.toml",
        "baseline-computed-torque.toml",
    ]) {
        let single = dir.path().join(name);
        let o = crate::common::sim(
            &config(name),
            &single,
            &[
                "--set",
                "integrator.t_end=0.5",
                "--set",
                "uncertainty.sigma=0",
                "--set",
                "output.figures=false",
            ],
        );
        assert!(o.status.success());
        let mut want: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap())
                .unwrap();
        let mut got = entry.clone();
        for v in [&mut want, &mut got] {
            let m = v.as_object_mut().unwrap();
            m.remove("wall_s");
            m.remove("label");
            m["scenario"]["output"]["figures"] = false.into();
        }
        assert_eq!(got, want, "{name}");
    }
    // Without model error, the TSM law tracks an order of magnitude better than either
    // baseline after 0.5 s (docs/results.md: four to five orders at 3 s).
    let final_e = |k: usize| entries[k]["e_norm_final"].as_f64().unwrap();
    assert!(10.0 * final_e(0) < final_e(1) && 10.0 * final_e(0) < final_e(2));
}

/// `compare` and `check` with a flight computer (issue 27): each compared run goes through
/// it (on/off thrust of 0 or 0.5 N, the propellant of its valves in compare.json), and the
/// hypotheses are evaluated along the true state at every accepted step of a sampled run.
#[test]
fn compare_and_check_fly_the_flight_computer() {
    use crate::common::{ON_OFF_50_HZ, PD_SHORT};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let o = bin()
        .arg("compare")
        .arg(config("baseline-transpose-pd.toml"))
        .arg(config("baseline-computed-torque.toml"))
        .args(&PD_SHORT[2..])
        .args(["--set", ON_OFF_50_HZ, "--set", "flight.isp=65", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let runs = doc["scenarios"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for s in runs {
        let f = &s["flight"];
        assert_eq!(f["thrusters"], "on-off", "{s}");
        let propellant = f["propellant_kg"]["total"].as_f64().unwrap();
        let impulse = f["impulse"]["total"].as_f64().unwrap();
        assert!(propellant > 0.0);
        assert!((propellant - impulse / (65.0 * 9.80665)).abs() <= 1e-15 * impulse);
        assert_eq!(s["thrust_max"].as_f64(), Some(0.5), "{s}");
        assert_eq!(s["thrust_min"].as_f64(), Some(0.0), "{s}");
    }
    // The TSM law needs a computer of ≳ 200 kHz (docs/results.md): checked on one.
    let out = dir.path().join("check");
    let o = bin()
        .arg("check")
        .arg(config("paper.toml"))
        .args([
            "--set",
            "integrator.t_end=0.02",
            "--set",
            "flight={rate=200000}",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("check.json")).unwrap()).unwrap();
    assert_eq!(doc["status"], "ok");
    // Every accepted step is a sample of the hypotheses: at least one per sample of the
    // computer (4000 in 0.02 s), the integrator landing on each.
    let samples = doc["samples"].as_u64().unwrap();
    assert!(samples > 4000, "{samples}");
    assert_eq!(doc["run"]["t_final"].as_f64(), Some(0.02));
}

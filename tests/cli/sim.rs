//! `spacemanip sim` on short horizons: outputs, overrides, determinism, failures.

use crate::common::{config, sim, stderr};

const SHORT: &[&str] = &[
    "--set",
    "integrator.t_end=0.2",
    "--set",
    "output.record_interval=0.01",
];

fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn paper_scenario_short_horizon_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = sim(&config("paper.toml"), &out, SHORT);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 6 + 6 + 6 + 3 + 11 + 11 + 2);
    assert_eq!(header[0], "t");
    assert_eq!(header[19], "e_norm");
    assert_eq!(*header.last().unwrap(), "F2");
    assert_eq!(lines.count(), 21, "rows at t = 0, 0.01, …, 0.2");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "ok");
    assert!(s["error"].is_null() && s["error_kind"].is_null());
    assert!(s["steps"].as_u64().unwrap() > 0);
    assert!(s["rhs_evaluations"].as_u64().unwrap() > s["steps"].as_u64().unwrap());
    for key in [
        "e_norm_max_after_3s",
        "thrust_min",
        "thrust_max",
        "thrust_max_after_0_1s",
        "joint_torque_absmax",
        "wrench_mismatch_max",
        "wall_s",
        "seed",
        "scenario",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["scenario"]["integrator"]["t_end"], 0.2);
    // ‖e‖ starts near 2.7e-4 (SPEC) and the controller reduces it.
    let e0: f64 = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(19)
        .unwrap()
        .parse()
        .unwrap();
    assert!((e0 - 2.74e-4).abs() < 1e-5, "{e0}");
    for fig in ["fig02_log10_e_norm", "fig03_v1", "fig13_v11", "fig15_F2"] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{fig}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{}",
                p.display()
            );
        }
    }
}

#[test]
fn existing_output_needs_force_and_same_seed_gives_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let args: Vec<&str> = SHORT
        .iter()
        .copied()
        .chain(["--set", "output.figures=false"])
        .collect();
    assert!(sim(&config("paper.toml"), &a, &args).status.success());
    let again = sim(&config("paper.toml"), &a, &args);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("--force"));
    let forced: Vec<&str> = args.iter().copied().chain(["--force"]).collect();
    assert!(sim(&config("paper.toml"), &a, &forced).status.success());
    assert!(sim(&config("paper.toml"), &b, &args).status.success());
    let ca = std::fs::read(a.join("timeseries.csv")).unwrap();
    let cb = std::fs::read(b.join("timeseries.csv")).unwrap();
    assert_eq!(ca, cb, "same scenario and seed must give the same bytes");
    let mut ja = read_json(&a.join("summary.json"));
    let mut jb = read_json(&b.join("summary.json"));
    ja["wall_s"] = 0.into();
    jb["wall_s"] = 0.into();
    assert_eq!(ja, jb);
    // Another seed draws another force and model error.
    let c = dir.path().join("c");
    let other: Vec<&str> = args.iter().copied().chain(["--set", "seed=2"]).collect();
    assert!(sim(&config("paper.toml"), &c, &other).status.success());
    assert_ne!(ca, std::fs::read(c.join("timeseries.csv")).unwrap());
}

#[test]
fn explicit_model_error_and_constant_force_are_used() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let dj = format!("uncertainty.dJ=[{}]", ["[0,0,0,0,0,0]"; 6].join(","));
    let db = format!(
        "uncertainty.dB=[{}]",
        ["[0,0,0,0,0,0,0,0,0,0,0]"; 6].join(",")
    );
    let args: Vec<&str> = SHORT
        .iter()
        .copied()
        .chain([
            "--set",
            &dj,
            "--set",
            &db,
            "--set",
            "disturbance.kind=constant",
            "--set",
            "disturbance.f0=[0.3,0.5]",
        ])
        .chain(["--set", "output.figures=false"])
        .collect();
    let o = sim(&config("paper.toml"), &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read_json(&out.join("summary.json"));
    // ΔB = 0: clip-and-double reproduces the commanded wrench exactly.
    assert!(
        s["wrench_mismatch_max"].as_f64().unwrap() < 1e-12,
        "{}",
        s["wrench_mismatch_max"]
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(csv.lines().skip(1).all(|l| l.ends_with(",3e-1,5e-1")));
}

#[test]
fn rk4_outside_its_stability_region_is_refused_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args: Vec<&str> = SHORT
        .iter()
        .copied()
        .chain([
            "--set",
            "integrator.method=rk4",
            "--set",
            "integrator.dt=1e-4",
            "--set",
            "output.figures=false",
        ])
        .collect();
    let o = sim(&config("paper.toml"), &out, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("dt = 1e-4") && err.contains("largest stable step"),
        "{err}"
    );
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "failed");
    assert_eq!(s["error_time"], 0.0);
    assert_eq!(s["error_kind"], "unstable_step");
}

#[test]
fn a_typo_is_named_with_a_suggestion_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = sim(
        &config("paper.toml"),
        &dir.path().join("x"),
        &["--set", "controller.epss=0.1"],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("controller.epss") && err.contains("did you mean `eps`"),
        "{err}"
    );
    assert!(
        !dir.path().join("x").exists(),
        "nothing written on bad input"
    );
}

#[test]
fn figures_are_byte_identical_for_the_same_seed() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let args = &["--set", "integrator.t_end=0.05"];
    assert!(sim(&config("paper.toml"), &a, args).status.success());
    assert!(sim(&config("paper.toml"), &b, args).status.success());
    let mut figures = 0;
    for e in std::fs::read_dir(&a).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".svg") || name.ends_with(".png") || name.ends_with(".csv") {
            let (fa, fb) = (std::fs::read(a.join(&name)), std::fs::read(b.join(&name)));
            assert_eq!(fa.unwrap(), fb.unwrap(), "{name} differs between runs");
            figures += 1;
        }
    }
    // fig02, fig03–fig10, fig11–fig13, fig14–fig15, as SVG and PNG, and the CSV.
    assert_eq!(figures, 2 * 14 + 1);
}

#[test]
fn force_replaces_a_previous_run_and_keeps_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let short = &["--set", "integrator.t_end=0.02"];
    assert!(sim(&config("paper.toml"), &out, short).status.success());
    assert!(out.join("fig03_v1.svg").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let refused = sim(&config("paper.toml"), &out, short);
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        out.join("fig03_v1.svg").exists(),
        "nothing touched without --force"
    );
    let again = sim(
        &config("paper.toml"),
        &out,
        &[
            "--set",
            "integrator.t_end=0.01",
            "--set",
            "output.figures=false",
            "--force",
        ],
    );
    assert!(again.status.success(), "{}", stderr(&again));
    // No figure of the old run beside the new time series.
    assert!(!out.join("fig03_v1.svg").exists());
    assert!(!out.join("fig02_log10_e_norm.png").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["scenario"]["integrator"]["t_end"], 0.01);
}

#[test]
fn exit_codes_are_documented_in_help_and_readme() {
    let codes = [
        "0 success",
        "2 bad input",
        "3 numerical failure",
        "1 anything else",
    ];
    for args in [&["--help"][..], &["sim", "--help"]] {
        let o = crate::common::bin().args(args).output().unwrap();
        assert!(o.status.success());
        let help = String::from_utf8_lossy(&o.stdout);
        for c in codes {
            assert!(help.contains(c), "{args:?} lacks {c:?}");
        }
    }
    let readme = std::fs::read_to_string(crate::common::root().join("README.md")).unwrap();
    let readme = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    for c in codes {
        assert!(readme.contains(c), "README lacks {c:?}");
    }
}

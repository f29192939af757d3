//! `spacemanip sim` on short horizons: outputs, overrides, determinism, failures.

use crate::common::{ON_OFF_50_HZ, PD_SHORT, config, sim, stderr};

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
    // ‖e‖ starts near 2.7e-4 (docs/interpretation.md) and the controller reduces it.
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

/// The columns of `timeseries.csv`: the header and the rows as numbers.
fn timeseries(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The paper's scenario run to its end (25 s): the first claim holds (as the paper's Fig. 2
/// says), the second does not for this realisation (thrusters reach 2.36 N); the summary
/// agrees with the time series it was written beside.
#[test]
fn paper_scenario_to_25_s_holds_the_first_claim_and_not_the_second() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let o = crate::common::bin()
        .arg("sim")
        .arg(config("paper.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--set", "output.figures=false"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "ok");
    assert_eq!(s["t_final"], 25.0);
    assert_eq!(s["claims"]["e_norm_le_1e-6_after_3s"], true, "{s}");
    assert_eq!(s["claims"]["thrust_in_0_1_N"], false, "{s}");
    assert!(
        stderr(&o).contains(
            "paper's claims: ||e|| <= 1e-6 for t >= 3 s: holds; 0 <= v_i <= 1 N: does NOT hold"
        ),
        "{}",
        stderr(&o)
    );
    // The summary is measured on every accepted step, the CSV on every 10 ms: the summary's
    // extremes bound the recorded ones, and the claims follow from them.
    let (header, rows) = timeseries(&out.join("timeseries.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (t, e) = (col("t"), col("e_norm"));
    let e_max_csv = rows
        .iter()
        .filter(|r| r[t] >= 3.0)
        .map(|r| r[e])
        .fold(0.0, f64::max);
    let e_max = s["e_norm_max_after_3s"].as_f64().unwrap();
    assert!(
        e_max >= e_max_csv && e_max <= 1e-6,
        "{e_max} vs {e_max_csv}"
    );
    let thrust_csv = rows
        .iter()
        .flat_map(|r| (1..=8).map(|i| r[col(&format!("v{i}"))]))
        .fold(f64::NEG_INFINITY, f64::max);
    let thrust_max = s["thrust_max"].as_f64().unwrap();
    assert!(thrust_csv > 1.0 && thrust_max >= thrust_csv, "{thrust_max}");
    // ‖e(0)‖ ≈ 2.7e-4 (docs/interpretation.md: the run starts next to the trajectory).
    assert!((rows[0][e] - 2.7446e-4).abs() < 1e-8, "{}", rows[0][e]);
    // Regression snapshot (this implementation's values, docs/results.md; no independent
    // reference exists for them): ‖e‖ at 1, 3, 10, 25 s and the largest thrust.
    for (k, want) in [
        ("1", 5.9891e-5),
        ("3", 1.2083e-7),
        ("10", 2.6700e-8),
        ("25", 2.8711e-9),
    ] {
        let got = s["e_norm_at"][k].as_f64().unwrap();
        assert!((got / want - 1.0).abs() < 1e-4, "‖e‖({k} s) = {got:e}");
    }
    assert!((thrust_max - 2.3586).abs() < 1e-4, "{thrust_max}");
    assert!((e_max - 1.8799e-7).abs() < 1e-11, "{e_max:e}");
}

/// Issue 14: a run that ends before 3 s has no data for the tracking claim — `null` and
/// "not evaluated", not `false` and `0.0` — and a Monte Carlo of such runs counts them
/// neither as successes nor as failures. The thrust claim is still evaluated.
#[test]
fn issue_14_a_run_ending_before_3_s_leaves_the_tracking_claim_unevaluated() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("short");
    let o = crate::common::bin()
        .arg("sim")
        .arg(config("paper.toml"))
        .arg("--out")
        .arg(&out)
        .args(SHORT)
        .args(["--set", "output.figures=false"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read_json(&out.join("summary.json"));
    assert!(s["claims"]["e_norm_le_1e-6_after_3s"].is_null(), "{s}");
    assert!(s["e_norm_max_after_3s"].is_null(), "{s}");
    assert_eq!(s["claims"]["thrust_in_0_1_N"], true);
    assert!(
        stderr(&o).contains("||e|| <= 1e-6 for t >= 3 s: not evaluated (the run ends at 0.2 s"),
        "{}",
        stderr(&o)
    );

    let mc = dir.path().join("mc");
    let o = crate::common::bin()
        .arg("mc")
        .arg(config("paper.toml"))
        .args(["--runs", "4", "--out"])
        .arg(&mc)
        .args(SHORT)
        .args(["--set", "output.figures=false"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = read_json(&mc.join("summary.json"));
    let tracking = &m["success"]["e_norm_le_1e-6_after_3s"];
    // Run 2's model error makes the loop lose the trajectory (‖e‖ 2.7e-4 → 1.2e-2 m in
    // 0.2 s): diverged, and so it fails the claims; the other three leave tracking open.
    assert_eq!(m["statuses"]["failed"], 0);
    assert_eq!(m["statuses"]["diverged"], 1);
    assert_eq!(
        (tracking["n"].as_u64(), tracking["successes"].as_u64()),
        (Some(1), Some(0))
    );
    assert_eq!(tracking["not_evaluated"], 3);
    assert_eq!(m["success"]["thrust_in_0_1_N"]["n"], 4);
    let runs = std::fs::read_to_string(mc.join("runs.csv")).unwrap();
    let header: Vec<&str> = runs.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in runs.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let diverged = f[col("status")] == "diverged";
        assert_eq!(f[col("run")] == "2", diverged, "{line}");
        assert_eq!(f[col("e_norm_max_after_3s")], "NaN", "{line}");
        assert_eq!(
            f[col("converged")],
            if diverged { "false" } else { "" },
            "{line}"
        );
    }
}

/// A valid replay file read end to end: the force columns of the time series are the
/// replayed values, zero-order held from each sample time (times relative to the scenario
/// file's directory), and the loop feels them.
#[test]
fn a_replayed_force_reaches_the_plant_as_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let samples = [(0.0, 0.3, 0.5), (0.055, -1.0, 0.25), (0.12, 2.0, -0.75)];
    let mut csv = String::from("t,F1,F2\n");
    for (t, f1, f2) in samples {
        csv.push_str(&format!("{t},{f1},{f2}\n"));
    }
    std::fs::create_dir(dir.path().join("data")).unwrap();
    std::fs::write(dir.path().join("data/force.csv"), csv).unwrap();
    let scenario = dir.path().join("replay.toml");
    std::fs::write(
        &scenario,
        "name = \"replay\"\n[disturbance]\nkind = \"replay\"\nfile = \"data/force.csv\"\n\
         [integrator]\nmethod = \"rk4\"\ndt = 5e-6\nt_end = 0.2\n[output]\nrecord_interval = 0.005\nfigures = false\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let o = sim(&scenario, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = timeseries(&out.join("timeseries.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 41);
    for r in &rows {
        let t = r[col("t")];
        let &(_, f1, f2) = samples
            .iter()
            .rev()
            .find(|(ts, ..)| *ts <= t + 1e-12)
            .unwrap();
        assert_eq!((r[col("F1")], r[col("F2")]), (f1, f2), "t = {t}");
    }
    // The same run under the first sample held throughout (fixed steps, so the step sequence
    // is the same): identical until the first jump, different after it.
    let constant = dir.path().join("constant");
    let o = sim(
        &scenario,
        &constant,
        &[
            "--set",
            "disturbance.kind=constant",
            "--set",
            "disturbance.f0=[0.3,0.5]",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, held) = timeseries(&constant.join("timeseries.csv"));
    let e = col("e_norm");
    for (a, b) in rows.iter().zip(&held) {
        if a[0] <= 0.055 {
            assert_eq!(a[e], b[e], "t = {}", a[0]);
        }
    }
    let last = rows.len() - 1;
    assert!((rows[last][e] - held[last][e]).abs() > 1e-3 * held[last][e]);
}

/// `[flight]` with on/off PWM thrusters (issue 27): `timeseries.csv` holds the true and the
/// measured state, the held command, the demand and the modulated and applied thrust; every
/// applied thrust is 0 or `max_force`; the held command is constant between application
/// instants; `summary.json` has the propellant; and the same seed gives the same bytes.
#[test]
fn flight_computer_outputs_measured_state_modulated_thrust_and_propellant() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        PD_SHORT,
        &[
            "--set",
            "output.figures=false",
            "--set",
            ON_OFF_50_HZ,
            "--set",
            "flight.isp=65",
            "--set",
            "flight.sensors={base_position_sigma=1e-4, joint_rate_sigma=1e-3}",
        ],
    ]
    .concat();
    let out = dir.path().join("run");
    let o = sim(&config("paper.toml"), &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let (v1, vcmd1, xim1, dem1, mod1) = (
        col("v1"),
        col("vcmd1"),
        col("xim1"),
        col("dem_1"),
        col("mod_1"),
    );
    let period = 0.02;
    let mut fired = 0;
    for (k, r) in rows.iter().enumerate() {
        for i in 0..8 {
            assert!(
                r[v1 + i] == 0.0 || r[v1 + i] == 0.5,
                "row {k}: v{} = {}",
                i + 1,
                r[v1 + i]
            );
            // No rise time: the applied thrust is the modulated one.
            assert_eq!(r[v1 + i], r[mod1 + i]);
            fired += usize::from(r[v1 + i] > 0.0);
        }
        // The demand is the held command after clip-and-double.
        assert_eq!(r[dem1], 2.0 * r[vcmd1].max(0.0));
    }
    assert!(fired > 10, "{fired}");
    // Constant between applications (k T + 0.004 s), changing across them.
    let window = |t: f64| ((t - 0.004) / period + 1e-9).floor() as i64;
    let mut changes = 0;
    for w in rows.windows(2) {
        let same = window(w[0][0]) == window(w[1][0]);
        let cmd = |r: &Vec<f64>| r[vcmd1..vcmd1 + 11].to_vec();
        if same {
            assert_eq!(
                cmd(&w[0]),
                cmd(&w[1]),
                "held command moved at t = {}",
                w[1][0]
            );
        } else if cmd(&w[0]) != cmd(&w[1]) {
            changes += 1;
        }
    }
    assert!(changes >= 10, "{changes}");
    // The measured base position differs from the true one by the noise, held per sample.
    let q1 = col("q1");
    assert!(rows.iter().skip(1).any(|r| r[xim1] != r[q1]));
    let s = read_json(&out.join("summary.json"));
    let f = &s["flight"];
    let total = f["propellant_kg"]["total"].as_f64().unwrap();
    let impulse = f["impulse"]["total"].as_f64().unwrap();
    assert!(total > 0.0);
    assert!((total - impulse / (65.0 * 9.80665)).abs() < 1e-15 * impulse.max(1.0) + 1e-18);
    // Determinism: the same scenario and seed, the same bytes.
    let again = dir.path().join("again");
    assert!(sim(&config("paper.toml"), &again, &args).status.success());
    assert_eq!(
        csv,
        std::fs::read_to_string(again.join("timeseries.csv")).unwrap()
    );
}

/// The runaway cut-off (issue 27): the paper's gains on a 1 kHz flight computer run away
/// within milliseconds; the run stops as `diverged` (kind `runaway`, exit 3) at the first
/// step whose `‖e‖` passes `1000 × max(‖e(0)‖, 1e-3)`, instead of following the state with
/// millions of ever smaller steps; `integrator.runaway = inf` turns it off.
#[test]
fn a_run_that_runs_away_stops_there_as_diverged() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = [
        "--set",
        "integrator.t_end=0.1",
        "--set",
        "output.figures=false",
        "--set",
        "flight={rate=1000}",
    ];
    let o = sim(&config("paper.toml"), &out, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("diverged: the loop ran away at t = "),
        "{}",
        stderr(&o)
    );
    // The cause is read where the run stopped: nothing singular or saturated, the sampled
    // loop's own dynamics.
    assert!(
        stderr(&o).contains("likely cause: no singular Jacobian"),
        "{}",
        stderr(&o)
    );
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "diverged");
    assert_eq!(s["error_kind"], "runaway");
    assert_eq!(s["diagnosis"]["cause"], "not_identified");
    let e0 = s["e_norm_initial"].as_f64().unwrap();
    let bound = 1e3 * e0.max(1e-3);
    let t_final = s["t_final"].as_f64().unwrap();
    let e_final = s["e_norm_final"].as_f64().unwrap();
    assert!(t_final < 0.01, "{t_final}");
    // The stop passed the error's bound or its rate's (bound / 1 ms), as the message says.
    let message = s["error"].as_str().unwrap();
    let number_after = |key: &str| -> f64 {
        let rest = &message[message.find(key).unwrap_or_else(|| panic!("{message}")) + key.len()..];
        rest.split([' ', ')']).next().unwrap().parse().unwrap()
    };
    let e_dot = number_after("‖ė‖ = ");
    let rate_bound = bound / 1e-3;
    assert!(
        e_final > bound || e_dot > rate_bound,
        "{e_final} <= {bound} and {e_dot} <= {rate_bound}"
    );
    // The step before passed nothing: at most one step past a bound, within a factor the
    // step's growth allows.
    assert!(
        e_final < 10.0 * bound && e_dot < 10.0 * rate_bound,
        "{message}"
    );
    // A larger factor follows the same run further (`inf`: to the end, never stopped).
    let later = dir.path().join("later");
    let mut args_later = args.to_vec();
    args_later.extend(["--set", "integrator.runaway=1e4"]);
    let o = sim(&config("paper.toml"), &later, &args_later);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let s = read_json(&later.join("summary.json"));
    assert_eq!(s["error_kind"], "runaway");
    assert!(s["t_final"].as_f64().unwrap() > t_final);
}

/// `integrator.method = "dopri5"` on the PD baseline: the summary names the method and its
/// guard's stable step, and the run agrees with the Rosenbrock method's at tight tolerances.
#[test]
fn dopri5_runs_the_pd_baseline_and_agrees_with_rosenbrock() {
    let dir = tempfile::tempdir().unwrap();
    let run = |method: &str| {
        let out = dir.path().join(method);
        let o = sim(
            &config("baseline-transpose-pd.toml"),
            &out,
            &[
                "--set",
                "integrator.t_end=2",
                "--set",
                &format!("integrator.method=\"{method}\""),
                "--set",
                "integrator.rtol=1e-8",
                "--set",
                "integrator.atol=1e-12",
                "--set",
                "output.figures=false",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        read_json(&out.join("summary.json"))
    };
    let (dp, ros) = (run("dopri5"), run("rosenbrock"));
    assert_eq!(dp["integrator"], "dopri5");
    assert!(
        dp["stability"]["guard_checks"].as_u64().unwrap() >= 8,
        "{dp}"
    );
    assert!(
        dp["stability"]["dt_stable_dopri5"].as_f64().unwrap() > 0.0,
        "{dp}"
    );
    assert!(ros["stability"].get("dt_stable_dopri5").is_none());
    // Its only Jacobians are the guard's.
    assert_eq!(dp["jacobians"], dp["stability"]["guard_checks"]);
    let (a, b) = (
        dp["e_norm_final"].as_f64().unwrap(),
        ros["e_norm_final"].as_f64().unwrap(),
    );
    assert!((a - b).abs() < 1e-6 * b, "dopri5 {a:e} vs rosenbrock {b:e}");
}

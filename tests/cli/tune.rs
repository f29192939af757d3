//! `spacemanip tune`: the margin of each candidate as its formula gives it, the ranking, the
//! grid of the search ranges, and bad input.

use crate::common::{bin, config};
use std::collections::BTreeSet;

const FAST: &[&str] = &[
    "--set",
    "integrator.t_end=3",
    "--set",
    "integrator.rtol=1e-4",
    "--set",
    "integrator.atol=1e-8",
];

/// `tune.csv` as a header and rows of cells.
fn tune(out: &std::path::Path, extra: &[&str]) -> (Vec<String>, Vec<Vec<String>>) {
    let o = bin()
        .arg("tune")
        .arg(config("paper.toml"))
        .args(extra)
        .args(FAST)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("tune.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Each row's margin from its own worst-case columns (one seed: the worst case is the run):
/// `min(log10(1e-6 / max ‖e‖), 1 − max v)`, and `min v` if negative.
fn margin_of(row: &[String], col: impl Fn(&str) -> usize) -> f64 {
    let f = |name: &str| row[col(name)].parse::<f64>().unwrap();
    let below = f("worst_thrust_min");
    (1e-6 / f("worst_e_norm_max_after_3s"))
        .log10()
        .min(1.0 - f("worst_thrust_max"))
        .min(if below < 0.0 { below } else { f64::INFINITY })
}

#[test]
fn tune_ranks_candidates_by_the_margin_of_their_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (header, rows) = tune(
        &dir.path().join("tune"),
        &["--samples", "6", "--seeds", "1"],
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 7, "the scenario's gains and six samples");
    assert!(rows.iter().any(|r| r[col("candidate")] == "scenario"));
    let margins: Vec<f64> = rows
        .iter()
        .map(|r| r[col("margin")].parse().unwrap())
        .collect();
    for (r, &m) in rows.iter().zip(&margins) {
        let want = margin_of(r, col);
        assert!(
            m == want || (m - want).abs() <= 1e-12 * want.abs(),
            "margin {m} vs formula {want}: {r:?}"
        );
        assert_eq!(r[col("feasible_runs")], if m >= 0.0 { "1" } else { "0" });
    }
    assert!(margins.windows(2).all(|w| w[0] >= w[1]), "{margins:?}");
    // The candidates are told apart: the ranking is not a tie of equal margins.
    let distinct: BTreeSet<u64> = margins.iter().map(|m| m.to_bits()).collect();
    assert!(distinct.len() >= 5, "{margins:?}");
    // The paper's gains track (‖e‖ ≈ 1.2e-7 after 3 s: 0.9 decades) with thrusts below 1 N
    // on this short horizon: the margin is the thrust's, 1 − 0.955 N.
    let paper = rows
        .iter()
        .find(|r| r[col("candidate")] == "scenario")
        .unwrap();
    let m: f64 = paper[col("margin")].parse().unwrap();
    assert!((0.04..0.05).contains(&m), "{m}");
}

/// `--grid`: the scenario's gains and the 3⁵ grid of each range's ends and geometric middle,
/// every combination once.
#[test]
fn tune_grid_covers_every_combination_of_three_levels() {
    let dir = tempfile::tempdir().unwrap();
    let (header, rows) = tune(&dir.path().join("grid"), &["--grid", "--seeds", "1"]);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 1 + 243);
    let grid: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col("candidate")] != "scenario")
        .collect();
    let ranges: [(&str, f64, f64); 5] = [
        ("c_prime", 1.2, 4.0),
        ("c0", 0.2, 2.0),
        ("omega0", 0.5, 6.0),
        ("omega1", 2.0, 12.0),
        ("eps", 0.002, 0.05),
    ];
    let mut combos = BTreeSet::new();
    for r in &grid {
        let mut combo = Vec::new();
        for (name, lo, hi) in ranges {
            let v: f64 = r[col(name)].parse().unwrap();
            let level = [lo, (lo * hi).sqrt(), hi]
                .iter()
                .position(|l| (v - l).abs() <= 1e-12 * l)
                .unwrap_or_else(|| panic!("{name} = {v} is not a level of [{lo}, {hi}]"));
            combo.push(level);
        }
        combos.insert(combo);
        let m: f64 = r[col("margin")].parse().unwrap();
        let want = margin_of(r, col);
        assert!(m == want || (m - want).abs() <= 1e-12 * want.abs(), "{r:?}");
    }
    assert_eq!(combos.len(), 243, "every combination exactly once");
    let margins: Vec<f64> = rows
        .iter()
        .map(|r| r[col("margin")].parse().unwrap())
        .collect();
    assert!(margins.windows(2).all(|w| w[0] >= w[1]));
    assert!(margins.iter().any(|&m| m >= 0.0) && margins.iter().any(|&m| m < 0.0));
}

/// `--propellant-budget B` with a flight computer (issue 27): each run's margin also takes
/// `1 − m / B` of its propellant `m`, which `tune.csv` gives. The scenario's gains with a
/// wide boundary layer (ε = 10) stay bounded on a 1 kHz computer (the tune ranges' ε run
/// away); with `B` a tenth of their propellant, the budget is their tightest term.
#[test]
fn tune_weighs_propellant_against_its_budget() {
    const BUDGET: f64 = 2e-3;
    let dir = tempfile::tempdir().unwrap();
    let (header, rows) = tune(
        &dir.path().join("tune"),
        &[
            "--samples",
            "2",
            "--seeds",
            "1",
            "--propellant-budget",
            "2e-3",
            "--set",
            "controller.eps=10",
            "--set",
            "flight={rate=1000, isp=65}",
        ],
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 3);
    for r in &rows {
        let m: f64 = r[col("margin")].parse().unwrap();
        let propellant: f64 = r[col("worst_propellant_kg")].parse().unwrap();
        assert!(propellant > 0.0, "{r:?}");
        let want = margin_of(r, col).min(1.0 - propellant / BUDGET);
        assert!(
            m == want || (m - want).abs() <= 1e-12 * want.abs(),
            "margin {m} vs formula {want}: {r:?}"
        );
    }
    let paper = rows
        .iter()
        .find(|r| r[col("candidate")] == "scenario")
        .unwrap();
    let propellant: f64 = paper[col("worst_propellant_kg")].parse().unwrap();
    let m: f64 = paper[col("margin")].parse().unwrap();
    assert!(m.is_finite() && margin_of(paper, col) > m, "{paper:?}");
    assert!((m - (1.0 - propellant / BUDGET)).abs() <= 1e-12 * m.abs());
}

#[test]
fn tune_refuses_what_it_cannot_rank() {
    let dir = tempfile::tempdir().unwrap();
    for (args, key) in [
        (
            vec![config("baseline-transpose-pd.toml").display().to_string()],
            "controller.kind",
        ),
        (
            vec![
                config("paper.toml").display().to_string(),
                "--set".into(),
                "integrator.t_end=2".into(),
            ],
            "integrator.t_end = 2",
        ),
        (
            vec![
                config("paper.toml").display().to_string(),
                "--seeds".into(),
                "0".into(),
            ],
            "--seeds",
        ),
        (
            vec![
                config("paper.toml").display().to_string(),
                "--propellant-budget".into(),
                "1".into(),
            ],
            "--propellant-budget = 1",
        ),
        (
            vec![
                config("paper.toml").display().to_string(),
                "--set".into(),
                "flight={rate=1000, isp=65}".into(),
                "--propellant-budget".into(),
                "0".into(),
            ],
            "--propellant-budget = 0",
        ),
    ] {
        let out = dir.path().join("x");
        let o = bin()
            .arg("tune")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(key), "{args:?}");
        assert!(!out.exists(), "nothing written on bad input");
    }
}

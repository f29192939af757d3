//! `spacemanip tune SCENARIO.toml`: search the TSM gains `(c', c0, ω0, ω1, ε)` for ones that
//! reach `‖e‖ ≤ 1e-6` after 3 s with `0 ≤ v_i ≤ 1` N on the thrusters (the paper chose its
//! gains by trial and error), ranking candidates by their worst-case margin over a few Monte
//! Carlo seeds.
//!
//! The margin of one run is `min(log10(1e-6 / max_{t≥3} ‖e‖), 1 N − max v_i)`: decades of
//! tracking margin, or newtons of thrust margin, whichever is tighter, and `min v_i` if it is
//! negative (a failed run has margin −∞; [`Claims::margin`]). A candidate's margin is the
//! minimum over its runs; it is feasible when the margin is ≥ 0.

use std::path::Path;

use rand::RngExt;
use rand::SeedableRng;
use rayon::prelude::*;

use crate::commands::claims::{Claims, SETTLE_TIME};
use crate::commands::mc::Redraw;
use crate::commands::run::execute;
use crate::config::error::InputError;
use crate::config::scenario::Scenario;
use crate::present::output::write_atomic;
use spacemanip_control::ControllerConfig;
use spacemanip_sim::Cancel;

/// One candidate gain set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// `c'`.
    pub c_prime: f64,
    /// `c0`.
    pub c0: f64,
    /// `ω0`.
    pub omega0: f64,
    /// `ω1`.
    pub omega1: f64,
    /// `ε`.
    pub eps: f64,
}

/// Search ranges (log-uniform for random search; three levels each for the grid).
const RANGES: [(&str, f64, f64); 5] = [
    ("c_prime", 1.2, 4.0),
    ("c0", 0.2, 2.0),
    ("omega0", 0.5, 6.0),
    ("omega1", 2.0, 12.0),
    ("eps", 0.002, 0.05),
];

fn from_values(v: [f64; 5]) -> Candidate {
    Candidate {
        c_prime: v[0],
        c0: v[1],
        omega0: v[2],
        omega1: v[3],
        eps: v[4],
    }
}

/// The candidates: the scenario's own gains first, then `samples` log-uniform draws (seeded by
/// the scenario seed), or the 3⁵ grid of the ranges' ends and geometric middles.
///
/// # Panics
/// If the scenario's controller is not the TSM law ([`check`] first).
pub fn candidates(scenario: &Scenario, samples: usize, grid: bool) -> Vec<Candidate> {
    let c = scenario
        .gains()
        .expect("checked: tune applies to the TSM law");
    let mut out = vec![Candidate {
        c_prime: c.c_prime,
        c0: c.c0,
        omega0: c.omega0,
        omega1: c.omega1,
        eps: c.eps,
    }];
    if grid {
        let levels: Vec<[f64; 3]> = RANGES
            .iter()
            .map(|&(_, lo, hi)| [lo, (lo * hi).sqrt(), hi])
            .collect();
        for k in 0..243usize {
            let mut v = [0.0; 5];
            let mut r = k;
            for (d, lv) in levels.iter().enumerate() {
                v[d] = lv[r % 3];
                r /= 3;
            }
            out.push(from_values(v));
        }
    } else {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(crate::config::seeds::stream_seed(
            scenario.seed,
            0,
            crate::config::seeds::Stream::Tune,
        ));
        for _ in 0..samples {
            let mut v = [0.0; 5];
            for (d, &(_, lo, hi)) in RANGES.iter().enumerate() {
                let u: f64 = rng.random();
                v[d] = (lo.ln() + u * (hi.ln() - lo.ln())).exp();
            }
            out.push(from_values(v));
        }
    }
    out
}

/// A candidate's evaluation.
struct Scored {
    candidate: Candidate,
    margin: f64,
    feasible_runs: usize,
    worst_e: f64,
    worst_thrust_max: f64,
    worst_thrust_min: f64,
    wall_s: f64,
}

fn evaluate(
    scenario: &Scenario,
    base: &Path,
    c: Candidate,
    seeds: u64,
    cancel: &Cancel,
) -> Result<Scored, InputError> {
    let mut sc = scenario.clone();
    let ControllerConfig::Tsm(g) = &mut sc.controller else {
        unreachable!("checked: tune applies to the TSM law")
    };
    (g.c_prime, g.c0, g.omega0, g.omega1, g.eps) = (c.c_prime, c.c0, c.omega0, c.omega1, c.eps);
    let redraw = Redraw::parse("all")?;
    let (mut margin, mut feasible, mut wall) = (f64::INFINITY, 0, 0.0);
    let (mut worst_e, mut worst_v_max, mut worst_v_min) = (0.0f64, 0.0f64, f64::INFINITY);
    for run in 0..seeds {
        let built = sc.build_draws(base, redraw.draws(run))?;
        let o = execute(&sc, &built, None, false, cancel);
        let s = &o.summary;
        let m = Claims::margin(s, o.end());
        margin = margin.min(m);
        feasible += usize::from(m >= 0.0);
        worst_e = worst_e.max(match (&o.error, s.e_norm_max_after_settle) {
            (None, Some(e)) => e,
            _ => f64::INFINITY,
        });
        worst_v_max = worst_v_max.max(s.thrust_max);
        worst_v_min = worst_v_min.min(s.thrust_min);
        wall += o.wall_s;
    }
    Ok(Scored {
        candidate: c,
        margin,
        feasible_runs: feasible,
        worst_e,
        worst_thrust_max: worst_v_max,
        worst_thrust_min: worst_v_min,
        wall_s: wall,
    })
}

/// Checks that `tune` applies: a TSM scenario and at least one seed.
///
/// # Errors
/// [`InputError::Argument`].
pub fn check(scenario: &Scenario, seeds: u64) -> Result<(), InputError> {
    if scenario.gains().is_none() {
        return Err(InputError::Argument {
            name: "controller.kind".into(),
            value: scenario.controller_name().into(),
            expected: "\"tsm\": tune searches the TSM gains".into(),
        });
    }
    let t_end = scenario.integrator.t_end;
    if t_end < SETTLE_TIME {
        return Err(InputError::Argument {
            name: "integrator.t_end".into(),
            value: crate::config::error::fmt_num(t_end),
            expected: format!(
                "at least {SETTLE_TIME} s: tune's margin measures ||e|| after {SETTLE_TIME} s"
            ),
        });
    }
    if seeds == 0 {
        return Err(InputError::Argument {
            name: "--seeds".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    Ok(())
}

/// Runs the search and writes `tune.csv` (ranked) to `out`; prints the top ten.
///
/// # Errors
/// Bad input (e.g. a non-TSM scenario), or I/O (as `Err(Err(msg))`).
pub fn run(
    scenario: &Scenario,
    base: &Path,
    samples: usize,
    seeds: u64,
    grid: bool,
    out: &Path,
    cancel: &Cancel,
) -> Result<(), Result<InputError, String>> {
    check(scenario, seeds).map_err(Ok)?;
    let list = candidates(scenario, samples, grid);
    let scored: Result<Vec<Scored>, InputError> = list
        .par_iter()
        .map(|&c| evaluate(scenario, base, c, seeds, cancel))
        .collect();
    let scored = scored.map_err(Ok)?;
    // Stable ranking: margin descending, then the candidate order.
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&a, &b| {
        scored[b]
            .margin
            .total_cmp(&scored[a].margin)
            .then(a.cmp(&b))
    });
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "rank",
        "candidate",
        "c_prime",
        "c0",
        "omega0",
        "omega1",
        "eps",
        "margin",
        "feasible_runs",
        "runs",
        "worst_e_norm_max_after_3s",
        "worst_thrust_max",
        "worst_thrust_min",
        "wall_s",
    ])
    .map_err(|e| Err(e.to_string()))?;
    println!(
        "{:>4} {:>9} {:>7} {:>7} {:>7} {:>7} {:>8} {:>9} {:>9} {:>12} {:>10}",
        "rank",
        "candidate",
        "c'",
        "c0",
        "omega0",
        "omega1",
        "eps",
        "margin",
        "feasible",
        "worst max|e|",
        "worst v_max"
    );
    for (rank, &k) in order.iter().enumerate() {
        let s = &scored[k];
        let c = s.candidate;
        w.write_record([
            (rank + 1).to_string(),
            if k == 0 {
                "scenario".to_string()
            } else {
                k.to_string()
            },
            format!("{:e}", c.c_prime),
            format!("{:e}", c.c0),
            format!("{:e}", c.omega0),
            format!("{:e}", c.omega1),
            format!("{:e}", c.eps),
            format!("{:e}", s.margin),
            s.feasible_runs.to_string(),
            seeds.to_string(),
            format!("{:e}", s.worst_e),
            format!("{:e}", s.worst_thrust_max),
            format!("{:e}", s.worst_thrust_min),
            format!("{:.6}", s.wall_s),
        ])
        .map_err(|e| Err(e.to_string()))?;
        if rank < 10 || k == 0 {
            println!(
                "{:>4} {:>9} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>8.4} {:>9.3} {:>6}/{:<2} {:>12.3e} {:>10.4}",
                rank + 1,
                if k == 0 {
                    "scenario".to_string()
                } else {
                    k.to_string()
                },
                c.c_prime,
                c.c0,
                c.omega0,
                c.omega1,
                c.eps,
                s.margin,
                s.feasible_runs,
                seeds,
                s.worst_e,
                s.worst_thrust_max
            );
        }
    }
    write_atomic(
        &out.join("tune.csv"),
        &w.into_inner().map_err(|e| Err(e.to_string()))?,
    )
    .map_err(Err)?;
    Ok(())
}

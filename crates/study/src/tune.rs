//! `spacemanip tune SCENARIO.toml`: search the TSM gains `(c', c0, ω0, ω1, ε)` for ones that
//! reach `‖e‖ ≤ 1e-6` after 3 s with `0 ≤ v_i ≤ 1` N on the thrusters (the paper chose its
//! gains by trial and error), ranking candidates by their worst-case margin over a few Monte
//! Carlo seeds.
//!
//! The margin of one run is `min(log10(1e-6 / max_{t≥3} ‖e‖), 1 N − max v_i)`: decades of
//! tracking margin, or newtons of thrust margin, whichever is tighter, and `min v_i` if it is
//! negative (a failed run has margin −∞; [`Claims::margin`]). A candidate's margin is the
//! minimum over its runs; it is feasible when the margin is ≥ 0.
//!
//! With a flight computer (`[flight]` with `isp`) and a propellant budget `B` `[kg]`
//! (`--propellant-budget`), a run's margin also takes `1 − m / B`, the fraction of the
//! budget its propellant `m` leaves: a candidate that tracks but spends more than the
//! budget is infeasible, and among feasible ones the thriftier ranks higher once propellant
//! is the tightest term. `tune.csv` gives every candidate's worst propellant with `[flight]`.

use std::path::Path;

use rand::RngExt;
use rand::SeedableRng;
use rayon::prelude::*;

use std::collections::BTreeMap;

use serde_json::{Value, json};

use crate::claims::{Claims, RunEnd, SETTLE_TIME};
use crate::console::{Console, Silent};
use crate::journal::{self, Identity, Journal};
use crate::mc::Redraw;
use crate::run::execute;
use spacemanip_control::ControllerConfig;
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;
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
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(spacemanip_scenario::seeds::stream_seed(
            scenario.seed,
            0,
            spacemanip_scenario::seeds::Stream::Tune,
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

/// What `tune` searches over and how it scores a candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    /// Random candidates besides the scenario's own (without `grid`).
    pub samples: usize,
    /// Monte Carlo runs per candidate.
    pub seeds: u64,
    /// The 3⁵ grid of the ranges instead of random samples.
    pub grid: bool,
    /// The propellant budget `[kg]`, if the margin weighs propellant (needs `[flight]`).
    pub propellant_budget: Option<f64>,
}

/// One Monte Carlo run of one candidate: what its score needs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RunScore {
    margin: f64,
    /// `max ‖e‖` after 3 s (`∞` for a run that failed).
    e_max: f64,
    thrust_max: f64,
    thrust_min: f64,
    /// Propellant used `[kg]` (NaN without a flight computer).
    propellant: f64,
    wall_s: f64,
}

impl RunScore {
    /// Its journal record (numbers in shortest round-trip notation: the same bits back).
    fn journal_record(&self, candidate: usize, run: u64) -> Value {
        let f = |x: f64| format!("{x:e}");
        json!({
            "candidate": candidate,
            "run": run,
            "margin": f(self.margin),
            "e_max": f(self.e_max),
            "thrust_max": f(self.thrust_max),
            "thrust_min": f(self.thrust_min),
            "propellant_kg": f(self.propellant),
            "wall_s": f(self.wall_s),
        })
    }

    fn from_journal(record: &Value) -> Result<((usize, u64), Self), String> {
        let f = |key: &str| -> Result<f64, String> {
            record[key]
                .as_str()
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| format!("`{key}` is not a number in a string"))
        };
        let index = |key: &str| {
            record[key]
                .as_u64()
                .ok_or_else(|| format!("`{key}` is not an index"))
        };
        let candidate = usize::try_from(index("candidate")?).map_err(|e| e.to_string())?;
        Ok((
            (candidate, index("run")?),
            Self {
                margin: f("margin")?,
                e_max: f("e_max")?,
                thrust_max: f("thrust_max")?,
                thrust_min: f("thrust_min")?,
                propellant: f("propellant_kg")?,
                wall_s: f("wall_s")?,
            },
        ))
    }
}

/// One (candidate, run) pair's score, `None` if the run was interrupted.
type Scored1 = ((usize, u64), Option<RunScore>);

/// A candidate's evaluation: the worst over its runs.
struct Scored {
    candidate: Candidate,
    margin: f64,
    feasible_runs: usize,
    worst_e: f64,
    worst_thrust_max: f64,
    worst_thrust_min: f64,
    /// The largest propellant of its runs `[kg]` (NaN without a flight computer).
    worst_propellant: f64,
    wall_s: f64,
}

impl Scored {
    /// The score of `candidate` over its runs' scores, in run order.
    fn of(candidate: Candidate, runs: &[RunScore]) -> Self {
        let mut s = Self {
            candidate,
            margin: f64::INFINITY,
            feasible_runs: 0,
            worst_e: 0.0,
            worst_thrust_max: 0.0,
            worst_thrust_min: f64::INFINITY,
            worst_propellant: f64::NAN,
            wall_s: 0.0,
        };
        for r in runs {
            s.margin = s.margin.min(r.margin);
            s.feasible_runs += usize::from(r.margin >= 0.0);
            s.worst_e = s.worst_e.max(r.e_max);
            s.worst_thrust_max = s.worst_thrust_max.max(r.thrust_max);
            s.worst_thrust_min = s.worst_thrust_min.min(r.thrust_min);
            // `f64::max` skips NaN: NaN only if every run has none.
            s.worst_propellant = s.worst_propellant.max(r.propellant);
            s.wall_s += r.wall_s;
        }
        s
    }
}

/// The scenario with the candidate's gains.
fn with_gains(scenario: &Scenario, c: Candidate) -> Scenario {
    let mut sc = scenario.clone();
    let ControllerConfig::Tsm(g) = &mut sc.controller else {
        unreachable!("checked: tune applies to the TSM law")
    };
    (g.c_prime, g.c0, g.omega0, g.omega1, g.eps) = (c.c_prime, c.c0, c.omega0, c.omega1, c.eps);
    sc
}

/// A run's margin: [`Claims::margin`], and with a propellant budget `B` also `1 − m / B`.
fn run_margin(claims_margin: f64, propellant: f64, budget: Option<f64>) -> f64 {
    match budget {
        Some(b) => claims_margin.min(1.0 - propellant / b),
        None => claims_margin,
    }
}

/// Run `run` of a candidate's scenario `sc`; `None` if it was interrupted (not finished).
fn score_run(
    sc: &Scenario,
    base: &Path,
    run: u64,
    budget: Option<f64>,
    cancel: &Cancel,
) -> Result<Option<RunScore>, InputError> {
    let built = sc.build_draws(base, Redraw::parse("all")?.draws(run))?;
    let o = execute(sc, &built, None, &Silent, cancel);
    if matches!(o.end(), RunEnd::Interrupted { .. }) {
        return Ok(None);
    }
    let s = &o.summary;
    let propellant = o
        .flight
        .as_ref()
        .map_or(f64::NAN, |f| f.propellant.iter().sum());
    Ok(Some(RunScore {
        margin: run_margin(Claims::margin(s, o.end()), propellant, budget),
        e_max: match (&o.error, s.e_norm_max_after_settle) {
            (None, Some(e)) => e,
            _ => f64::INFINITY,
        },
        thrust_max: s.thrust_max,
        thrust_min: s.thrust_min,
        propellant,
        wall_s: o.wall_s,
    }))
}

/// Checks that `tune` applies: a TSM scenario, at least one seed, and a propellant budget
/// only where propellant is counted (`[flight]`), finite and > 0.
///
/// # Errors
/// [`InputError::Argument`].
pub fn check(scenario: &Scenario, search: &Search) -> Result<(), InputError> {
    if let Some(b) = search.propellant_budget {
        if !(b.is_finite() && b > 0.0) {
            return Err(InputError::Argument {
                name: "--propellant-budget".into(),
                value: spacemanip_scenario::error::fmt_num(b),
                expected: "a finite mass > 0 [kg]".into(),
            });
        }
        if scenario.flight.is_none() {
            return Err(InputError::Argument {
                name: "--propellant-budget".into(),
                value: spacemanip_scenario::error::fmt_num(b),
                expected: "a scenario with [flight] (propellant is counted with its isp)".into(),
            });
        }
    }
    let seeds = search.seeds;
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
            value: spacemanip_scenario::error::fmt_num(t_end),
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

/// The search's identity for its journal.
fn identity(scenario: &Scenario, search: &Search) -> Identity {
    let Search {
        samples,
        seeds,
        grid,
        propellant_budget,
    } = *search;
    Identity::new(
        "tune",
        vec![
            (
                "scenario",
                serde_json::to_value(scenario).expect("scenario serialises"),
            ),
            (
                "--samples",
                if grid {
                    json!("(--grid)")
                } else {
                    json!(samples)
                },
            ),
            ("--seeds", json!(seeds)),
            ("--grid", json!(grid)),
            ("--propellant-budget", json!(propellant_budget)),
        ],
    )
}

/// Runs the search and writes `tune.csv` (ranked) and `tune.json` to `out`; gives `console`
/// the top ten (and the scenario's own gains) as a table. Each finished (candidate, run) pair is journaled ([`crate::journal`]);
/// with `resume` the journal in `out` is continued and only the missing pairs run. An
/// interrupted search ranks the candidates whose runs all finished and says so
/// (`"status": "interrupted"` in tune.json).
///
/// # Errors
/// Bad input (e.g. a non-TSM scenario, a journal of another search), or I/O (as
/// `Err(Err(msg))`).
pub fn run(
    scenario: &Scenario,
    base: &Path,
    search: &Search,
    resume: bool,
    out: &Path,
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<(), Result<InputError, String>> {
    check(scenario, search).map_err(Ok)?;
    let start = std::time::Instant::now();
    let seeds = search.seeds;
    let list = candidates(scenario, search.samples, search.grid);
    let id = identity(scenario, search);
    let resumed = if resume {
        Journal::resume(out, &id).map_err(Ok)?
    } else {
        None
    };
    let (journal, records) = match resumed {
        Some((j, r)) => {
            if let Some(note) = r.dropped_note(out) {
                console.note(&note);
            }
            (j, r.records)
        }
        None => (Journal::create(out, &id).map_err(Err)?, Vec::new()),
    };
    let journal_path = out.join(journal::FILE_NAME);
    let mut done: BTreeMap<(usize, u64), RunScore> = BTreeMap::new();
    for (k, record) in records.iter().enumerate() {
        let bad = |message: String| {
            Ok(InputError::Output {
                path: journal_path.clone(),
                message: format!("record {} (line {}): {message}", k + 1, k + 2),
            })
        };
        let (key, score) = RunScore::from_journal(record).map_err(bad)?;
        if key.0 >= list.len() || key.1 >= seeds {
            return Err(bad(format!(
                "candidate {} run {} is not a pair of this search",
                key.0, key.1
            )));
        }
        if done.insert(key, score).is_some() {
            return Err(bad(
                "a pair recorded twice (two processes writing one directory?)".into(),
            ));
        }
    }
    let todo: Vec<(usize, u64)> = (0..list.len())
        .flat_map(|k| (0..seeds).map(move |r| (k, r)))
        .filter(|key| !done.contains_key(key))
        .collect();
    let fresh: Result<Vec<Scored1>, InputError> = todo
        .par_iter()
        .map(|&(k, r)| {
            let score = score_run(
                &with_gains(scenario, list[k]),
                base,
                r,
                search.propellant_budget,
                cancel,
            )?;
            if let Some(s) = &score {
                journal.append(&s.journal_record(k, r));
            }
            Ok(((k, r), score))
        })
        .collect();
    let journaled = journal.finish();
    let fresh = fresh.map_err(Ok)?;
    journaled.map_err(Err)?;
    done.extend(fresh.into_iter().filter_map(|(key, s)| s.map(|s| (key, s))));
    // A candidate is scored once all its runs finished.
    let mut scored: Vec<Scored> = Vec::new();
    let mut indices: Vec<usize> = Vec::new();
    for (k, &c) in list.iter().enumerate() {
        let runs: Vec<RunScore> = (0..seeds)
            .filter_map(|r| done.get(&(k, r)).copied())
            .collect();
        if runs.len() as u64 == seeds {
            scored.push(Scored::of(c, &runs));
            indices.push(k);
        }
    }
    let interrupted = scored.len() < list.len();
    // Stable ranking: margin descending, then the candidate order.
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&a, &b| {
        scored[b]
            .margin
            .total_cmp(&scored[a].margin)
            .then(a.cmp(&b))
    });
    let flight = scenario.flight.is_some();
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec![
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
    ];
    if flight {
        header.push("worst_propellant_kg");
    }
    w.write_record(&header).map_err(|e| Err(e.to_string()))?;
    console.result(&format!(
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
    ));
    for (rank, &k) in order.iter().enumerate() {
        let s = &scored[k];
        let c = s.candidate;
        let label = match indices[k] {
            0 => "scenario".to_string(),
            i => i.to_string(),
        };
        let mut record = vec![
            (rank + 1).to_string(),
            label.clone(),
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
        ];
        if flight {
            record.push(format!("{:e}", s.worst_propellant));
        }
        w.write_record(&record).map_err(|e| Err(e.to_string()))?;
        if rank < 10 || indices[k] == 0 {
            console.result(&format!(
                "{:>4} {:>9} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>8.4} {:>9.3} {:>6}/{:<2} {:>12.3e} {:>10.4}",
                rank + 1,
                label,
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
            ));
        }
    }
    write_atomic(
        &out.join("tune.csv"),
        &w.into_inner().map_err(|e| Err(e.to_string()))?,
    )
    .map_err(Err)?;
    let summary = json!({
        "status": if interrupted { "interrupted" } else { "ok" },
        "candidates": list.len(),
        "candidates_ranked": scored.len(),
        "seeds": seeds,
        "propellant_budget_kg": search.propellant_budget,
        "feasible": scored.iter().filter(|s| s.margin >= 0.0).count(),
        "wall_s": start.elapsed().as_secs_f64(),
        "scenario": serde_json::to_value(scenario).expect("scenario serialises"),
    });
    let text = serde_json::to_string_pretty(&summary).expect("JSON") + "\n";
    write_atomic(&out.join("tune.json"), text.as_bytes()).map_err(Err)?;
    if interrupted {
        console.note(&format!(
            "interrupted: {} of {} candidates ranked (those whose runs all finished)",
            scored.len(),
            list.len()
        ));
    }
    Ok(())
}

//! Monte Carlo: `spacemanip mc` runs N realisations in parallel (rayon), each seeded from the
//! scenario seed and its run index, and `spacemanip merge` joins shards. The outputs depend
//! only on (scenario, seed, N, redraw): byte-identical for any number of threads and any
//! sharding, apart from the `wall_s` column and field.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use spacemanip_sim::{Cancel, Observer, Options};

use crate::flight::run_loop;

use crate::claims::{Claims, RunEnd, Verdict};
use crate::journal::{self, Identity, Journal};
use crate::run::{e_norm_at, num};
use spacemanip_report::figures::{Figure, Series, render};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::AnyLoop;
use spacemanip_scenario::scenario::{Draws, Scenario};
use spacemanip_scenario::seeds::{Stream, stream_seed};
use spacemanip_scenario::{PaperEval, RobotEval};

/// Number of intervals of the common time grid on which ‖e‖ is kept per run.
const GRID_INTERVALS: usize = 500;

/// Which draws a Monte Carlo run redoes; the others keep run 0's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Redraw {
    /// The force realisation.
    pub force: bool,
    /// ΔJ and ΔB.
    pub uncertainty: bool,
    /// The initial perturbation (`initial.q_sigma`).
    pub initial: bool,
}

impl Redraw {
    /// Parses `force,uncertainty,initial` (any subset, or `all`/`none`).
    ///
    /// # Errors
    /// [`InputError::Argument`] naming the unknown word.
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let mut r = Self {
            force: false,
            uncertainty: false,
            initial: false,
        };
        for word in text.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            match word {
                "all" => {
                    r = Self {
                        force: true,
                        uncertainty: true,
                        initial: true,
                    }
                }
                "none" => {}
                "force" => r.force = true,
                "uncertainty" => r.uncertainty = true,
                "initial" => r.initial = true,
                other => {
                    return Err(InputError::Argument {
                        name: "--redraw".into(),
                        value: other.into(),
                        expected:
                            "a comma-separated subset of force, uncertainty, initial (or all, none)"
                                .into(),
                    });
                }
            }
        }
        Ok(r)
    }

    /// The `--redraw` words: `force,uncertainty,initial`, a subset, or `none`.
    pub fn words(&self) -> String {
        let words: Vec<&str> = [
            (self.force, "force"),
            (self.uncertainty, "uncertainty"),
            (self.initial, "initial"),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, w)| *w)
        .collect();
        if words.is_empty() {
            "none".into()
        } else {
            words.join(",")
        }
    }

    /// The stream indices of run `run`.
    pub fn draws(&self, run: u64) -> Draws {
        let pick = |b: bool| if b { run } else { 0 };
        Draws {
            force: pick(self.force),
            uncertainty: pick(self.uncertainty),
            initial: pick(self.initial),
            // A flight computer's sensor noise is redrawn by every run.
            sensors: run,
        }
    }
}

/// `--shard i/K`: this process runs the run indices `r` with `r mod K = i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based shard index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// Parses `i/K` with `0 ≤ i < K`.
    ///
    /// # Errors
    /// [`InputError::Argument`].
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let bad = || InputError::Argument {
            name: "--shard".into(),
            value: text.into(),
            expected: "i/K with integers 0 <= i < K, e.g. 0/4".into(),
        };
        let (i, k) = text.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = k.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// One run's results (a row of `runs.csv`) and its ‖e‖ on the common grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run index.
    pub run: u64,
    /// Seed of its force stream.
    pub force_seed: u64,
    /// Seed of its ΔJ/ΔB stream.
    pub uncertainty_seed: u64,
    /// `ok`, `diverged`, `failed` or `interrupted` ([`crate::claims::RunEnd`]).
    pub status: String,
    /// The failure, if any (empty otherwise).
    pub error: String,
    /// `max ‖e‖` over `t ≥ 3` s.
    pub e_norm_max_after_3s: f64,
    /// `‖e(0)‖`, the error the run started with.
    pub e_norm_initial: f64,
    /// `‖e‖` at each of the scenario's checkpoints ([`Scenario::checkpoints`], `t_end` the
    /// last), `NaN` for one the run did not reach.
    pub e_norm_at: Vec<f64>,
    /// Applied thruster range `[N]`.
    pub thrust_min: f64,
    /// Applied thruster range `[N]`.
    pub thrust_max: f64,
    /// `max |v9..v11|` `[N·m]`.
    pub joint_torque_absmax: f64,
    /// The tracking claim `‖e‖ ≤ 1e-6` for `t ≥ 3` s ([`crate::claims`]).
    pub tracking: Verdict,
    /// The thrust claim `0 ≤ v_i ≤ 1` N.
    pub thrust: Verdict,
    /// Wall time `[s]` (the one non-deterministic column).
    pub wall_s: f64,
    /// With a flight computer (`[flight]`): the propellant of all thrusters `∫ F / (Isp g0)
    /// dt` `[kg]` to the run's last time, the last column (`propellant_kg`).
    pub propellant_kg: Option<f64>,
    /// `log10 ‖e‖` at the grid times.
    pub grid: Vec<f64>,
}

/// The shape of a sweep's `runs.csv`: one `e_norm_at_<t>` column per checkpoint, and
/// `propellant_kg` last for a scenario with a flight computer.
#[derive(Debug, Clone, PartialEq)]
struct RunsLayout {
    checkpoints: Vec<f64>,
    propellant: bool,
}

impl RunsLayout {
    fn of(scenario: &Scenario) -> Self {
        Self {
            checkpoints: scenario.checkpoints(),
            propellant: scenario.flight.is_some(),
        }
    }

    fn len(&self) -> usize {
        RUNS_HEAD.len() + self.checkpoints.len() + RUNS_TAIL.len() + usize::from(self.propellant)
    }
}

/// Observer keeping `log10 ‖e‖` at the first accepted time at or after each grid time.
struct GridObserver {
    times: Vec<f64>,
    next: usize,
    values: Vec<f64>,
}

impl GridObserver {
    /// An accepted `(t, ‖e‖)`.
    fn observe(&mut self, t: f64, e_norm: f64) -> ControlFlow<()> {
        while self.next < self.times.len() && t >= self.times[self.next] * (1.0 - 1e-12) {
            self.values.push(e_norm.max(1e-300).log10());
            self.next += 1;
        }
        ControlFlow::Continue(())
    }
}

/// The common grid `t_k = k t_end / GRID_INTERVALS`.
fn grid_times(t_end: f64) -> Vec<f64> {
    (0..=GRID_INTERVALS)
        .map(|k| t_end * k as f64 / GRID_INTERVALS as f64)
        .collect()
}

/// Runs run `run` of the Monte Carlo.
fn one_run(
    scenario: &Scenario,
    base: &Path,
    redraw: Redraw,
    run: u64,
    cancel: &Cancel,
) -> Result<RunRow, InputError> {
    let draws = redraw.draws(run);
    let mut monitor = crate::run::monitor_for(scenario);
    monitor.reserve(crate::run::steps_at_least(
        &scenario.integrator.method(),
        scenario.integrator.t_end,
    ));
    let times = grid_times(scenario.integrator.t_end);
    let mut grid = GridObserver {
        values: Vec::with_capacity(times.len()),
        times,
        next: 0,
    };
    let start = std::time::Instant::now();
    // A run not started when the sweep is interrupted is not built either: its draws (a
    // long force grid) would delay the stop by their cost, once per remaining run.
    let (result, propellant_kg) = if cancel.is_cancelled() {
        (Err(spacemanip_sim::Error::Interrupted { t: 0.0 }), None)
    } else {
        let built = scenario.build_draws(base, draws)?;
        let options = Options {
            cancel: Some(cancel.clone()),
            ..built.options.clone()
        };
        let mut stats = spacemanip_sim::Stats::default();
        match &built.closed_loop {
            AnyLoop::Paper(cl, x0) => {
                let mut both = |ev: &PaperEval| -> ControlFlow<()> {
                    monitor.observe(ev)?;
                    grid.observe(ev.t, ev.e_norm())
                };
                let (result, computer) =
                    run_loop(&built, cl, x0, &options, &mut both, &mut stats, false);
                let t = monitor.t_final();
                (result, computer.map(|c| c.propellant_until(t).iter().sum()))
            }
            AnyLoop::Robot(cl, x0) => {
                let mut both = |ev: &RobotEval| -> ControlFlow<()> {
                    monitor.observe(ev)?;
                    grid.observe(ev.t, ev.e_norm())
                };
                let (result, computer) =
                    run_loop(&built, cl, x0, &options, &mut both, &mut stats, false);
                let t = monitor.t_final();
                (result, computer.map(|c| c.propellant_until(t).iter().sum()))
            }
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    let result = monitor.result(result);
    let s = monitor.summary();
    let end = RunEnd::of(result.as_ref().err(), &s);
    let mut values = grid.values;
    values.resize(grid.times.len(), f64::NAN);
    let ok = result.is_ok();
    let claims = Claims::evaluate(&s, end);
    Ok(RunRow {
        run,
        force_seed: stream_seed(scenario.seed, draws.force, Stream::Force),
        uncertainty_seed: stream_seed(scenario.seed, draws.uncertainty, Stream::Uncertainty),
        status: end.status().into(),
        error: result
            .as_ref()
            .err()
            .map(ToString::to_string)
            .unwrap_or_default(),
        e_norm_max_after_3s: match (ok, s.e_norm_max_after_settle) {
            (true, Some(e)) => e,
            _ => f64::NAN,
        },
        e_norm_initial: if s.observations > 0 {
            s.e_norm_initial
        } else {
            f64::NAN
        },
        e_norm_at: scenario
            .checkpoints()
            .iter()
            .map(|&t| e_norm_at(&s, t).unwrap_or(f64::NAN))
            .collect(),
        thrust_min: s.thrust_min,
        thrust_max: s.thrust_max,
        joint_torque_absmax: s.joint_torque_absmax,
        tracking: claims.tracking,
        thrust: claims.thrust,
        wall_s,
        propellant_kg,
        grid: values,
    })
}

/// What identifies a Monte Carlo, stored in `mc.json` so that `merge` can check shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct McMeta {
    runs: u64,
    redraw: Redraw,
    shard: Shard,
    scenario: Scenario,
}

impl McMeta {
    /// The sweep's identity for its journal.
    fn identity(&self) -> Identity {
        Identity::new(
            "mc",
            vec![
                (
                    "scenario",
                    serde_json::to_value(&self.scenario).expect("scenario serialises"),
                ),
                ("--runs", json!(self.runs)),
                (
                    "--shard",
                    json!(format!("{}/{}", self.shard.index, self.shard.count)),
                ),
                ("--redraw", json!(self.redraw.words())),
            ],
        )
    }
}

/// Opens the sweep's journal in `out`: continues it with `resume` if `out` holds one (the
/// rows it records), else starts one.
fn open_journal(
    out: &Path,
    identity: &Identity,
    resume: bool,
) -> Result<(Journal, Vec<Value>), McError> {
    if resume
        && let Some((journal, resumed)) = Journal::resume(out, identity).map_err(McError::Input)?
    {
        // Even under --quiet: the journal was changed.
        if let Some(line) = resumed.dropped_line {
            eprintln!(
                "{}: dropped line {line}, a record the interruption cut short",
                out.join(journal::FILE_NAME).display()
            );
        }
        return Ok((journal, resumed.records));
    }
    let journal = Journal::create(out, identity).map_err(McError::Other)?;
    Ok((journal, Vec::new()))
}

/// Runs the Monte Carlo and writes its outputs to `out`, journaling each finished run
/// ([`journal`]); with `resume`, continues the journal `out` holds (only the runs it lacks
/// are run, and the outputs equal an uninterrupted run's but for wall times).
///
/// # Errors
/// Bad input (a journal of another sweep among it), or I/O while writing (as a message).
pub fn run_mc(
    scenario: &Scenario,
    base: &Path,
    runs: u64,
    threads: Option<usize>,
    shard: Shard,
    redraw: Redraw,
    resume: bool,
    out: &Path,
    quiet: bool,
    cancel: &Cancel,
) -> Result<(), McError> {
    if runs == 0 {
        return Err(McError::Input(InputError::Argument {
            name: "--runs".into(),
            value: "0".into(),
            expected: "at least one run".into(),
        }));
    }
    let meta = McMeta {
        runs,
        redraw,
        shard,
        scenario: scenario.clone(),
    };
    if !quiet {
        for w in scenario.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let (journal, records) = open_journal(out, &meta.identity(), resume)?;
    let grid_len = grid_times(scenario.integrator.t_end).len();
    let layout = RunsLayout::of(scenario);
    let journal_path = out.join(journal::FILE_NAME);
    let mut done: BTreeMap<u64, RunRow> = BTreeMap::new();
    for (k, record) in records.iter().enumerate() {
        let bad = |message: String| {
            McError::Input(InputError::Output {
                path: journal_path.clone(),
                message: format!("record {} (line {}): {message}", k + 1, k + 2),
            })
        };
        let row = RunRow::from_journal(record, &layout, grid_len).map_err(bad)?;
        if row.run >= runs || row.run % shard.count != shard.index {
            return Err(bad(format!("run {} is not a run of this shard", row.run)));
        }
        if done.insert(row.run, row).is_some() {
            return Err(bad(
                "a run recorded twice (two processes writing one directory?)".into(),
            ));
        }
    }
    let todo: Vec<u64> = (0..runs)
        .filter(|r| r % shard.count == shard.index && !done.contains_key(r))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| McError::Other(e.to_string()))?;
    let bar = progress_bar((todo.len() + done.len()) as u64, quiet);
    bar.inc(done.len() as u64);
    let start = std::time::Instant::now();
    let fresh: Result<Vec<RunRow>, InputError> = pool.install(|| {
        todo.par_iter()
            .map(|&r| {
                let row = one_run(scenario, base, redraw, r, cancel)?;
                // An interrupted run is not finished: a resumed sweep runs it again.
                if row.status != "interrupted" {
                    journal.append(&row.journal_record());
                }
                bar.inc(1);
                Ok(row)
            })
            .collect()
    });
    bar.finish_and_clear();
    let journaled = journal.finish();
    let fresh = fresh.map_err(McError::Input)?;
    journaled.map_err(McError::Other)?;
    let mut rows: Vec<RunRow> = done.into_values().chain(fresh).collect();
    rows.sort_by_key(|r| r.run);
    write_outputs(out, &meta, &rows, start.elapsed().as_secs_f64()).map_err(McError::Other)?;
    if !quiet {
        let s = aggregate(&meta, &rows);
        // "not evaluated" rather than 0 % when no run could settle a claim.
        let pct = |claim: &str| {
            let r = &s["success"][claim];
            match r["rate"].as_f64() {
                Some(p) => format!("{:.1} %", 100.0 * p),
                None => format!("not evaluated ({} runs)", r["not_evaluated"]),
            }
        };
        eprintln!(
            "{} runs ({} diverged, {} failed) in {:.1} s -> {}\n  ||e|| <= 1e-6 for t >= 3 s: {}; 0 <= v <= 1 N: {}; both: {}",
            rows.len(),
            s["statuses"]["diverged"],
            s["statuses"]["failed"],
            start.elapsed().as_secs_f64(),
            out.display(),
            pct("e_norm_le_1e-6_after_3s"),
            pct("thrust_in_0_1_N"),
            pct("both"),
        );
    }
    if cancel.is_cancelled() {
        return Err(McError::Interrupted);
    }
    Ok(())
}

/// Errors of `mc` and `merge`.
pub enum McError {
    /// Bad input (exit 2).
    Input(InputError),
    /// Interrupted (exit 1; the outputs say which runs were interrupted).
    Interrupted,
    /// Anything else (exit 1).
    Other(String),
}

fn progress_bar(len: u64, quiet: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .expect("static template"),
    );
    bar
}

fn sci(x: f64) -> String {
    format!("{x:e}")
}

/// The columns of `runs.csv` before the checkpoints' `e_norm_at_<t>`.
const RUNS_HEAD: &[&str] = &[
    "run",
    "force_seed",
    "uncertainty_seed",
    "status",
    "e_norm_initial",
    "e_norm_max_after_3s",
];
/// The columns of `runs.csv` after the checkpoints'.
const RUNS_TAIL: &[&str] = &[
    "thrust_min",
    "thrust_max",
    "joint_torque_absmax",
    "converged",
    "thrust_ok",
    "wall_s",
    "error",
];

/// The header of `runs.csv` of this layout: one `e_norm_at_<t>` column per checkpoint,
/// named by its time in seconds, and `propellant_kg` last with a flight computer.
fn runs_header(layout: &RunsLayout) -> Vec<String> {
    RUNS_HEAD
        .iter()
        .map(|c| c.to_string())
        .chain(layout.checkpoints.iter().map(|t| format!("e_norm_at_{t}")))
        .chain(RUNS_TAIL.iter().map(|c| c.to_string()))
        .chain(layout.propellant.then(|| "propellant_kg".to_string()))
        .collect()
}

fn runs_csv(layout: &RunsLayout, rows: &[RunRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(runs_header(layout)).expect("in-memory CSV");
    for r in rows {
        w.write_record(r.record()).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

fn grid_csv(times: &[f64], rows: &[RunRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["run".to_string()];
    header.extend(times.iter().map(|t| format!("t={t}")));
    w.write_record(&header).expect("in-memory CSV");
    for r in rows {
        let mut rec = vec![r.run.to_string()];
        rec.extend(r.grid_record());
        w.write_record(&rec).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

impl RunRow {
    /// Its `runs.csv` record (the numbers in shortest round-trip notation, so that reading
    /// them back gives the same bits).
    fn record(&self) -> Vec<String> {
        [
            self.run.to_string(),
            self.force_seed.to_string(),
            self.uncertainty_seed.to_string(),
            self.status.clone(),
            sci(self.e_norm_initial),
            sci(self.e_norm_max_after_3s),
        ]
        .into_iter()
        .chain(self.e_norm_at.iter().map(|&e| sci(e)))
        .chain([
            sci(self.thrust_min),
            sci(self.thrust_max),
            sci(self.joint_torque_absmax),
            self.tracking.csv().to_string(),
            self.thrust.csv().to_string(),
            format!("{:.6}", self.wall_s),
            self.error.clone(),
        ])
        .chain(self.propellant_kg.map(sci))
        .collect()
    }

    /// Its `enorm_grid.csv` values.
    fn grid_record(&self) -> impl Iterator<Item = String> + '_ {
        self.grid.iter().map(|&x| sci(x))
    }

    /// The row of a `runs.csv` record ([`RunRow::record`]) of this layout, without its
    /// grid; `Err` says what is wrong.
    fn from_record<S: AsRef<str>>(rec: &[S], layout: &RunsLayout) -> Result<Self, String> {
        let checkpoints = layout.checkpoints.len();
        let len = layout.len();
        if rec.len() != len {
            return Err(format!("{} fields; expected {len}", rec.len()));
        }
        let field = |k: usize| rec[k].as_ref();
        let f = |k: usize| -> Result<f64, String> {
            field(k)
                .parse()
                .map_err(|_| format!("bad number {:?}", field(k)))
        };
        let verdict = |k: usize| -> Result<Verdict, String> {
            Verdict::from_csv(field(k))
                .ok_or_else(|| format!("bad claim {:?} (expected true, false or empty)", field(k)))
        };
        let u = |k: usize| -> Result<u64, String> {
            field(k)
                .parse()
                .map_err(|_| format!("bad integer {:?}", field(k)))
        };
        let tail = RUNS_HEAD.len() + checkpoints;
        Ok(Self {
            run: u(0)?,
            force_seed: u(1)?,
            uncertainty_seed: u(2)?,
            status: field(3).to_string(),
            e_norm_initial: f(4)?,
            e_norm_max_after_3s: f(5)?,
            e_norm_at: (RUNS_HEAD.len()..tail).map(f).collect::<Result<_, _>>()?,
            thrust_min: f(tail)?,
            thrust_max: f(tail + 1)?,
            joint_torque_absmax: f(tail + 2)?,
            tracking: verdict(tail + 3)?,
            thrust: verdict(tail + 4)?,
            wall_s: f(tail + 5)?,
            error: field(tail + 6).to_string(),
            propellant_kg: if layout.propellant {
                Some(f(tail + 7)?)
            } else {
                None
            },
            grid: Vec::new(),
        })
    }

    /// Grid values read back ([`RunRow::grid_record`]).
    fn parse_grid<S: AsRef<str>>(values: &[S]) -> Result<Vec<f64>, String> {
        values
            .iter()
            .map(|x| {
                x.as_ref()
                    .parse::<f64>()
                    .map_err(|_| format!("bad number {:?}", x.as_ref()))
            })
            .collect()
    }

    /// Its journal record: the `runs.csv` record and the grid, as strings.
    fn journal_record(&self) -> Value {
        json!({"row": self.record(), "grid": self.grid_record().collect::<Vec<_>>()})
    }

    /// The row of a journal record, checked to be a finished run of this sweep (its
    /// layout, `grid_len` grid values).
    fn from_journal(record: &Value, layout: &RunsLayout, grid_len: usize) -> Result<Self, String> {
        let strings = |key: &str| -> Result<Vec<&str>, String> {
            record[key]
                .as_array()
                .ok_or_else(|| format!("no `{key}` list"))?
                .iter()
                .map(|v| {
                    v.as_str()
                        .ok_or_else(|| format!("`{key}` holds a non-string"))
                })
                .collect()
        };
        let mut row = Self::from_record(&strings("row")?, layout)?;
        if !["ok", "diverged", "failed"].contains(&row.status.as_str()) {
            return Err(format!("run {} has status {:?}", row.run, row.status));
        }
        row.grid = Self::parse_grid(&strings("grid")?)?;
        if row.grid.len() != grid_len {
            return Err(format!(
                "run {} has {} grid values; expected {grid_len}",
                row.run,
                row.grid.len()
            ));
        }
        Ok(row)
    }
}

/// Nearest-rank percentile of sorted finite values.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

fn percentiles(values: impl Iterator<Item = f64>) -> Value {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    json!({
        "p5": num(percentile(&v, 5.0)),
        "p50": num(percentile(&v, 50.0)),
        "p95": num(percentile(&v, 95.0)),
        "min": num(v.first().copied().unwrap_or(f64::NAN)),
        "max": num(v.last().copied().unwrap_or(f64::NAN)),
        "n": v.len(),
    })
}

/// A claim's success rate over the runs that evaluated it, with its 95 % Wilson score
/// interval; `not_evaluated` counts the others (runs that ended before 3 s, interrupted runs
/// that had not violated the claim), which are neither successes nor failures.
fn claim_rate(verdicts: impl Iterator<Item = Option<bool>>) -> Value {
    let (mut successes, mut n, mut not_evaluated) = (0, 0, 0);
    for v in verdicts {
        match v {
            Some(holds) => {
                n += 1;
                successes += usize::from(holds);
            }
            None => not_evaluated += 1,
        }
    }
    let mut r = rate(successes, n);
    r["not_evaluated"] = json!(not_evaluated);
    r
}

/// The fraction of the `n` finished runs that diverged (status `diverged`: the error grew
/// past its start, or the run blew up or ran away), with its 95 % Wilson interval.
fn divergence_rate(diverged: usize, n: usize) -> Value {
    let mut r = rate(diverged, n);
    let map = r.as_object_mut().expect("an object");
    map.remove("successes");
    map.insert("diverged".into(), json!(diverged));
    r
}

/// A success rate `successes / n` with its 95 % Wilson score interval
/// `(p + z²/2n ± z √(p(1−p)/n + z²/4n²)) / (1 + z²/n)`, `z = Φ⁻¹(0.975)`.
fn rate(successes: usize, n: usize) -> Value {
    if n == 0 {
        return json!({"successes": 0, "n": 0, "rate": null, "wilson95": null});
    }
    let (k, n_f) = (successes as f64, n as f64);
    let z = 1.959_963_984_540_054;
    let p = k / n_f;
    let denom = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt() / denom;
    json!({"successes": successes, "n": n, "rate": p, "wilson95": [centre - half, centre + half]})
}

/// The Monte Carlo summary: success rates (with Wilson intervals) and percentiles.
fn aggregate(meta: &McMeta, rows: &[RunRow]) -> Value {
    let n = rows.len();
    let both = |r: &RunRow| match (r.tracking.as_bool(), r.thrust.as_bool()) {
        (Some(false), _) | (_, Some(false)) => Some(false),
        (Some(true), Some(true)) => Some(true),
        _ => None,
    };
    let count = |status: &str| rows.iter().filter(|r| r.status == status).count();
    let interrupted = count("interrupted") > 0;
    let checkpoints = meta.scenario.checkpoints();
    let mut at = serde_json::Map::new();
    for (k, t) in checkpoints.iter().enumerate() {
        at.insert(
            format!("{t}"),
            percentiles(rows.iter().map(|r| r.e_norm_at[k])),
        );
    }
    let mut summary = json!({
        "status": if interrupted { "interrupted" } else { "ok" },
        "runs": n,
        "runs_requested": meta.runs,
        "statuses": {
            "ok": count("ok"),
            "diverged": count("diverged"),
            "failed": count("failed"),
            "interrupted": count("interrupted"),
        },
        "divergence": divergence_rate(count("diverged"), n - count("interrupted")),
        "redraw": meta.redraw,
        "seed": meta.scenario.seed,
        "success": {
            "e_norm_le_1e-6_after_3s": claim_rate(rows.iter().map(|r| r.tracking.as_bool())),
            "thrust_in_0_1_N": claim_rate(rows.iter().map(|r| r.thrust.as_bool())),
            "both": claim_rate(rows.iter().map(both)),
        },
        "e_norm_max_after_3s": percentiles(rows.iter().map(|r| r.e_norm_max_after_3s)),
        "e_norm_initial": percentiles(rows.iter().map(|r| r.e_norm_initial)),
        "e_norm_at": at,
        "thrust_min": percentiles(rows.iter().map(|r| r.thrust_min)),
        "thrust_max": percentiles(rows.iter().map(|r| r.thrust_max)),
        "joint_torque_absmax": percentiles(rows.iter().map(|r| r.joint_torque_absmax)),
        "scenario": serde_json::to_value(&meta.scenario).expect("scenario serialises"),
    });
    if meta.scenario.flight.is_some() {
        summary["propellant_kg"] =
            percentiles(rows.iter().map(|r| r.propellant_kg.unwrap_or(f64::NAN)));
    }
    summary
}

fn write_outputs(out: &Path, meta: &McMeta, rows: &[RunRow], wall_s: f64) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let times = grid_times(meta.scenario.integrator.t_end);
    write_atomic(
        &out.join("runs.csv"),
        &runs_csv(&RunsLayout::of(&meta.scenario), rows),
    )?;
    write_atomic(&out.join("enorm_grid.csv"), &grid_csv(&times, rows))?;
    let meta_text = serde_json::to_string_pretty(meta).expect("JSON") + "\n";
    write_atomic(&out.join("mc.json"), meta_text.as_bytes())?;
    let mut summary = aggregate(meta, rows);
    summary["wall_s"] = json!(wall_s);
    let text = serde_json::to_string_pretty(&summary).expect("JSON") + "\n";
    write_atomic(&out.join("summary.json"), text.as_bytes())?;
    if meta.scenario.output.figures {
        band_figure(out, &times, rows)?;
        histogram_figure(out, rows)?;
    }
    Ok(())
}

/// 5/50/95 % band of `log10 ‖e‖(t)` over the runs (at each time, over the runs still going:
/// a failed run has no values after its failure).
fn band_figure(out: &Path, times: &[f64], rows: &[RunRow]) -> Result<(), String> {
    let mut bands = [Vec::new(), Vec::new(), Vec::new()];
    for (k, &t) in times.iter().enumerate() {
        let mut col: Vec<f64> = rows
            .iter()
            .map(|r| r.grid[k])
            .filter(|x| x.is_finite())
            .collect();
        if col.is_empty() {
            continue;
        }
        col.sort_by(f64::total_cmp);
        for (b, p) in bands.iter_mut().zip([5.0, 50.0, 95.0]) {
            b.push((t, percentile(&col, p)));
        }
    }
    let [p5, p50, p95] = bands;
    let fig = Figure {
        stem: "mc_log10_e_norm_band",
        title: "Monte Carlo: log10 ||e|| (5, 50, 95 % of runs)",
        x_label: "t [s]",
        y_label: "log10 ||e|| [-]",
        series: vec![
            Series {
                label: "95 %",
                points: p95,
                colour: 1,
            },
            Series {
                label: "50 %",
                points: p50,
                colour: 0,
            },
            Series {
                label: "5 %",
                points: p5,
                colour: 2,
            },
        ],
        hline: Some(-6.0),
    };
    render(out, &fig).map(|_| ())
}

/// Histogram of the largest applied thruster force per run, as a step line.
fn histogram_figure(out: &Path, rows: &[RunRow]) -> Result<(), String> {
    // Diverged runs reach absurd forces: the histogram is over the runs that finished, on a
    // log scale (some finished runs still command enormous thrusts).
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r.status == "ok")
        .map(|r| r.thrust_max.log10())
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return Ok(());
    }
    let title = format!(
        "Monte Carlo: largest applied thruster force ({} finished runs of {})",
        v.len(),
        rows.len()
    );
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let bins = 30usize;
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for &x in &v {
        let k = (((x - lo) / width) as usize).min(bins - 1);
        *counts.entry(k).or_default() += 1;
    }
    let mut points = Vec::new();
    for k in 0..bins {
        let c = counts.get(&k).copied().unwrap_or(0) as f64;
        let x0 = lo + k as f64 * width;
        points.push((x0, c));
        points.push((x0 + width, c));
    }
    let fig = Figure {
        stem: "mc_thrust_max_histogram",
        title: &title,
        x_label: "log10 max_i,t v_i [log10 N]",
        y_label: "runs",
        series: vec![Series {
            label: "",
            points,
            colour: 0,
        }],
        hline: None,
    };
    render(out, &fig).map(|_| ())
}

/// Reads a shard's rows back.
fn read_shard(dir: &Path) -> Result<(McMeta, Vec<RunRow>), InputError> {
    let path = dir.join("mc.json");
    let text = std::fs::read_to_string(&path).map_err(|e| InputError::io(&path, &e))?;
    let meta: McMeta = serde_json::from_str(&text).map_err(|e| InputError::Output {
        path: path.clone(),
        message: format!("not an mc.json: {e}"),
    })?;
    let bad = |p: &PathBuf, m: String| InputError::Output {
        path: p.clone(),
        message: m,
    };
    let runs_path = dir.join("runs.csv");
    let mut rows: Vec<RunRow> = Vec::new();
    let mut r = csv::Reader::from_path(&runs_path).map_err(|e| bad(&runs_path, e.to_string()))?;
    let header = r.headers().map_err(|e| bad(&runs_path, e.to_string()))?;
    let layout = RunsLayout::of(&meta.scenario);
    let expected = runs_header(&layout);
    if !header.iter().eq(expected.iter().map(String::as_str)) {
        return Err(bad(
            &runs_path,
            format!(
                "header {header:?} is not that of a runs.csv of this Monte Carlo: {expected:?}"
            ),
        ));
    }
    for rec in r.records() {
        let rec = rec.map_err(|e| bad(&runs_path, e.to_string()))?;
        let fields: Vec<&str> = rec.iter().collect();
        rows.push(RunRow::from_record(&fields, &layout).map_err(|m| bad(&runs_path, m))?);
    }
    let grid_path = dir.join("enorm_grid.csv");
    let mut g = csv::Reader::from_path(&grid_path).map_err(|e| bad(&grid_path, e.to_string()))?;
    let times = grid_times(meta.scenario.integrator.t_end);
    let columns = g
        .headers()
        .map_err(|e| bad(&grid_path, e.to_string()))?
        .len();
    if columns != times.len() + 1 {
        return Err(bad(
            &grid_path,
            format!(
                "{columns} columns; expected run and {} grid times",
                times.len()
            ),
        ));
    }
    let mut grid_rows = 0usize;
    for rec in g.records() {
        let rec = rec.map_err(|e| bad(&grid_path, e.to_string()))?;
        let Some(row) = rows.get_mut(grid_rows) else {
            return Err(bad(
                &grid_path,
                format!(
                    "more rows than runs.csv's {} (a shard written in part?)",
                    rows.len()
                ),
            ));
        };
        if rec[0] != row.run.to_string() {
            return Err(bad(
                &grid_path,
                format!(
                    "row {} is run {:?}, runs.csv's is run {}",
                    grid_rows + 1,
                    &rec[0],
                    row.run
                ),
            ));
        }
        let values: Vec<&str> = rec.iter().skip(1).collect();
        row.grid = RunRow::parse_grid(&values).map_err(|m| bad(&grid_path, m))?;
        grid_rows += 1;
    }
    if grid_rows != rows.len() {
        return Err(bad(
            &grid_path,
            format!(
                "{grid_rows} rows, runs.csv has {} (a shard written in part?)",
                rows.len()
            ),
        ));
    }
    Ok((meta, rows))
}

/// `spacemanip merge DIR… --out DIR`: joins shards of one Monte Carlo.
///
/// # Errors
/// Shards of different Monte Carlos, missing or duplicated runs, I/O.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(), McError> {
    let mut all: Vec<RunRow> = Vec::new();
    let mut first: Option<McMeta> = None;
    for d in dirs {
        let (meta, rows) = read_shard(d).map_err(McError::Input)?;
        let interrupted: Vec<u64> = rows
            .iter()
            .filter(|r| r.status == "interrupted")
            .map(|r| r.run)
            .take(10)
            .collect();
        if !interrupted.is_empty() {
            return Err(McError::Input(InputError::Output {
                path: d.clone(),
                message: format!(
                    "is an interrupted shard (runs {interrupted:?}… interrupted); finish it \
                     with its own `mc … --resume` command line first"
                ),
            }));
        }
        if let Some(f) = &first {
            let differs = if f.scenario != meta.scenario {
                Some("the resolved scenario".to_string())
            } else if f.runs != meta.runs {
                Some(format!("--runs ({} vs {})", meta.runs, f.runs))
            } else if f.redraw != meta.redraw {
                Some(format!(
                    "--redraw ({} vs {})",
                    meta.redraw.words(),
                    f.redraw.words()
                ))
            } else {
                None
            };
            if let Some(what) = differs {
                return Err(McError::Input(InputError::Output {
                    path: d.clone(),
                    message: format!(
                        "is a shard of a different Monte Carlo than {}: {what} differs",
                        dirs[0].display()
                    ),
                }));
            }
        } else {
            first = Some(meta);
        }
        all.extend(rows);
    }
    let Some(mut meta) = first else {
        return Err(McError::Input(InputError::Argument {
            name: "DIR".into(),
            value: "(none)".into(),
            expected: "at least one shard directory".into(),
        }));
    };
    all.sort_by_key(|r| r.run);
    let expected: Vec<u64> = (0..meta.runs).collect();
    let got: Vec<u64> = all.iter().map(|r| r.run).collect();
    if got != expected {
        let missing: Vec<u64> = expected
            .iter()
            .filter(|r| !got.contains(r))
            .copied()
            .take(10)
            .collect();
        return Err(McError::Input(InputError::Output {
            path: out.to_path_buf(),
            message: format!(
                "the shards do not cover runs 0..{} exactly once ({} rows; first missing: {missing:?})",
                meta.runs,
                got.len()
            ),
        }));
    }
    meta.shard = Shard { index: 0, count: 1 };
    let wall: f64 = all.iter().map(|r| r.wall_s).sum();
    write_outputs(out, &meta, &all, wall).map_err(McError::Other)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_rates() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 5.0), 5.0);
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 95.0), 95.0);
        // Textbook 95 % Wilson score intervals (e.g. Brown, Cai & DasGupta 2001):
        // the centre correction shows at the ends (0/10 is not (0, 0), 10/10 not (1, 1)).
        for (k, n, lo, hi) in [
            (50, 100, 0.4038, 0.5962),
            (0, 10, 0.0, 0.2775),
            (9, 10, 0.5958, 0.9821),
            (10, 10, 0.7225, 1.0),
        ] {
            let r = rate(k, n);
            let ci = r["wilson95"].as_array().unwrap();
            let (got_lo, got_hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
            assert!(
                (got_lo - lo).abs() < 1e-4 && (got_hi - hi).abs() < 1e-4,
                "{k}/{n}: ({got_lo}, {got_hi}) vs ({lo}, {hi})"
            );
            assert_eq!(r["rate"].as_f64().unwrap(), k as f64 / n as f64);
        }
        assert!(rate(0, 0)["rate"].is_null());
        // Runs that did not evaluate a claim are neither successes nor failures.
        let r = claim_rate([Some(true), None, Some(false), None, Some(true)].into_iter());
        assert_eq!(
            (r["successes"].as_u64(), r["n"].as_u64()),
            (Some(2), Some(3))
        );
        assert_eq!(r["not_evaluated"].as_u64(), Some(2));
        let r = claim_rate([None, None].into_iter());
        assert!(r["rate"].is_null() && r["wilson95"].is_null());
        // The divergence rate counts diverged runs with the same interval.
        let r = divergence_rate(9, 10);
        assert_eq!(
            (r["diverged"].as_u64(), r["n"].as_u64()),
            (Some(9), Some(10))
        );
        assert!(r.get("successes").is_none());
        let ci = r["wilson95"].as_array().unwrap();
        assert!((ci[0].as_f64().unwrap() - 0.5958).abs() < 1e-4);
        assert!((ci[1].as_f64().unwrap() - 0.9821).abs() < 1e-4);
    }

    #[test]
    fn shard_and_redraw_parse() {
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
        let r = Redraw::parse("force,initial").unwrap();
        assert!(r.force && r.initial && !r.uncertainty);
        assert_eq!(
            r.draws(7),
            Draws {
                force: 7,
                uncertainty: 0,
                initial: 7,
                sensors: 7,
            }
        );
        assert!(Redraw::parse("forces").is_err());
    }
}

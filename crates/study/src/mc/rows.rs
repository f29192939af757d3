//! A run's row: `runs.csv` and `enorm_grid.csv`, written and read back bit for bit, and the
//! row as a journal record.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;

use super::McMeta;
use super::plan::grid_times;
use crate::claims::Verdict;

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
pub(super) struct RunsLayout {
    checkpoints: Vec<f64>,
    propellant: bool,
}

impl RunsLayout {
    pub(super) fn of(scenario: &Scenario) -> Self {
        Self {
            checkpoints: scenario.checkpoints(),
            propellant: scenario.flight.is_some(),
        }
    }

    fn len(&self) -> usize {
        RUNS_HEAD.len() + self.checkpoints.len() + RUNS_TAIL.len() + usize::from(self.propellant)
    }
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
pub(super) fn runs_header(layout: &RunsLayout) -> Vec<String> {
    RUNS_HEAD
        .iter()
        .map(|c| c.to_string())
        .chain(layout.checkpoints.iter().map(|t| format!("e_norm_at_{t}")))
        .chain(RUNS_TAIL.iter().map(|c| c.to_string()))
        .chain(layout.propellant.then(|| "propellant_kg".to_string()))
        .collect()
}

/// `runs.csv` of the rows.
pub(super) fn runs_csv(layout: &RunsLayout, rows: &[RunRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(runs_header(layout)).expect("in-memory CSV");
    for r in rows {
        w.write_record(r.record()).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

/// `enorm_grid.csv` of the rows, one column per grid time.
pub(super) fn grid_csv(times: &[f64], rows: &[RunRow]) -> Vec<u8> {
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
    pub(super) fn journal_record(&self) -> Value {
        json!({"row": self.record(), "grid": self.grid_record().collect::<Vec<_>>()})
    }

    /// The row of a journal record, checked to be a finished run of this sweep (its
    /// layout, `grid_len` grid values).
    pub(super) fn from_journal(
        record: &Value,
        layout: &RunsLayout,
        grid_len: usize,
    ) -> Result<Self, String> {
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

/// A number in shortest round-trip notation.
fn sci(x: f64) -> String {
    format!("{x:e}")
}

/// Reads a shard's rows back.
pub(super) fn read_shard(dir: &Path) -> Result<(McMeta, Vec<RunRow>), InputError> {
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

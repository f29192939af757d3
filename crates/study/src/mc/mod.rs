//! Monte Carlo: `spacemanip mc` runs N realisations in parallel (rayon), each seeded from the
//! scenario seed and its run index, and `spacemanip merge` joins shards. The outputs depend
//! only on (scenario, seed, N, redraw): byte-identical for any number of threads and any
//! sharding, apart from the `wall_s` column and field.
//!
//! The sweep is split by role: `plan` (which runs, which draws, the time grid),
//! `execution` (one run with its observers), the crash-safe [`crate::journal`] of finished
//! runs, `rows` (a run's row in `runs.csv`, `enorm_grid.csv` and the journal) and
//! `statistics` (the summary's rates and percentiles), with the sweep's figures in
//! `figures`; this module runs a sweep ([`run_mc`]) and joins shards ([`merge`]).

mod execution;
mod figures;
mod plan;
mod rows;
mod statistics;

pub use plan::{Redraw, Shard};
pub use rows::RunRow;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;
use spacemanip_sim::Cancel;

use crate::journal::{self, Identity, Journal};
use execution::{one_run, progress_bar};
use figures::{band_figure, histogram_figure};
use plan::grid_times;
use rows::{RunsLayout, grid_csv, read_shard, runs_csv};
use statistics::aggregate;

/// What identifies a Monte Carlo, stored in `mc.json` so that `merge` can check shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct McMeta {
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

/// Writes the sweep's outputs: `runs.csv`, `enorm_grid.csv`, `mc.json`, `summary.json` and
/// the figures.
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

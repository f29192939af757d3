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
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use spacemanip_report::output::write_atomic;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;
use spacemanip_sim::Cancel;

use crate::console::{Console, Progress};
use crate::journal::{self, Identity, Journal};
use execution::one_run;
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
    console: &dyn Console,
) -> Result<(Journal, Vec<Value>), McError> {
    if resume
        && let Some((journal, resumed)) = Journal::resume(out, identity).map_err(McError::Input)?
    {
        if let Some(note) = resumed.dropped_note(out) {
            console.note(&note);
        }
        return Ok((journal, resumed.records));
    }
    let journal = Journal::create(out, identity).map_err(McError::Other)?;
    Ok((journal, Vec::new()))
}

/// Runs the Monte Carlo and writes its outputs to `out`, journaling each finished run
/// ([`journal`]); with `resume`, continues the journal `out` holds (only the runs it lacks
/// are run, and the outputs equal an uninterrupted run's but for wall times). Returns the
/// document written as `summary.json`; a sweep that `cancel` stopped returns it too, with
/// `"status": "interrupted"` (the caller, who set the flag, says so). The sweep's progress
/// and the journal's notes go to `console`.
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
    console: &dyn Console,
    cancel: &Cancel,
) -> Result<Value, McError> {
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
    let (journal, records) = open_journal(out, &meta.identity(), resume, console)?;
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
    let total = (todo.len() + done.len()) as u64;
    let finished = AtomicU64::new(done.len() as u64);
    console.progress(Progress::Runs {
        done: done.len() as u64,
        total,
    });
    let start = std::time::Instant::now();
    let fresh: Result<Vec<RunRow>, InputError> = pool.install(|| {
        todo.par_iter()
            .map(|&r| {
                let row = one_run(scenario, base, redraw, r, cancel)?;
                // An interrupted run is not finished: a resumed sweep runs it again.
                if row.status != "interrupted" {
                    journal.append(&row.journal_record());
                }
                let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
                console.progress(Progress::Runs { done, total });
                Ok(row)
            })
            .collect()
    });
    console.progress(Progress::Finished);
    let journaled = journal.finish();
    let fresh = fresh.map_err(McError::Input)?;
    journaled.map_err(McError::Other)?;
    let mut rows: Vec<RunRow> = done.into_values().chain(fresh).collect();
    rows.sort_by_key(|r| r.run);
    write_outputs(out, &meta, &rows, start.elapsed().as_secs_f64()).map_err(McError::Other)
}

/// Errors of `mc` and `merge`.
pub enum McError {
    /// Bad input (exit 2).
    Input(InputError),
    /// Anything else (exit 1).
    Other(String),
}

/// Writes the sweep's outputs: `runs.csv`, `enorm_grid.csv`, `mc.json`, `summary.json` and
/// the figures.
fn write_outputs(out: &Path, meta: &McMeta, rows: &[RunRow], wall_s: f64) -> Result<Value, String> {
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
    Ok(summary)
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
    write_outputs(out, &meta, &all, wall)
        .map(drop)
        .map_err(McError::Other)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::console::testing::Kept;

    fn short_paper() -> Scenario {
        let mut scenario = Scenario::default();
        scenario.integrator.t_end = 0.05;
        scenario.output.figures = false;
        scenario
    }

    fn sweep(scenario: &Scenario, out: &Path, resume: bool, console: &Kept) -> Value {
        let (shard, redraw) = (Shard::parse("0/1").unwrap(), Redraw::parse("all").unwrap());
        let result = run_mc(
            scenario,
            Path::new("."),
            3,
            Some(2),
            shard,
            redraw,
            resume,
            out,
            console,
            &Cancel::new(),
        );
        result.unwrap_or_else(|_| panic!("the sweep failed"))
    }

    /// The sweep tells its console how many runs are done, from its start to its end, and
    /// writes no line of its own; it returns the summary it wrote.
    #[test]
    fn a_sweep_reports_its_runs_to_the_console() {
        let dir = tempfile::tempdir().unwrap();
        let console = Kept::default();
        let summary = sweep(&short_paper(), dir.path(), false, &console);
        assert_eq!(summary["runs"], 3);
        let written: Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap())
                .unwrap();
        // (serde_json reads some floats back one ulp off: compare the counts.)
        for key in ["runs", "statuses", "status"] {
            assert_eq!(written[key], summary[key], "{key}");
        }
        let progress = console.progress.into_inner().unwrap();
        assert_eq!(progress.len(), 5, "{progress:?}");
        assert_eq!(progress[0], Progress::Runs { done: 0, total: 3 });
        assert_eq!(progress[4], Progress::Finished);
        let mut done: Vec<u64> = progress[1..4]
            .iter()
            .map(|p| match *p {
                Progress::Runs { done, total: 3 } => done,
                _ => panic!("not a run count: {p:?}"),
            })
            .collect();
        done.sort_unstable();
        assert_eq!(done, vec![1, 2, 3]);
        assert!(console.results.into_inner().unwrap().is_empty());
        assert!(console.notes.into_inner().unwrap().is_empty());
    }

    /// A resumed sweep whose journal ends in a line the interruption cut short says so, as
    /// a note naming the journal and the line; the resumed runs count as done from the start.
    #[test]
    fn a_resumed_sweep_notes_the_dropped_line() {
        let dir = tempfile::tempdir().unwrap();
        let scenario = short_paper();
        sweep(&scenario, dir.path(), false, &Kept::default());
        let journal = dir.path().join(journal::FILE_NAME);
        let text = std::fs::read_to_string(&journal).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        // Drop the last run's record and leave half of it, as a kill mid-write would.
        let last = lines.pop().unwrap();
        let cut = format!("{}\n{}", lines.join("\n"), &last[..last.len() / 2]);
        std::fs::write(&journal, cut).unwrap();
        let console = Kept::default();
        let summary = sweep(&scenario, dir.path(), true, &console);
        assert_eq!(summary["runs"], 3);
        let notes = console.notes.into_inner().unwrap();
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(
            notes[0].starts_with(&journal.display().to_string())
                && notes[0].contains(&format!("dropped line {}", lines.len() + 1)),
            "{}",
            notes[0]
        );
        let progress = console.progress.into_inner().unwrap();
        assert_eq!(progress[0], Progress::Runs { done: 2, total: 3 });
        assert_eq!(progress[1], Progress::Runs { done: 3, total: 3 });
    }
}

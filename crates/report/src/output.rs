//! Writing results: atomic files (temporary file, then rename), the output directory
//! policy, `timeseries.csv`.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::track::{Names, Sample};
use spacemanip_scenario::error::InputError;

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, then rename.
///
/// # Errors
/// I/O errors, with the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {e}", path.display())
    })
}

/// Prepares the output directory: refuses a non-empty existing one without `force`, creates
/// it, and checks that it is writable.
///
/// # Errors
/// [`InputError::Output`].
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), InputError> {
    let bad = |message: String| InputError::Output {
        path: dir.to_path_buf(),
        message,
    };
    if dir.exists() {
        if !dir.is_dir() {
            return Err(bad("exists and is not a directory".into()));
        }
        let non_empty = std::fs::read_dir(dir)
            .map_err(|e| bad(e.to_string()))?
            .next()
            .is_some();
        if non_empty && !force {
            return Err(bad(
                "exists and is not empty; pass --force to overwrite it".into()
            ));
        }
        if non_empty {
            remove_previous_outputs(dir).map_err(|e| bad(format!("cannot clear: {e}")))?;
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create: {e}")))?;
    let probe = dir.join(format!(".write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| bad(format!("not writable: {e}")))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// A sweep's journal in its output directory (the study crate's `journal.rs`).
pub const JOURNAL_FILE: &str = "journal.jsonl";

/// Whether `name` is a file a run writes (or a temporary file of [`write_atomic`]).
fn is_run_output(name: &str) -> bool {
    const FILES: [&str; 14] = [
        "timeseries.csv",
        "summary.json",
        "runs.csv",
        "enorm_grid.csv",
        "mc.json",
        "tune.csv",
        "tune.json",
        "compare.csv",
        "compare.json",
        "converge.csv",
        "converge.json",
        "check.csv",
        "check.json",
        JOURNAL_FILE,
    ];
    let figure = ["fig", "mc_", "compare_", "check"]
        .iter()
        .any(|p| name.starts_with(p));
    FILES.contains(&name)
        || (figure && (name.ends_with(".png") || name.ends_with(".svg")))
        || (name.starts_with('.') && name.contains(".tmp-"))
}

/// Removes the files of a previous run or sweep from `dir` (under `--force`), its journal
/// among them, so that the directory never mixes two runs (e.g. old figures beside a new
/// time series). Other files stay.
fn remove_previous_outputs(dir: &Path) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() && entry.file_name().to_str().is_some_and(is_run_output) {
            std::fs::remove_file(entry.path())?;
        }
    }
    Ok(())
}

/// `timeseries.csv` of the recorded rows, columns [`Names::header`]: `t` in plain decimal,
/// the rest in the shortest round-trip scientific notation (`6.407012969818572e-7`).
pub fn timeseries_csv(rows: &[Sample], names: &Names) -> Vec<u8> {
    timeseries_csv_with(rows, names, &[], &[])
}

/// [`timeseries_csv`] with extra columns: `header` appended to the header, `extra[k]` to
/// row `k` (a flight computer's measured state, demand and modulated thrust).
pub fn timeseries_csv_with(
    rows: &[Sample],
    names: &Names,
    header: &[String],
    extra: &[Vec<f64>],
) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut h = names.header();
    h.extend(header.iter().cloned());
    w.write_record(h).expect("in-memory CSV");
    // Each number formatted into one reused cell: no string per field.
    let mut cell = String::with_capacity(32);
    let mut field = |w: &mut csv::Writer<Vec<u8>>, x: f64| {
        cell.clear();
        write!(cell, "{x:e}").expect("a String takes any text");
        w.write_field(&cell).expect("in-memory CSV");
    };
    for (k, r) in rows.iter().enumerate() {
        w.write_field(r.t.to_string()).expect("in-memory CSV");
        let scalars = [r.e_norm, r.s_norm, r.w];
        let columns = [
            r.q.as_slice(),
            r.qd.as_slice(),
            r.e.as_slice(),
            &scalars,
            r.v.as_slice(),
            r.v_cmd.as_slice(),
            r.force.as_slice(),
            extra.get(k).map_or(&[][..], Vec::as_slice),
        ];
        for &x in columns.iter().flat_map(|c| c.iter()) {
            field(&mut w, x);
        }
        // An empty record ends the one the fields began.
        w.write_record(std::iter::empty::<&[u8]>())
            .expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

/// The default output directory of a scenario.
pub fn default_dir(name: &str) -> PathBuf {
    PathBuf::from("runs").join(name)
}

//! `spacemanip._native`: the Python extension module behind the `spacemanip` package
//! (`crates/python/python/spacemanip/`). It runs the runner library's commands (a run, Monte
//! Carlo, comparison, Theorem 1's check), the URDF multibody model, the paper's planar model
//! and the TSM law, with NumPy arrays in and out. The pure-Python package wraps it; the
//! docstrings of the public API are there and in `spacemanip/__init__.pyi`.
//!
//! Long work runs on a worker thread with the GIL released; the calling thread wakes every
//! `SIGNAL_POLL` to run Python's signal handlers, and a `KeyboardInterrupt` (or any error
//! they raise) sets the run's [`Cancel`] flag, so Ctrl-C stops the run at its next step.

mod args;
mod control;
mod model;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use numpy::{PyArray1, PyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spacemanip_report::output;
use spacemanip_report::track::Sample;
use spacemanip_scenario::Scenario;
use spacemanip_scenario::error::InputError;
use spacemanip_sim::{Cancel, Error as SimError};
use spacemanip_study::{check, compare, console, mc, run};

create_exception!(
    spacemanip,
    ScenarioError,
    PyValueError,
    "Bad input: a scenario (file, key, line, value and what was expected, as the CLI says \
     it), a `set` override, an argument, a URDF file or an output directory."
);
create_exception!(
    spacemanip,
    NumericalError,
    PyRuntimeError,
    "A run failed numerically (non-finite state, unstable step, rank-deficient B̂, singular \
     Ĵ, …). `.time` is the time of the fault [s] (None if it has none), `.state` the state \
     (q, q̇, z) there as a NumPy array (or the last recorded (q, q̇)), `.kind` the CLI's \
     `error_kind`, and `.run` the run up to the fault (for `simulate`)."
);

/// How often the calling thread checks Python's signals while Rust works.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// A bad-input error as Python's [`ScenarioError`], with the CLI's message.
fn input_err(e: &InputError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// Runs `work` on a worker thread with the GIL released, checking Python's signals every
/// [`SIGNAL_POLL`]: a signal handler's error (Ctrl-C's `KeyboardInterrupt`) sets `cancel`,
/// waits for the work to stop at its next step and is returned.
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &Cancel,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|scope| {
        let (tx, mut rx) = mpsc::channel();
        let handle = scope.spawn(move || {
            let out = work();
            let _ = tx.send(());
            out
        });
        let mut interrupted: Option<PyErr> = None;
        loop {
            let (received, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            match received {
                Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if interrupted.is_none()
                && let Err(e) = py.check_signals()
            {
                cancel.cancel();
                interrupted = Some(e);
            }
        }
        let out = py.detach(|| handle.join());
        match (interrupted, out) {
            (Some(e), _) => Err(e),
            (None, Ok(out)) => Ok(out),
            (None, Err(panic)) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                Err(PyRuntimeError::new_err(format!(
                    "internal error (a bug: please report it): {what}"
                )))
            }
        }
    })
}

/// A scenario given as a path (`is_text` false) or as TOML text; the text's relative files
/// resolve against the working directory and its errors name `<string>`.
fn load_scenario(scenario: &str, is_text: bool, set: &[String]) -> PyResult<(Scenario, PathBuf)> {
    if is_text {
        let sc =
            Scenario::from_text(scenario, Path::new("<string>"), set).map_err(|e| input_err(&e))?;
        Ok((sc, PathBuf::new()))
    } else {
        let path = Path::new(scenario);
        let sc = Scenario::load(path, set).map_err(|e| input_err(&e))?;
        Ok((sc, spacemanip_scenario::scenario::base_dir(path)))
    }
}

/// The state `(q, q̇, z)` a numerical error carries, if any.
fn error_state(e: &SimError) -> Option<Vec<f64>> {
    match e {
        SimError::NonFinite { state, .. }
        | SimError::MassMatrixNotPositiveDefinite { state, .. }
        | SimError::Control { state, .. }
        | SimError::JacobianSingular { state, .. }
        | SimError::StepSizeUnderflow { state, .. } => Some(state.clone()),
        SimError::Runaway(r) => Some(r.state.clone()),
        SimError::NewtonFailed { q, .. } => Some(q.clone()),
        _ => None,
    }
}

/// A [`NumericalError`] with `.time`, `.state`, `.kind` (and `.run`, set by the caller).
fn numerical_err(
    py: Python<'_>,
    e: &SimError,
    last: Option<&Sample>,
    message: String,
) -> PyResult<PyErr> {
    let err = NumericalError::new_err(message);
    let value = err.value(py);
    value.setattr("time", e.time())?;
    let state = error_state(e)
        .or_else(|| last.map(|s| s.q.iter().chain(&s.qd).copied().collect()))
        .unwrap_or_default();
    value.setattr("state", PyArray1::from_vec(py, state))?;
    value.setattr("kind", run::error_kind(e))?;
    value.setattr("run", py.None())?;
    Ok(err)
}

/// One finished run: its recorded rows, summary, and what `write` needs to write the CLI's
/// outputs.
#[pyclass(module = "spacemanip._native", frozen)]
struct RunData {
    scenario: Scenario,
    scenario_dir: PathBuf,
    method: &'static str,
    outcome: run::Outcome,
    summary_text: String,
}

/// Rows of `rows` as an (n_t, k) C-contiguous array of `pick(row)`.
fn matrix<'py>(
    py: Python<'py>,
    rows: &[Sample],
    k: usize,
    pick: impl Fn(&Sample) -> &[f64],
) -> Bound<'py, PyArray2<f64>> {
    let mut flat = Vec::with_capacity(rows.len() * k);
    for r in rows {
        flat.extend_from_slice(pick(r));
    }
    numpy::ndarray::Array2::from_shape_vec((rows.len(), k), flat)
        .map(|a| numpy::PyArray2::from_owned_array(py, a))
        .expect("rows of equal length")
}

/// The flight computer's columns of a run (`xim…`, `vm…`, `dem_…`, `mod_…` of
/// `timeseries.csv`).
struct Flight {
    /// `xi_measured`, `qd_measured`, `demand`, `modulated`, each with its columns' range.
    groups: [(&'static str, std::ops::Range<usize>); 4],
    header: Vec<String>,
    /// One per recorded row.
    rows: Vec<Vec<f64>>,
}

impl RunData {
    /// The flight computer's columns, if the run had a computer.
    fn flight(&self) -> Option<Flight> {
        let (header, rows) = self.outcome.flight_columns()?;
        let (nu, nt, nv) = self.outcome.flight.as_ref()?.dims;
        let groups = [
            ("xi_measured", 0..nv),
            ("qd_measured", nv..2 * nv),
            ("demand", 2 * nv..2 * nv + nu),
            ("modulated", 2 * nv + nu..2 * nv + nu + nt),
        ];
        Some(Flight {
            groups,
            header,
            rows,
        })
    }
}

#[pymethods]
impl RunData {
    /// The arrays of the recorded rows, as a dict: `t` (n_t,), `q` (n_t, nq), `qd`, `e`
    /// (n_t, nv), `e_norm`, `s_norm`, `w` (n_t,), `v`, `v_cmd` (n_t, m), `F` (n_t, 2 or 3);
    /// with a flight computer also `xi_measured`, `qd_measured` (n_t, nv), `demand` (n_t, m)
    /// and `modulated` (n_t, thrusters).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows = &self.outcome.rows;
        let n = &self.outcome.names;
        let d = PyDict::new(py);
        let column = |f: fn(&Sample) -> f64| rows.iter().map(f).collect::<Vec<_>>();
        d.set_item("t", PyArray1::from_vec(py, column(|r| r.t)))?;
        d.set_item("q", matrix(py, rows, n.q.len(), |r| &r.q))?;
        d.set_item("qd", matrix(py, rows, n.qd.len(), |r| &r.qd))?;
        d.set_item("e", matrix(py, rows, n.e.len(), |r| &r.e))?;
        d.set_item("e_norm", PyArray1::from_vec(py, column(|r| r.e_norm)))?;
        d.set_item("s_norm", PyArray1::from_vec(py, column(|r| r.s_norm)))?;
        d.set_item("w", PyArray1::from_vec(py, column(|r| r.w)))?;
        d.set_item("v", matrix(py, rows, n.v.len(), |r| &r.v))?;
        d.set_item("v_cmd", matrix(py, rows, n.v_cmd.len(), |r| &r.v_cmd))?;
        d.set_item("F", matrix(py, rows, n.force.len(), |r| &r.force))?;
        if let Some(Flight { groups, rows, .. }) = self.flight() {
            for (key, range) in groups {
                let k = range.len();
                let mut flat = Vec::with_capacity(rows.len() * k);
                for r in &rows {
                    flat.extend_from_slice(&r[range.clone()]);
                }
                let a = numpy::ndarray::Array2::from_shape_vec((rows.len(), k), flat)
                    .expect("rows of equal length");
                d.set_item(key, numpy::PyArray2::from_owned_array(py, a))?;
            }
        }
        Ok(d)
    }

    /// The column names of `timeseries.csv`, grouped as [`RunData::arrays`].
    fn names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = &self.outcome.names;
        let d = PyDict::new(py);
        d.set_item("q", n.q.clone())?;
        d.set_item("qd", n.qd.clone())?;
        d.set_item("e", n.e.clone())?;
        d.set_item("v", n.v.clone())?;
        d.set_item("v_cmd", n.v_cmd.clone())?;
        d.set_item("F", n.force.clone())?;
        d.set_item("inputs", n.inputs.clone())?;
        let mut header = n.header();
        if let Some(f) = self.flight() {
            for (key, range) in f.groups {
                d.set_item(key, f.header[range].to_vec())?;
            }
            header.extend(f.header);
        }
        d.set_item("header", header)?;
        Ok(d)
    }

    /// `summary.json` as text.
    #[getter]
    fn summary_json(&self) -> &str {
        &self.summary_text
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.name
    }

    /// `"ok"`, `"diverged"`, `"failed"` or `"interrupted"`.
    #[getter]
    fn status(&self) -> &'static str {
        self.outcome.status()
    }

    /// Writes the CLI's outputs of this run to `dir` (see `spacemanip.Run.write`).
    #[pyo3(signature = (dir, force = false, report = false))]
    fn write(&self, py: Python<'_>, dir: PathBuf, force: bool, report: bool) -> PyResult<()> {
        output::prepare_dir(&dir, force).map_err(|e| input_err(&e))?;
        py.detach(|| {
            run::write_sim_outputs(
                &dir,
                &self.scenario,
                &self.scenario_dir,
                self.method,
                &self.outcome,
                report,
                &console::Standard,
            )
        })
        .map_err(|m| pyo3::exceptions::PyOSError::new_err(format!("writing outputs: {m}")))?;
        Ok(())
    }
}

/// `simulate`: loads, builds and runs a scenario (run index `run`), recording every
/// `output.record_interval`. A numerical failure raises [`NumericalError`] whose `.run` is
/// the run up to the fault; Ctrl-C raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (scenario, is_text, set, run_index = 0))]
fn simulate(
    py: Python<'_>,
    scenario: &str,
    is_text: bool,
    set: Vec<String>,
    run_index: u64,
) -> PyResult<Py<RunData>> {
    let (sc, scenario_dir) = load_scenario(scenario, is_text, &set)?;
    let built = sc
        .build(&scenario_dir, run_index)
        .map_err(|e| input_err(&e))?;
    let cancel = Cancel::new();
    let outcome = interruptible(py, &cancel, || {
        run::execute(
            &sc,
            &built,
            Some(sc.output.record_interval),
            &console::Silent,
            &cancel,
        )
    })?;
    let method = built.method.name();
    let summary = run::sim_summary(&sc, &scenario_dir, method, &outcome);
    let summary_text = serde_json::to_string_pretty(&summary).expect("JSON") + "\n";
    let failure = outcome.error.clone();
    let last = outcome.rows.last().cloned();
    let data = Py::new(
        py,
        RunData {
            scenario: sc,
            scenario_dir,
            method,
            outcome,
            summary_text,
        },
    )?;
    match failure {
        None => Ok(data),
        Some(SimError::Interrupted { .. }) => Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(
            "run interrupted",
        )),
        Some(e) => {
            let message = data.borrow(py).outcome.failure_message(&e);
            let err = numerical_err(py, &e, last.as_ref(), message)?;
            err.value(py).setattr("run", data)?;
            Err(err)
        }
    }
}

/// `monte_carlo`: `spacemanip mc` into the prepared directory `out` (quiet).
#[pyfunction]
#[pyo3(signature = (scenario, is_text, set, runs, threads, shard, redraw, out, force))]
fn monte_carlo(
    py: Python<'_>,
    scenario: &str,
    is_text: bool,
    set: Vec<String>,
    runs: i64,
    threads: Option<i64>,
    shard: &str,
    redraw: &str,
    out: PathBuf,
    force: bool,
) -> PyResult<()> {
    // Signed here, so that a negative count is the CLI's bad input, not an OverflowError.
    let runs = u64::try_from(runs).map_err(|_| {
        ScenarioError::new_err(format!(
            "`runs` = {runs} is invalid: expected a number of runs >= 1"
        ))
    })?;
    let threads = threads
        .map(|t| {
            usize::try_from(t).map_err(|_| {
                ScenarioError::new_err(format!("`threads` = {t} is invalid: expected at least 1"))
            })
        })
        .transpose()?;
    let (sc, base) = load_scenario(scenario, is_text, &set)?;
    let shard = mc::Shard::parse(shard).map_err(|e| input_err(&e))?;
    let redraw = mc::Redraw::parse(redraw).map_err(|e| input_err(&e))?;
    if threads == Some(0) {
        return Err(ScenarioError::new_err(
            "`threads` = 0 is invalid: expected at least 1",
        ));
    }
    output::prepare_dir(&out, force).map_err(|e| input_err(&e))?;
    let cancel = Cancel::new();
    let result = interruptible(py, &cancel, || {
        mc::run_mc(
            &sc,
            &base,
            runs,
            threads,
            shard,
            redraw,
            false,
            &out,
            &console::Silent,
            &cancel,
        )
    })?;
    // An interruption is `interruptible`'s KeyboardInterrupt, raised above.
    result.map(drop).map_err(|e| match e {
        mc::McError::Input(e) => input_err(&e),
        mc::McError::Other(m) => pyo3::exceptions::PyOSError::new_err(m),
    })
}

/// `merge`: joins Monte Carlo shard directories into `out` (prepared).
#[pyfunction]
#[pyo3(signature = (dirs, out, force = false))]
fn merge(dirs: Vec<PathBuf>, out: PathBuf, force: bool) -> PyResult<()> {
    output::prepare_dir(&out, force).map_err(|e| input_err(&e))?;
    mc::merge(&dirs, &out).map_err(|e| match e {
        mc::McError::Input(e) => input_err(&e),
        mc::McError::Other(m) => pyo3::exceptions::PyOSError::new_err(m),
    })
}

/// `compare`: `spacemanip compare` of scenario files into the prepared directory `out`.
#[pyfunction]
#[pyo3(signature = (scenarios, set, out, force))]
fn compare_runs(
    py: Python<'_>,
    scenarios: Vec<PathBuf>,
    set: Vec<String>,
    out: PathBuf,
    force: bool,
) -> PyResult<()> {
    output::prepare_dir(&out, force).map_err(|e| input_err(&e))?;
    let cancel = Cancel::new();
    let result = interruptible(py, &cancel, || {
        compare::run(&scenarios, &set, &out, &console::Standard, &cancel)
    })?;
    result.map_err(|e| match e {
        compare::CompareError::Input(e) => input_err(&e),
        compare::CompareError::Other(m) => pyo3::exceptions::PyOSError::new_err(m),
    })
}

/// `check`: `spacemanip check` into the prepared directory `out`.
#[pyfunction]
#[pyo3(signature = (scenario, is_text, set, run_index, estimate_a, out, force))]
fn check_hypotheses(
    py: Python<'_>,
    scenario: &str,
    is_text: bool,
    set: Vec<String>,
    run_index: u64,
    estimate_a: bool,
    out: PathBuf,
    force: bool,
) -> PyResult<()> {
    let (sc, base) = load_scenario(scenario, is_text, &set)?;
    check::applicable(&sc).map_err(|e| input_err(&e))?;
    output::prepare_dir(&out, force).map_err(|e| input_err(&e))?;
    let cancel = Cancel::new();
    let result = interruptible(py, &cancel, || {
        check::run(
            &sc,
            &base,
            run_index,
            estimate_a,
            &out,
            &console::Standard,
            &cancel,
        )
    })?;
    result.map_err(|e| match e {
        check::CheckError::Input(e) => input_err(&e),
        check::CheckError::Numerical(m) => NumericalError::new_err(format!(
            "numerical failure: {m}; outputs up to it in {}",
            out.display()
        )),
        check::CheckError::Other(m) => pyo3::exceptions::PyOSError::new_err(m),
    })
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("NumericalError", py.get_type::<NumericalError>())?;
    m.add_class::<RunData>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(compare_runs, m)?)?;
    m.add_function(wrap_pyfunction!(check_hypotheses, m)?)?;
    model::register(m)?;
    control::register(m)?;
    Ok(())
}

//! `control.Tsm`: the paper's TSM law ([`spacemanip_control::Tsm`]) for any number of task
//! coordinates, with its state explicit, so that it can drive a plant written in Python.

use nalgebra::{DMatrix, DVector};
use numpy::{PyArray1, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spacemanip_control::{
    AnyController, ControlInput, Controller, ControllerConfig, Gains, Tsm as RsTsm,
};

use crate::NumericalError;
use crate::args::{MatrixArg, VectorArg};

/// A 1-D array argument as a vector, checked to have `n` entries (any `n` if `None`).
fn vector(a: &VectorArg<'_>, what: &str, n: Option<usize>) -> PyResult<DVector<f64>> {
    let view = a.get(what)?.as_array();
    if let Some(n) = n
        && view.len() != n
    {
        return Err(PyValueError::new_err(format!(
            "`{what}` has {} entries, expected {n} (as `e`)",
            view.len()
        )));
    }
    Ok(DVector::from_iterator(view.len(), view.iter().copied()))
}

/// A 2-D array argument as a matrix, checked to be `rows × cols` (`cols` free if `None`).
fn matrix(
    a: &MatrixArg<'_>,
    what: &str,
    rows: usize,
    cols: Option<usize>,
) -> PyResult<DMatrix<f64>> {
    let view = a.get(what)?.as_array();
    let (r, c) = view.dim();
    if r != rows || cols.is_some_and(|n| n != c) {
        return Err(PyValueError::new_err(format!(
            "`{what}` is {r} × {c}, expected {rows} × {}",
            cols.map_or("m".to_string(), |c| c.to_string())
        )));
    }
    Ok(DMatrix::from_fn(r, c, |i, j| view[(i, j)]))
}

/// Keyword settings as the JSON object serde reads a scenario section's keys from: numbers
/// and names; `refuse` says why a key is not one of the law's, if it is not.
fn settings(
    given: Option<&Bound<'_, PyDict>>,
    refuse: impl Fn(&str) -> Option<String>,
) -> PyResult<serde_json::Map<String, serde_json::Value>> {
    let mut keys = serde_json::Map::new();
    for (k, v) in given.into_iter().flat_map(|d| d.iter()) {
        let key: String = k.extract()?;
        if let Some(why) = refuse(&key) {
            return Err(PyValueError::new_err(why));
        }
        let value = if let Ok(x) = v.extract::<f64>() {
            serde_json::json!(x)
        } else if let Ok(name) = v.extract::<String>() {
            serde_json::json!(name)
        } else {
            return Err(PyValueError::new_err(format!(
                "`{key}` = {v} is invalid: expected a number (or a name)"
            )));
        };
        keys.insert(key, value);
    }
    Ok(keys)
}

/// The TSM controller (9), (12), (14), (15)/(20) with validated gains.
#[pyclass(module = "spacemanip._native", frozen)]
pub struct Tsm {
    law: RsTsm,
}

#[pymethods]
impl Tsm {
    /// Gains by keyword (the `[controller]` keys of a scenario); the others are the paper's.
    /// The keys are read by the definition a scenario file's are read by (`Gains`' serde).
    #[new]
    #[pyo3(signature = (**gains))]
    fn new(gains: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let known = serde_json::to_value(Gains::paper())
            .ok()
            .and_then(|v| v.as_object().map(|m| m.keys().cloned().collect::<Vec<_>>()))
            .unwrap_or_default();
        let keys = settings(gains, |key| {
            (!known.iter().any(|k| k == key))
                .then(|| format!("unknown gain `{key}`: expected one of {}", known.join(", ")))
        })?;
        let g: Gains =
            serde_path_to_error::deserialize(serde_json::Value::Object(keys)).map_err(|e| {
                PyValueError::new_err(format!("`{}` is invalid: {}", e.path(), e.inner()))
            })?;
        let law = RsTsm::new(g).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { law })
    }

    /// The gains as a dict (the `[controller]` keys, by the serde definition a scenario is
    /// read with), with the derived `c` and `alpha2`.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = settings_dict(py, serde_json::to_value(self.law.gains()))?;
        d.set_item("c", self.law.c())?;
        d.set_item("alpha2", self.law.alpha2())?;
        Ok(d)
    }
}

/// A law's settings as a dict: what serde writes of them (names as strings, numbers as
/// floats), the keys of a scenario's section.
fn settings_dict<'py>(
    py: Python<'py>,
    settings: serde_json::Result<serde_json::Value>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let value = settings.map_err(|e| PyValueError::new_err(e.to_string()))?;
    for (k, v) in value.as_object().into_iter().flatten() {
        match v {
            serde_json::Value::String(s) => d.set_item(k, s)?,
            other => d.set_item(k, other.as_f64().unwrap_or(f64::NAN))?,
        }
    }
    Ok(d)
}

/// A registered law ([`ControllerConfig`]'s kinds: the TSM law and the baselines) by its
/// `kind`, with its settings checked.
#[pyclass(name = "Law", module = "spacemanip._native", frozen)]
pub struct AnyLaw {
    config: ControllerConfig,
    law: AnyController,
}

#[pymethods]
impl AnyLaw {
    /// The law `kind` (a scenario's `[controller].kind`) with its settings by keyword (the
    /// section's other keys), read as a scenario's are.
    #[new]
    #[pyo3(signature = (kind, **settings_given))]
    fn new(kind: &str, settings_given: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let keys = settings(settings_given, |_| None)?;
        let mut track = serde_path_to_error::Track::new();
        let section =
            serde_path_to_error::Deserializer::new(serde_json::Value::Object(keys), &mut track);
        let config = ControllerConfig::deserialize_kind(kind, section)
            .map_err(|e| PyValueError::new_err(format!("`{}` is invalid: {e}", track.path())))?
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "unknown kind `{kind}`: expected one of {}",
                    ControllerConfig::KINDS.join(", ")
                ))
            })?;
        let law = config
            .build()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { config, law })
    }

    /// The law's kind.
    #[getter]
    fn kind(&self) -> &'static str {
        self.config.kind()
    }

    /// Its settings as a dict (with `kind`), as a scenario's `[controller]` section writes
    /// them.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        settings_dict(py, serde_json::to_value(self.config))
    }

    /// One evaluation of the law; see `spacemanip.control.Law.evaluate`.
    #[pyo3(signature = (z, e, e_dot, e_dot0, pdd_d, j_hat, b_hat = None, v_norm_sq = 0.0, disturbance_gain = 0.0, mass = None, nle = None, bias = None))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        z: VectorArg<'_>,
        e: VectorArg<'_>,
        e_dot: VectorArg<'_>,
        e_dot0: VectorArg<'_>,
        pdd_d: VectorArg<'_>,
        j_hat: MatrixArg<'_>,
        b_hat: Option<MatrixArg<'_>>,
        v_norm_sq: f64,
        disturbance_gain: f64,
        mass: Option<MatrixArg<'_>>,
        nle: Option<VectorArg<'_>>,
        bias: Option<VectorArg<'_>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        // Its start is made from an input whose ė is `e_dot0` (a run's first, as
        // `Controller::start` makes it); the model `M`, `C v` and the bias `J̇ v` are the
        // identity and zeros where not given.
        let e = vector(&e, "e", None)?;
        let n = e.len();
        let z = vector(&z, "z", Some(n))?;
        let e_dot = vector(&e_dot, "e_dot", Some(n))?;
        let e_dot0 = vector(&e_dot0, "e_dot0", Some(n))?;
        let pdd_d = vector(&pdd_d, "pdd_d", Some(n))?;
        let j_hat = matrix(&j_hat, "j_hat", n, Some(n))?;
        let b_hat = b_hat.map(|b| matrix(&b, "b_hat", n, None)).transpose()?;
        let mass = match mass {
            Some(m) => matrix(&m, "mass", n, Some(n))?,
            None => DMatrix::identity(n, n),
        };
        let or_zeros = |v: Option<VectorArg<'_>>, what| match v {
            Some(v) => vector(&v, what, Some(n)),
            None => Ok(DVector::zeros(n)),
        };
        let nle = or_zeros(nle, "nle")?;
        let bias = or_zeros(bias, "bias")?;
        let input = |e_dot| ControlInput {
            e: &e,
            e_dot,
            pdd_d: &pdd_d,
            bias: &bias,
            v_norm_sq,
            disturbance_gain,
            j_hat: &j_hat,
            mass: &mass,
            nle: &nle,
            bound_rate: None,
        };
        let start = self.law.start(&input(&e_dot0));
        let cmd = self
            .law
            .control(&start, &z, &input(&e_dot))
            .map_err(|err| NumericalError::new_err(err.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("s", cmd.s.as_slice().to_pyarray(py))?;
        d.set_item("u", cmd.u.as_slice().to_pyarray(py))?;
        d.set_item("w_bound", cmd.w_bound)?;
        d.set_item("z_dot", cmd.z_dot.as_slice().to_pyarray(py))?;
        let y: DVector<f64> = &cmd.y * cmd.scale;
        d.set_item("y", y.as_slice().to_pyarray(py))?;
        if let Some(b) = b_hat {
            let v = cmd
                .inputs(&b)
                .map_err(|err| NumericalError::new_err(err.to_string()))?;
            d.set_item("inputs", PyArray1::from_slice(py, v.as_slice()))?;
        }
        Ok(d)
    }
}

/// Adds the classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Tsm>()?;
    m.add_class::<AnyLaw>()?;
    Ok(())
}

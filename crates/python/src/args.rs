//! Array arguments: anything array-like, converted to float64; one with the wrong number of
//! dimensions is refused as a `ValueError` naming the argument, its shape and what was
//! expected (numpy's own conversion raises a `TypeError`, "dimensionality mismatch", that
//! names neither).

use numpy::ndarray::Dimension;
use numpy::{AllowTypeChange, Ix1, Ix2, PyArrayLike, PyReadonlyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An array-like argument of dimension `D`, or the shape of one of another dimension.
pub enum ArrayArg<'py, D: Dimension> {
    /// The argument as a float64 array (a float64 array as it is, anything array-like
    /// converted).
    Array(PyArrayLike<'py, f64, D, AllowTypeChange>),
    /// An array-like of another number of dimensions: its shape.
    WrongShape(Vec<usize>),
}

/// A 1-D array argument.
pub type VectorArg<'py> = ArrayArg<'py, Ix1>;
/// A 2-D array argument.
pub type MatrixArg<'py> = ArrayArg<'py, Ix2>;

impl<'a, 'py, D: Dimension + 'py> FromPyObject<'a, 'py> for ArrayArg<'py, D> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match ob.extract::<PyArrayLike<'py, f64, D, AllowTypeChange>>() {
            Ok(a) => Ok(Self::Array(a)),
            Err(e) => {
                // The shape numpy reads in it, if it is array-like at all.
                let shape = ob
                    .py()
                    .import("numpy")
                    .and_then(|np| np.call_method1("shape", (ob,)))
                    .and_then(|s| s.extract::<Vec<usize>>());
                match shape {
                    Ok(shape) if Some(shape.len()) != D::NDIM => Ok(Self::WrongShape(shape)),
                    _ => Err(e),
                }
            }
        }
    }
}

impl<'py, D: Dimension> ArrayArg<'py, D> {
    /// The array, or a `ValueError` naming the argument `what`.
    pub fn get(&self, what: &str) -> PyResult<&PyReadonlyArray<'py, f64, D>> {
        match self {
            Self::Array(a) => Ok(a),
            Self::WrongShape(shape) => {
                let shape: Vec<String> = shape.iter().map(usize::to_string).collect();
                let expected = match D::NDIM {
                    Some(1) => "a 1-D array (a vector)".to_string(),
                    Some(2) => "a 2-D array (a matrix)".to_string(),
                    Some(n) => format!("a {n}-D array"),
                    None => "an array".to_string(),
                };
                Err(PyValueError::new_err(format!(
                    "`{what}` has shape ({}): expected {expected}",
                    shape.join(", ")
                )))
            }
        }
    }
}

//! `Robot` (any URDF robot: [`spacemanip_model::multibody`]) and `PaperRobot` (the paper's
//! planar 3-link arm on its 8-thruster spacecraft: [`spacemanip_model::Model`]).

use std::path::PathBuf;

use nalgebra::Matrix;
use numpy::{PyArray1, PyArray2, ToPyArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use spacemanip_model::multibody::{self, Data, Model, RootJoint};
use spacemanip_model::{Mat6, Params, Vec6};

use crate::ScenarioError;
use crate::args::VectorArg as ArrayIn;

/// The entries of a 1-D array argument (contiguous or not), checked to have `n` of them.
fn entries(a: &ArrayIn<'_>, what: &str, n: usize) -> PyResult<Vec<f64>> {
    let view = a.get(what)?.as_array();
    if view.len() != n {
        return Err(PyValueError::new_err(format!(
            "`{what}` has {} entries, expected {n}",
            view.len()
        )));
    }
    Ok(match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    })
}

/// `Err` naming `what` and the first non-finite entry.
fn finite(x: &[f64], what: &str) -> PyResult<()> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(PyValueError::new_err(format!(
            "`{what}`[{k}] = {} is invalid: expected finite numbers",
            x[k]
        ))),
        None => Ok(()),
    }
}

/// A C-contiguous (rows × cols) array of a column-major nalgebra matrix.
fn c_matrix<'py, R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    let (r, c) = m.shape();
    let mut flat = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            flat.push(m[(i, j)]);
        }
    }
    numpy::ndarray::Array2::from_shape_vec((r, c), flat)
        .map(|a| PyArray2::from_owned_array(py, a))
        .expect("r × c entries")
}

/// Any robot read from a URDF file, with its root joint (Pinocchio's conventions,
/// docs/model.md).
#[pyclass(module = "spacemanip._native")]
pub struct Robot {
    model: Model,
    data: Data,
    path: PathBuf,
}

impl Robot {
    /// `q` (nq), checked as the CLI checks it: finite, a unit quaternion for a free-flyer.
    fn check(&self, q: &ArrayIn<'_>) -> PyResult<Vec<f64>> {
        let q = entries(q, "q", self.model.nq())?;
        self.model
            .check_configuration(&q)
            .map_err(|e| PyValueError::new_err(format!("`q`: {e}")))?;
        Ok(q)
    }

    /// A velocity-sized argument `what` (nv), finite.
    fn vel(&self, v: &ArrayIn<'_>, what: &str) -> PyResult<Vec<f64>> {
        let v = entries(v, what, self.model.nv())?;
        finite(&v, what)?;
        Ok(v)
    }

    fn frame(&self, name: &str) -> PyResult<usize> {
        self.model
            .frame_id(name)
            .map_err(|e| PyValueError::new_err(format!("{}: {e}", self.path.display())))
    }
}

#[pymethods]
impl Robot {
    /// Reads `path` with root joint `root` (`"free-flyer"`, `"planar"` or `"fixed"`).
    #[staticmethod]
    #[pyo3(signature = (path, root = "free-flyer"))]
    fn from_urdf(path: PathBuf, root: &str) -> PyResult<Self> {
        let root_joint = RootJoint::from_name(root).map_err(|_| {
            ScenarioError::new_err(format!(
                "`root` = \"{root}\" is invalid: expected \"free-flyer\", \"planar\" or \"fixed\""
            ))
        })?;
        let model = Model::from_urdf_file(&path, root_joint).map_err(|e| {
            use spacemanip_model::Error as E;
            match e {
                E::Io { .. } | E::FileTooLarge { .. } => ScenarioError::new_err(e.to_string()),
                _ => ScenarioError::new_err(format!("{}: {e}", path.display())),
            }
        })?;
        let data = Data::new(&model);
        Ok(Self { model, data, path })
    }

    /// Configuration entries `nq`.
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq()
    }

    /// Velocity entries `nv`.
    #[getter]
    fn nv(&self) -> usize {
        self.model.nv()
    }

    /// The root joint: `"free-flyer"`, `"planar"` or `"fixed"`.
    #[getter]
    fn root(&self) -> &'static str {
        self.model.root().name()
    }

    /// The moving joints' names, in `q` order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// Each moving joint's `(name, index in q, index in v)`.
    #[getter]
    fn joints(&self) -> Vec<(String, usize, usize)> {
        self.model
            .joints()
            .iter()
            .map(|j| (j.name.clone(), j.idx_q, j.idx_v))
            .collect()
    }

    /// The frames' names (links and joints).
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frames().iter().map(|f| f.name.clone()).collect()
    }

    /// Total mass `[kg]`.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.model.total_mass()
    }

    /// The neutral configuration (zero joints, identity base).
    fn neutral<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.neutral().as_slice().to_pyarray(py)
    }

    /// Mass matrix `M(q)` (nv × nv), by CRBA.
    fn mass_matrix<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.check(&q)?;
        let m = multibody::crba(&self.model, &mut self.data, &q);
        Ok(c_matrix(py, m))
    }

    /// Nonlinear effects `C(q, v) v + g(q)` (nv) (zero gravity unless the model sets one).
    fn nle<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        Ok(multibody::nle(&self.model, &mut self.data, &q, &v)
            .as_slice()
            .to_pyarray(py))
    }

    /// Inverse dynamics `τ = M(q) a + C(q, v) v + g(q)` (nv), by RNEA.
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
        a: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        let a = self.vel(&a, "a")?;
        Ok(multibody::rnea(&self.model, &mut self.data, &q, &v, &a)
            .as_slice()
            .to_pyarray(py))
    }

    /// Forward dynamics `v̇ = M⁻¹ (τ − C v − g)` (nv), by ABA.
    fn aba<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
        tau: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (nq, nv) = (self.model.nq(), self.model.nv());
        let (qa, va, ta) = (
            q.get("q")?.as_array(),
            v.get("v")?.as_array(),
            tau.get("tau")?.as_array(),
        );
        let out = match (qa.as_slice(), va.as_slice(), ta.as_slice()) {
            // Contiguous and of the right sizes: checked in place, no copy.
            (Some(q), Some(v), Some(t))
                if q.len() == nq
                    && v.len() == nv
                    && t.len() == nv
                    && self.model.check_configuration(q).is_ok()
                    && finite(v, "v").is_ok()
                    && finite(t, "tau").is_ok() =>
            {
                multibody::aba(&self.model, &mut self.data, q, v, t)
            }
            _ => {
                let q = self.check(&q)?;
                let v = self.vel(&v, "v")?;
                let t = self.vel(&tau, "tau")?;
                multibody::aba(&self.model, &mut self.data, &q, &v, &t)
            }
        };
        Ok(PyArray1::from_slice(py, out.as_slice()))
    }

    /// The analytic derivatives of forward dynamics at `(q, v, tau)` (Carpentier & Mansard
    /// 2018; Pinocchio's `computeABADerivatives`): `(ddq_dq, ddq_dv, Minv)`, each nv × nv,
    /// `∂/∂q` in the tangent space at `q` (for `q ⊕ δq`, a free-flyer's base twist in the
    /// base frame) and `Minv = ∂q̈/∂τ`.
    #[allow(clippy::type_complexity)]
    fn aba_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
        tau: ArrayIn<'_>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        let t = self.vel(&tau, "tau")?;
        let (dq, dv, minv) = multibody::aba_derivatives(&self.model, &mut self.data, &q, &v, &t);
        Ok((c_matrix(py, dq), c_matrix(py, dv), c_matrix(py, minv)))
    }

    /// The analytic derivatives of inverse dynamics at `(q, v, a)` (Pinocchio's
    /// `computeRNEADerivatives`): `(dtau_dq, dtau_dv, M)`, each nv × nv, `∂/∂q` in the
    /// tangent space at `q`, `M = ∂τ/∂a`.
    #[allow(clippy::type_complexity)]
    fn rnea_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
        a: ArrayIn<'_>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        let a = self.vel(&a, "a")?;
        let (dq, dv, m) = multibody::rnea_derivatives(&self.model, &mut self.data, &q, &v, &a);
        Ok((c_matrix(py, dq), c_matrix(py, dv), c_matrix(py, m)))
    }

    /// Position of frame `frame`'s origin in the world `[m]` (3).
    fn frame_position<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        let f = self.frame(frame)?;
        multibody::forward_kinematics(&self.model, &mut self.data, &q);
        let p = multibody::frame_placement(&self.model, &self.data, f).translation;
        Ok(p.as_slice().to_pyarray(py))
    }

    /// Rotation of frame `frame` (its axes in world coordinates, 3 × 3).
    fn frame_rotation<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.check(&q)?;
        let f = self.frame(frame)?;
        multibody::forward_kinematics(&self.model, &mut self.data, &q);
        let r = multibody::frame_placement(&self.model, &self.data, f).rotation;
        Ok(c_matrix(py, &r))
    }

    /// Jacobian of frame `frame` (6 × nv, rows linear then angular, world axes at the
    /// frame's origin: Pinocchio's `LOCAL_WORLD_ALIGNED`).
    fn frame_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.check(&q)?;
        let f = self.frame(frame)?;
        multibody::forward_kinematics(&self.model, &mut self.data, &q);
        let j = multibody::frame_jacobian(&self.model, &mut self.data, f);
        Ok(c_matrix(py, j))
    }

    /// Centre of mass of the moving bodies in the world `[m]` (3).
    fn com<'py>(&mut self, py: Python<'py>, q: ArrayIn<'_>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        multibody::forward_kinematics(&self.model, &mut self.data, &q);
        let c = multibody::center_of_mass(&self.model, &self.data);
        Ok(c.as_slice().to_pyarray(py))
    }

    /// Spatial momentum (6): linear `[kg·m/s]`, then angular about the world origin
    /// `[kg·m²/s]`, world axes.
    fn momentum<'py>(
        &mut self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        multibody::forward_kinematics_velocity(&self.model, &mut self.data, &q, &v);
        let h = multibody::momentum(&self.model, &self.data);
        let out = [
            h.linear.x,
            h.linear.y,
            h.linear.z,
            h.angular.x,
            h.angular.y,
            h.angular.z,
        ];
        Ok(out.to_pyarray(py))
    }

    /// `q ⊕ v dt` on the configuration manifold (nq), as Pinocchio's `integrate(q, v dt)`.
    fn integrate<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        v: ArrayIn<'_>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.check(&q)?;
        let v = self.vel(&v, "v")?;
        let mut out = vec![0.0; q.len()];
        multibody::integrate(&self.model, &q, &v, dt, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// `q1 ⊖ q0` (nv): the velocity that `integrate` turns `q0` into `q1` with in 1 s.
    fn difference<'py>(
        &self,
        py: Python<'py>,
        q0: ArrayIn<'_>,
        q1: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q0 = self.check(&q0)?;
        let q1 = self.check(&q1)?;
        let mut out = vec![0.0; self.model.nv()];
        multibody::difference(&self.model, &q0, &q1, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot.from_urdf({:?}, root={:?})  # nq = {}, nv = {}",
            self.path.display().to_string(),
            self.model.root().name(),
            self.model.nq(),
            self.model.nv()
        )
    }
}

/// A 6-vector from a float64 array.
fn vec6(a: &ArrayIn<'_>, what: &str) -> PyResult<Vec6> {
    Ok(Vec6::from_column_slice(&entries(a, what, 6)?))
}

/// The paper's robot (Section 4): `q = (x_c, y_c, θ, y1, y2, y3)` `[m, m, rad, rad, rad,
/// rad]`, 8 thrusters and 3 joint motors.
#[pyclass(module = "spacemanip._native", frozen)]
pub struct PaperRobot {
    model: spacemanip_model::Model,
}

#[pymethods]
impl PaperRobot {
    /// The paper's parameters (Table 1).
    #[new]
    fn new() -> PyResult<Self> {
        let model = spacemanip_model::Model::new(Params::default())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { model })
    }

    /// Mass matrix `M(q)` (6 × 6) of (1) `[kg, kg·m, kg·m²]`.
    #[pyo3(name = "M")]
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = vec6(&q, "q")?;
        let dy = self.model.evaluate(&q, &Vec6::zeros());
        Ok(c_matrix(py, &dy.M))
    }

    /// Centrifugal and Coriolis forces `C(q, q̇) q̇` (6) of (1).
    fn c_qd<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        qd: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dy = self.model.evaluate(&vec6(&q, "q")?, &vec6(&qd, "qd")?);
        Ok(dy.c_qd.as_slice().to_pyarray(py))
    }

    /// Extended task vector `p = f(q)` (6), eqs (21)–(22): `(x_e, y_e, φ_3, x_c, y_c, θ)`.
    fn p<'py>(&self, py: Python<'py>, q: ArrayIn<'_>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self.model.forward_kinematics(&vec6(&q, "q")?);
        Ok(p.as_slice().to_pyarray(py))
    }

    /// Extended Jacobian `J(q) = ∂f/∂q` (6 × 6), eq. (5).
    #[pyo3(name = "J")]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let j: Mat6 = self.model.jacobian(&vec6(&q, "q")?);
        Ok(c_matrix(py, &j))
    }

    /// `J̇(q, q̇) q̇` (6).
    fn jdot_qd<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        qd: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dy = self.model.evaluate(&vec6(&q, "q")?, &vec6(&qd, "qd")?);
        Ok(dy.jdot_qd.as_slice().to_pyarray(py))
    }

    /// Control matrix `B(q)` (6 × 11), eq. (25): 8 thrusters `[N]`, then 3 joint torques.
    #[pyo3(name = "B")]
    fn control_matrix<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let b = self.model.control_matrix(&vec6(&q, "q")?);
        Ok(c_matrix(py, &b))
    }

    /// Planar momentum `(p_x, p_y, L)`: linear `[kg·m/s]`, angular about the world origin
    /// `[kg·m²/s]`.
    fn momentum<'py>(
        &self,
        py: Python<'py>,
        q: ArrayIn<'_>,
        qd: ArrayIn<'_>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let h = self.model.momentum(&vec6(&q, "q")?, &vec6(&qd, "qd")?);
        Ok([h.linear.x, h.linear.y, h.angular].to_pyarray(py))
    }

    /// Kinetic energy `[J]`.
    fn kinetic_energy(&self, q: ArrayIn<'_>, qd: ArrayIn<'_>) -> PyResult<f64> {
        Ok(self
            .model
            .kinetic_energy(&vec6(&q, "q")?, &vec6(&qd, "qd")?))
    }
}

/// Adds the classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Robot>()?;
    m.add_class::<PaperRobot>()?;
    Ok(())
}

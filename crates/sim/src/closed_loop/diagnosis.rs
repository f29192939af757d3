//! Why a run failed: the closed loop's condition at the state of a numerical fault — the
//! task Jacobian's conditioning and the coordinate that lost rank, the estimate `Ĵ` the law
//! inverts, the mass matrix's condition number, the actuators at their limits — and the
//! likely cause read from them ([`Diagnosis`], [`System::diagnose`]).
//!
//! A diagnosis is made once, after the fault: it allocates, and never runs in the loop.

use nalgebra::{DMatrix, DefaultAllocator, Dim, DimMul, OVector, U1, U3};
use spacemanip_control::Controller;
use spacemanip_disturbance::Force;
use spacemanip_model::Plant;

use super::{ClosedLoop, LoopState, LoopStorage, LoopWorkspace, Pass};
use crate::Trajectory;
use crate::system::System;

/// `σ_min / σ_max` at or below which a Jacobian counts as singular (`cond₂ J ≥ 100`): a task
/// rate in the lost direction then asks joint rates 100 times those of another, and
/// the law's rates grow past what a step can follow (docs/numerics.md has the ratios
/// measured on the paper's path and at a fault).
pub const SINGULAR_RATIO: f64 = 1e-2;

/// `cond₂ M(q)` above which the mass matrix counts as ill-conditioned: its solve loses 10
/// of the 16 digits of a double.
pub const ILL_CONDITIONED_MASS: f64 = 1e10;

/// The likely cause of a numerical fault, read from a [`Diagnosis`] in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// The fixed step lies outside the stability region the guard estimated (a run with
    /// `on_unstable` other than `"error"`): the integration, not the loop, blew up.
    StepUnstable,
    /// The true task Jacobian `J(q)` is singular ([`SINGULAR_RATIO`]): the path reached a
    /// kinematic singularity.
    TaskSingular,
    /// `J(q)` is not, but the law's estimate `Ĵ = J + ΔJ` is: the model error made it so.
    EstimateSingular,
    /// `M(q)` is ill-conditioned or not positive definite ([`ILL_CONDITIONED_MASS`]).
    MassIllConditioned,
    /// Actuators sit at their limits: the law asks more than they give, and the tracking
    /// error it cannot reject grows.
    ActuatorsSaturated,
    /// None of the above at this state.
    NotIdentified,
}

impl Cause {
    /// A stable, machine-readable name (`summary.json`'s `diagnosis.cause`).
    pub fn name(self) -> &'static str {
        match self {
            Self::StepUnstable => "step_outside_stability_region",
            Self::TaskSingular => "task_jacobian_singular",
            Self::EstimateSingular => "estimated_jacobian_singular",
            Self::MassIllConditioned => "mass_matrix_ill_conditioned",
            Self::ActuatorsSaturated => "actuators_saturated",
            Self::NotIdentified => "not_identified",
        }
    }
}

/// The closed loop at the state of a numerical fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnosis {
    /// Time of the state `[s]`.
    pub t: f64,
    /// The configuration `q` (nq; a free-flyer's base position and unit quaternion first),
    /// not the integrator's chart coordinates.
    pub q: Vec<f64>,
    /// ‖e‖ of the task error at this state `[m, rad]`.
    pub e_norm: f64,
    /// Smallest singular value of the true task Jacobian `J(q)`.
    pub task_sigma_min: f64,
    /// Its largest.
    pub task_sigma_max: f64,
    /// The task coordinate (row of `J`) that lost rank: the largest component of `J`'s left
    /// singular vector of `σ_min`.
    pub task_weakest: usize,
    /// The velocity coordinate (column of `J`) of the motion the task no longer sees: the
    /// largest component of `J`'s right singular vector of `σ_min`.
    pub velocity_weakest: usize,
    /// Smallest singular value of `Ĵ = J + ΔJ`, the estimate the law inverts.
    pub estimate_sigma_min: f64,
    /// Its largest.
    pub estimate_sigma_max: f64,
    /// `cond₂ M(q) = λ_max / λ_min` (∞ when `M` is not positive definite).
    pub mass_condition: f64,
    /// The inputs at their limits (indices into the input vector): the actuator model's
    /// slope is 0 there while its output is not (a one-sided thruster that is off is not at
    /// a limit). Empty when the law could not be evaluated ([`Diagnosis::law_evaluated`]).
    pub saturated: Vec<usize>,
    /// Whether the law could be evaluated at this state (else `saturated` is unknown).
    pub law_evaluated: bool,
    /// A fixed step `dt` larger than the smallest stable step the guard estimated during
    /// the run, `(dt, dt_stable)` `[s]` (set by the driver).
    pub unstable_step: Option<(f64, f64)>,
    /// The likely cause.
    pub cause: Cause,
}

impl Diagnosis {
    /// One sentence naming the likely cause, with the figures behind it; `names` name the
    /// task entries, the velocity coordinates and the inputs where given (else they are
    /// numbered from 1).
    pub fn describe(&self, names: &DiagnosisNames<'_>) -> String {
        let DiagnosisNames {
            task: task_names,
            velocity: velocity_names,
            inputs: input_names,
        } = *names;
        let name = |names: &[String], k: usize, what: &str| {
            names
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("{what} {}", k + 1))
        };
        let t = self.t;
        match self.cause {
            Cause::StepUnstable => {
                let (dt, dt_stable) = self.unstable_step.unwrap_or((f64::NAN, f64::NAN));
                format!(
                    "the step dt = {dt:e} s lies outside the stability region (the guard's stable \
                     step was {dt_stable:.3e} s): the integration diverged, not the loop; take \
                     dt below the stable step or the adaptive integrator"
                )
            }
            Cause::TaskSingular => format!(
                "the task Jacobian became singular near t = {t} s: σ_min = {:.3e} (σ_max = {:.3e}); \
                 the task entry that lost rank is `{}`, the motion it no longer sees mostly \
                 `{}`",
                self.task_sigma_min,
                self.task_sigma_max,
                name(task_names, self.task_weakest, "task entry"),
                name(velocity_names, self.velocity_weakest, "velocity coordinate"),
            ),
            Cause::EstimateSingular => format!(
                "the estimated Jacobian Ĵ = J + ΔJ became singular near t = {t} s: σ_min(Ĵ) = \
                 {:.3e} (σ_max = {:.3e}) while σ_min(J) = {:.3e}: the model error is too large \
                 for this configuration",
                self.estimate_sigma_min, self.estimate_sigma_max, self.task_sigma_min,
            ),
            Cause::MassIllConditioned => format!(
                "the mass matrix became ill-conditioned near t = {t} s: cond(M) = {:.3e}",
                self.mass_condition
            ),
            Cause::ActuatorsSaturated => {
                let names: Vec<String> = self
                    .saturated
                    .iter()
                    .map(|&k| name(input_names, k, "input"))
                    .collect();
                format!(
                    "actuators at their limits near t = {t} s ({}): the law asks more than they \
                     give and the tracking error grew to ‖e‖ = {:.3e}",
                    names.join(", "),
                    self.e_norm
                )
            }
            Cause::NotIdentified => format!(
                "no singular Jacobian (σ_min/σ_max = {:.1e}), no actuator at its limit and \
                 cond(M) = {:.1e} near t = {t} s: the loop's own dynamics diverged, or became \
                 faster than the integrator can follow (a control sampled or held too slowly \
                 for the law's gains does both)",
                self.task_sigma_min / self.task_sigma_max,
                self.mass_condition
            ),
        }
    }

    /// The figures and their cause read in [`Cause`]'s order.
    pub(crate) fn classify(&mut self) {
        // A figure that could not be computed (NaN) names no cause.
        let singular = |min: f64, max: f64| min <= SINGULAR_RATIO * max;
        self.cause = if self.unstable_step.is_some() {
            Cause::StepUnstable
        } else if singular(self.task_sigma_min, self.task_sigma_max) {
            Cause::TaskSingular
        } else if singular(self.estimate_sigma_min, self.estimate_sigma_max) {
            Cause::EstimateSingular
        } else if self.mass_condition > ILL_CONDITIONED_MASS {
            Cause::MassIllConditioned
        } else if !self.saturated.is_empty() {
            Cause::ActuatorsSaturated
        } else {
            Cause::NotIdentified
        };
    }
}

/// What a [`Diagnosis::describe`] calls the task entries, velocity coordinates and inputs.
#[derive(Debug, Clone, Copy, Default)]
pub struct DiagnosisNames<'a> {
    /// One per task entry (row of `J`).
    pub task: &'a [String],
    /// One per velocity coordinate (column of `J`).
    pub velocity: &'a [String],
    /// One per input.
    pub inputs: &'a [String],
}

/// Iterations the decompositions of a diagnosis may take (nalgebra's default is unbounded:
/// a matrix the iteration cannot reduce would hang the report of a fault).
const MAX_ITERATIONS: usize = 10_000;

/// The smallest and largest singular values of a square matrix, and the row and the column
/// with the largest components in the left and right singular vectors of the smallest; NaN
/// (and 0, 0) when the matrix is not finite or the iteration does not converge.
fn singular_extremes(a: DMatrix<f64>) -> (f64, f64, usize, usize) {
    let unknown = (f64::NAN, f64::NAN, 0, 0);
    if !a.iter().all(|x| x.is_finite()) {
        return unknown;
    }
    let Some(svd) = a.try_svd(true, true, f64::EPSILON, MAX_ITERATIONS) else {
        return unknown;
    };
    let sv = &svd.singular_values;
    let (k_min, &s_min) = sv
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("a non-empty matrix");
    let s_max = sv.max();
    let largest = |v: nalgebra::DVectorView<'_, f64>| {
        v.iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map_or(0, |(i, _)| i)
    };
    let u = svd.u.as_ref().expect("left singular vectors requested");
    let v_t = svd.v_t.as_ref().expect("right singular vectors requested");
    let row = largest(u.column(k_min));
    let column = largest(v_t.row(k_min).transpose().as_view());
    (s_min, s_max, row, column)
}

/// `λ_max / λ_min` of a symmetric matrix; ∞ when it is not positive definite, NaN when it is
/// not finite or the iteration does not converge.
fn symmetric_condition(m: DMatrix<f64>) -> f64 {
    if !m.iter().all(|x| x.is_finite()) {
        return f64::NAN;
    }
    let Some(eigen) = m.try_symmetric_eigen(f64::EPSILON, MAX_ITERATIONS) else {
        return f64::NAN;
    };
    let ev = eigen.eigenvalues;
    let (min, max) = (ev.min(), ev.max());
    if min > 0.0 { max / min } else { f64::INFINITY }
}

impl<P, C, T> ClosedLoop<P, C, T>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// The loop at `(t, x)` (chart coordinates around `ws.base`), with the disturbance of
    /// `t` and the law evaluated afresh; `None` if `x` is not finite.
    pub(super) fn diagnosis_at(
        &self,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        x: &LoopState<P::Nv>,
    ) -> Option<Diagnosis> {
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let plant = &self.plant;
        let (nv, nu) = (plant.nv(), plant.nu());
        let n = nv.value();
        let q = self.configuration(ws, x);
        let v = x.generic_view((n, 0), (nv, U1)).into_owned();
        let reference = self.reference(t);
        plant.evaluate(&q, &v, &reference, &mut ws.plant);
        let dense = |m: &nalgebra::OMatrix<f64, P::Nv, P::Nv>| {
            DMatrix::from_iterator(n, n, m.iter().copied())
        };
        let task = plant.task(&ws.plant);
        let e_norm = task.e.norm();
        let j = task.jacobian.clone_owned();
        let j_hat = self.uncertainty.jacobian_estimate(&j);
        let (task_sigma_min, task_sigma_max, task_weakest, velocity_weakest) =
            singular_extremes(dense(&j));
        let (estimate_sigma_min, estimate_sigma_max, ..) = singular_extremes(dense(&j_hat));
        let mass_condition = symmetric_condition(dense(plant.mass_matrix(&ws.plant)));
        // The law's command through the loop's own pass; it may fail at this state.
        let force: Force = self.input_at(t);
        let mut x_dot = x.clone();
        let law_evaluated = self
            .core(ws, t, &reference, x, &force, None, Pass::Rhs, &mut x_dot)
            .is_ok();
        let mut saturated = Vec::new();
        if law_evaluated {
            let ones = OVector::<f64, P::Nu>::from_element_generic(nu, U1, 1.0);
            let slope = plant.actuator_slope(&ws.buf.v_cmd, &ones);
            saturated
                .extend((0..nu.value()).filter(|&k| slope[k] == 0.0 && ws.buf.v_applied[k] != 0.0));
        }
        let mut d = Diagnosis {
            t,
            q: q.iter().copied().collect(),
            e_norm,
            task_sigma_min,
            task_sigma_max,
            task_weakest,
            velocity_weakest,
            estimate_sigma_min,
            estimate_sigma_max,
            mass_condition,
            saturated,
            law_evaluated,
            unstable_step: None,
            cause: Cause::NotIdentified,
        };
        d.classify();
        Some(d)
    }

    /// The state `(q, v, z)` of the chart state `x` around `ws.base`: the configuration
    /// `q` (nq) in place of the chart coordinates.
    pub(super) fn reported_state_of(&self, ws: &LoopWorkspace<P>, x: &[f64]) -> Vec<f64> {
        let plant = &self.plant;
        if plant.is_euclidean() || x.len() != 3 * plant.nv().value() {
            return x.to_vec();
        }
        let n = plant.nv().value();
        let xi =
            OVector::<f64, P::Nv>::from_iterator_generic(plant.nv(), U1, x[..n].iter().copied());
        let q = plant.retract(&ws.base, &xi);
        q.iter().chain(&x[n..]).copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn diagnosis(task: (f64, f64), estimate: (f64, f64), cond: f64, sat: &[usize]) -> Diagnosis {
        let mut d = Diagnosis {
            t: 0.5,
            q: vec![0.0],
            e_norm: 0.1,
            task_sigma_min: task.0,
            task_sigma_max: task.1,
            task_weakest: 1,
            velocity_weakest: 0,
            estimate_sigma_min: estimate.0,
            estimate_sigma_max: estimate.1,
            mass_condition: cond,
            saturated: sat.to_vec(),
            law_evaluated: true,
            unstable_step: None,
            cause: Cause::NotIdentified,
        };
        d.classify();
        d
    }

    /// The causes are read in their documented order, each at its threshold's edge.
    #[test]
    fn causes_are_read_in_order_at_their_thresholds() {
        let ok = (1.0, 2.0);
        assert_eq!(
            diagnosis((2e-2, 2.0), ok, 1.0, &[0]).cause,
            Cause::TaskSingular
        );
        assert_eq!(
            diagnosis((2.1e-2, 2.0), ok, 1.0, &[]).cause,
            Cause::NotIdentified
        );
        // What could not be computed names no cause.
        assert_eq!(
            diagnosis((f64::NAN, f64::NAN), ok, f64::NAN, &[]).cause,
            Cause::NotIdentified
        );
        assert_eq!(
            diagnosis(ok, (1e-2, 1.0), 1e12, &[0]).cause,
            Cause::EstimateSingular
        );
        assert_eq!(
            diagnosis(ok, (1.1e-2, 1.0), 1.0, &[]).cause,
            Cause::NotIdentified
        );
        assert_eq!(
            diagnosis(ok, ok, 1.1e10, &[0]).cause,
            Cause::MassIllConditioned
        );
        assert_eq!(
            diagnosis(ok, ok, 1e10, &[0]).cause,
            Cause::ActuatorsSaturated
        );
        assert_eq!(
            diagnosis(ok, ok, f64::INFINITY, &[]).cause,
            Cause::MassIllConditioned
        );
        assert_eq!(diagnosis(ok, ok, 1e10, &[]).cause, Cause::NotIdentified);
        let mut d = diagnosis((1e-9, 1.0), ok, 1.0, &[0]);
        d.unstable_step = Some((1e-3, 8e-6));
        d.classify();
        assert_eq!(d.cause, Cause::StepUnstable);
        let s = d.describe(&DiagnosisNames::default());
        assert!(s.starts_with("the step dt = 1e-3 s lies outside"), "{s}");
        assert!(s.contains("8.000e-6 s"), "{s}");
    }

    /// The sentence names the coordinate and the inputs by their names, else by number.
    #[test]
    fn descriptions_name_what_failed() {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let d = diagnosis((3e-9, 1.5), (1.0, 2.0), 1.0, &[]);
        let (task, velocity) = (names(&["e_x", "e_y"]), names(&["joint(a)"]));
        let s = d.describe(&DiagnosisNames {
            task: &task,
            velocity: &velocity,
            inputs: &[],
        });
        assert!(
            s.starts_with("the task Jacobian became singular near t = 0.5 s"),
            "{s}"
        );
        assert!(s.contains("σ_min = 3.000e-9") && s.contains("`e_y`"), "{s}");
        assert!(s.contains("`joint(a)`"), "{s}");
        let s = d.describe(&DiagnosisNames::default());
        assert!(
            s.contains("`task entry 2`") && s.contains("`velocity coordinate 1`"),
            "{s}"
        );
        let d = diagnosis((1.0, 2.0), (1.0, 2.0), 1.0, &[0, 2]);
        let inputs = names(&["thruster 1", "thruster 2", "joint elbow"]);
        let s = d.describe(&DiagnosisNames {
            inputs: &inputs,
            ..DiagnosisNames::default()
        });
        assert!(s.contains("(thruster 1, joint elbow)"), "{s}");
        let s = d.describe(&DiagnosisNames::default());
        assert!(s.contains("(input 1, input 3)"), "{s}");
    }

    /// Singular values and the weakest row of a matrix known by hand; the condition number
    /// of a diagonal matrix, and of an indefinite one.
    #[test]
    fn extremes_by_hand() {
        let a = DMatrix::from_row_slice(3, 3, &[2.0, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 5.0]);
        let (min, max, row, column) = singular_extremes(a);
        assert!((min - 1e-6).abs() < 1e-18 && (max - 5.0).abs() < 1e-14);
        assert_eq!((row, column), (1, 1));
        // A permutation moves the lost row and column apart: the small entry sits in row 2,
        // column 0.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 3.0, 0.0, 1.0, 0.0, 1e-7, 0.0, 0.0]);
        let (min, _, row, column) = singular_extremes(a);
        assert!((min - 1e-7).abs() < 1e-20);
        assert_eq!((row, column), (2, 0));
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 0.5, 2.0]));
        assert!((symmetric_condition(m) - 8.0).abs() < 1e-14);
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, -0.5]));
        assert_eq!(symmetric_condition(m), f64::INFINITY);
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, f64::INFINITY]));
        assert!(symmetric_condition(m).is_nan());
        let a = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
        assert!(singular_extremes(a).0.is_nan());
    }
}

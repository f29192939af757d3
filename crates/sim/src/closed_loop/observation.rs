//! What an accepted state's observation holds ([`Eval`]), for the observers and the
//! steppers.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMul, OVector, U1, U3};
use spacemanip_disturbance::Force;
use spacemanip_model::Plant;

use super::{CuspJacobian, LoopState, LoopStorage, StateDim};
use crate::system::Observed;

/// An observation with the analytic non-smooth Jacobian at the same state
/// ([`ClosedLoop::evaluate_with_cusp`]).
pub type EvalWithCusp<P> = (Eval<P>, Option<CuspJacobian<<P as Plant>::Nv>>);

/// Everything about the closed loop at one accepted instant: state, task error, law
/// diagnostics, commanded and applied inputs, the state derivative and, on request, the
/// analytic non-smooth Jacobian.
pub struct Eval<P: Plant>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// Time `[s]`.
    pub t: f64,
    /// The configuration `q` (nq).
    pub q: OVector<f64, P::Nq>,
    /// The integrator's state `(ξ, v, z)`.
    pub x: LoopState<P::Nv>,
    /// Its derivative.
    pub x_dot: LoopState<P::Nv>,
    /// Task error `e`.
    pub e: OVector<f64, P::Nv>,
    /// Its rate `ė`.
    pub e_dot: OVector<f64, P::Nv>,
    /// Sliding vector `s` (12) (zero for the baselines).
    pub s: OVector<f64, P::Nv>,
    /// Bound `W` (14) (zero for the baselines).
    pub w_bound: f64,
    /// The law's control `u` (task space; joint space for computed torque).
    pub u: OVector<f64, P::Nv>,
    /// Commanded input `v = B̂⁺ y` (9) `[N, N·m]`.
    pub v_cmd: OVector<f64, P::Nu>,
    /// Applied input after the actuators' post-processing `[N, N·m]`.
    pub v_applied: OVector<f64, P::Nu>,
    /// Disturbance force `F` `[N]` (world frame).
    pub force: Force,
    /// Wrench mismatch `‖B (v_applied − v_cmd)‖` of the post-processing.
    pub wrench_mismatch: f64,
    /// The law's state rate `ż` (the last block of `x_dot`), for a pass with the law's
    /// non-smooth dependence on it frozen ([`System::rhs_smooth`](crate::System::rhs_smooth)).
    pub z_rate: OVector<f64, P::Nv>,
}

// Written out: a derive would ask `P: Clone` (and `Debug`, `PartialEq`) of the plant,
// which an evaluation does not hold.
/// `dst = src` in `dst`'s buffer when the two have the same length (always, within a run).
fn copy_into<D: Dim>(dst: &mut OVector<f64, D>, src: &OVector<f64, D>)
where
    DefaultAllocator: Allocator<D>,
{
    if dst.len() == src.len() {
        dst.copy_from(src);
    } else {
        dst.clone_from(src);
    }
}

impl<P: Plant> Clone for Eval<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn clone(&self) -> Self {
        Self {
            t: self.t,
            q: self.q.clone(),
            x: self.x.clone(),
            x_dot: self.x_dot.clone(),
            e: self.e.clone(),
            e_dot: self.e_dot.clone(),
            s: self.s.clone(),
            w_bound: self.w_bound,
            u: self.u.clone(),
            v_cmd: self.v_cmd.clone(),
            v_applied: self.v_applied.clone(),
            force: self.force,
            wrench_mismatch: self.wrench_mismatch,
            z_rate: self.z_rate.clone(),
        }
    }

    /// Reuses the buffers of run-time sized vectors (nalgebra's own `clone_from` is
    /// `*self = source.clone()`, an allocation per vector: the recorder's copy of each
    /// accepted state would allocate a dozen times a step).
    fn clone_from(&mut self, source: &Self) {
        self.t = source.t;
        copy_into(&mut self.q, &source.q);
        copy_into(&mut self.x, &source.x);
        copy_into(&mut self.x_dot, &source.x_dot);
        copy_into(&mut self.e, &source.e);
        copy_into(&mut self.e_dot, &source.e_dot);
        copy_into(&mut self.s, &source.s);
        self.w_bound = source.w_bound;
        copy_into(&mut self.u, &source.u);
        copy_into(&mut self.v_cmd, &source.v_cmd);
        copy_into(&mut self.v_applied, &source.v_applied);
        self.force = source.force;
        self.wrench_mismatch = source.wrench_mismatch;
        copy_into(&mut self.z_rate, &source.z_rate);
    }
}

impl<P: Plant> PartialEq for Eval<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn eq(&self, other: &Self) -> bool {
        self.t == other.t
            && self.q == other.q
            && self.x == other.x
            && self.x_dot == other.x_dot
            && self.e == other.e
            && self.e_dot == other.e_dot
            && self.s == other.s
            && self.w_bound == other.w_bound
            && self.u == other.u
            && self.v_cmd == other.v_cmd
            && self.v_applied == other.v_applied
            && self.force == other.force
            && self.wrench_mismatch == other.wrench_mismatch
            && self.z_rate == other.z_rate
    }
}

impl<P: Plant> std::fmt::Debug for Eval<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Eval")
            .field("t", &self.t)
            .field("q", &self.q)
            .field("x", &self.x)
            .field("x_dot", &self.x_dot)
            .field("e", &self.e)
            .field("e_dot", &self.e_dot)
            .field("s", &self.s)
            .field("w_bound", &self.w_bound)
            .field("u", &self.u)
            .field("v_cmd", &self.v_cmd)
            .field("v_applied", &self.v_applied)
            .field("force", &self.force)
            .field("wrench_mismatch", &self.wrench_mismatch)
            .field("z_rate", &self.z_rate)
            .finish()
    }
}

impl<P: Plant> Eval<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// The generalised velocity `v`.
    pub fn v(&self) -> OVector<f64, P::Nv> {
        let n = self.e.shape_generic().0;
        self.x.generic_view((n.value(), 0), (n, U1)).into_owned()
    }

    /// The controller's integrated state `z`.
    pub fn z(&self) -> OVector<f64, P::Nv> {
        let n = self.e.shape_generic().0;
        self.x
            .generic_view((2 * n.value(), 0), (n, U1))
            .into_owned()
    }

    /// `ż`.
    pub fn z_dot(&self) -> OVector<f64, P::Nv> {
        let n = self.e.shape_generic().0;
        self.x_dot
            .generic_view((2 * n.value(), 0), (n, U1))
            .into_owned()
    }

    /// `‖e‖`.
    pub fn e_norm(&self) -> f64 {
        self.e.norm()
    }

    /// `‖s‖`.
    pub fn s_norm(&self) -> f64 {
        self.s.norm()
    }
}

impl<P: Plant> Observed<StateDim<P::Nv>> for Eval<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn time(&self) -> f64 {
        self.t
    }
    fn state(&self) -> &LoopState<P::Nv> {
        &self.x
    }
    fn rate(&self) -> &LoopState<P::Nv> {
        &self.x_dot
    }
    fn input(&self) -> Force {
        self.force
    }
}

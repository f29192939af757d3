//! A run's mutable side of the loop: the held control, the cusp Jacobian of the last
//! observation, the buffers of a pass ([`LoopWorkspace`]) and what a pass computes
//! ([`Pass`]).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};
use spacemanip_control::{Command, Cusp};
use spacemanip_model::{Plant, PlantStorage};

/// A control held over a zero-order-hold interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Held<Nv: Dim, Nu: Dim>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nu>,
{
    /// The law's control at the start of the interval.
    pub u: OVector<f64, Nv>,
    /// Commanded inputs.
    pub v_cmd: OVector<f64, Nu>,
    /// The applied inputs over the interval, if a flight computer's thrusters set them
    /// ([`crate::flight`]); else the plant's post-processing of `v_cmd`.
    pub valves: Option<crate::flight::Valves<Nu>>,
}

/// The analytic part of the closed loop's Jacobian at one state, from the law's cusps
/// ([`Controller::cusp`](spacemanip_control::Controller::cusp)): the rows of `ż` and the rank-one term `v̇_W (w_ξ, w_v)ᵀ` of the rows
/// of `v̇`.
#[derive(Debug, Clone, PartialEq)]
pub struct CuspJacobian<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// `∂ż/∂ξ ≈ D1 J`.
    pub z_q: OMatrix<f64, N, N>,
    /// `∂ż/∂v = D2 J`.
    pub z_qd: OMatrix<f64, N, N>,
    /// `∂ż/∂t = −D1 ṗ_d − D2 p̈_d`.
    pub z_t: OVector<f64, N>,
    /// `∂v̇/∂W` (zero when the law's output is held).
    pub qdd_w: OVector<f64, N>,
    /// The cusp part of `∂W/∂ξ`: `(∂ż/∂ξ)ᵀ n`.
    pub w_q: OVector<f64, N>,
    /// The cusp part of `∂W/∂v`: `(∂ż/∂v)ᵀ n`.
    pub w_qd: OVector<f64, N>,
    /// The cusp part of `∂W/∂t`: `nᵀ ∂ż/∂t`.
    pub w_t: f64,
}

impl<N: Dim> CuspJacobian<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// Zeros of dimension `n`.
    pub fn zeros_generic(n: N) -> Self {
        let zero = OVector::<f64, N>::zeros_generic(n, U1);
        Self {
            z_q: OMatrix::<f64, N, N>::zeros_generic(n, n),
            z_qd: OMatrix::<f64, N, N>::zeros_generic(n, n),
            z_t: zero.clone(),
            qdd_w: zero.clone(),
            w_q: zero.clone(),
            w_qd: zero,
            w_t: 0.0,
        }
    }
}

/// The intermediate values of one pass of the loop, allocated once per run: the state's
/// blocks, the configuration, `Ĵ`, the law's command and slopes, the inputs and the
/// generalised forces.
pub(super) struct LoopBuffers<P: Plant>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    pub(super) xi: OVector<f64, P::Nv>,
    pub(super) v: OVector<f64, P::Nv>,
    pub(super) z: OVector<f64, P::Nv>,
    pub(super) q: OVector<f64, P::Nq>,
    pub(super) j_hat: OMatrix<f64, P::Nv, P::Nv>,
    /// The elimination of `Ĵ`'s determinant.
    pub(super) lu_work: OMatrix<f64, P::Nv, P::Nv>,
    pub(super) command: Command<P::Nv>,
    pub(super) law_cusp: Cusp<P::Nv>,
    /// `B̂⁺ y` before the law's scale.
    pub(super) v_y: OVector<f64, P::Nu>,
    pub(super) v_cmd: OVector<f64, P::Nu>,
    pub(super) v_applied: OVector<f64, P::Nu>,
    /// Two input-sized temporaries.
    pub(super) du: OVector<f64, P::Nu>,
    pub(super) du_slope: OVector<f64, P::Nu>,
    /// `J_dᵀ F`.
    pub(super) disturbance: OVector<f64, P::Nv>,
    /// A generalised force: `B v + J_dᵀ F − C v`, `B Δv`.
    pub(super) force: OVector<f64, P::Nv>,
    pub(super) v_dot: OVector<f64, P::Nv>,
    pub(super) chart_rate: OVector<f64, P::Nv>,
}

impl<P: Plant> Clone for LoopBuffers<P>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    fn clone(&self) -> Self {
        Self {
            xi: self.xi.clone(),
            v: self.v.clone(),
            z: self.z.clone(),
            q: self.q.clone(),
            j_hat: self.j_hat.clone(),
            lu_work: self.lu_work.clone(),
            command: self.command.clone(),
            law_cusp: self.law_cusp.clone(),
            v_y: self.v_y.clone(),
            v_cmd: self.v_cmd.clone(),
            v_applied: self.v_applied.clone(),
            du: self.du.clone(),
            du_slope: self.du_slope.clone(),
            disturbance: self.disturbance.clone(),
            force: self.force.clone(),
            v_dot: self.v_dot.clone(),
            chart_rate: self.chart_rate.clone(),
        }
    }
}

/// Two input-sized and one velocity-sized temporaries of [`ClosedLoop::cusp_into`].
pub(super) type CuspScratch<'a, P> = (
    &'a mut OVector<f64, <P as Plant>::Nu>,
    &'a mut OVector<f64, <P as Plant>::Nu>,
    &'a mut OVector<f64, <P as Plant>::Nv>,
);

/// The closed loop's per-run buffers: the plant's workspace, the base point of the
/// configuration chart (the configuration itself on a Euclidean plant, never read there),
/// the last cusp Jacobian and every intermediate of a pass (allocated once: a pass
/// allocates nothing when the plant and the law write into buffers).
pub struct LoopWorkspace<P: Plant>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    /// The plant's buffers.
    pub plant: P::Workspace,
    /// `q_b` of `q = q_b ⊕ δ`.
    pub base: OVector<f64, P::Nq>,
    /// The analytic non-smooth Jacobian of the last observation made with it (for the TSM
    /// law), for [`System::analytic_jacobian`](crate::System::analytic_jacobian); read only if `has_cusp`.
    pub cusp: CuspJacobian<P::Nv>,
    /// Whether `cusp` holds the last observation's cusp Jacobian.
    pub has_cusp: bool,
    pub(super) buf: LoopBuffers<P>,
}

impl<P: Plant> LoopWorkspace<P>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    /// The cusp Jacobian of the last observation made with it, if it has one.
    pub fn cusp(&self) -> Option<&CuspJacobian<P::Nv>> {
        self.has_cusp.then_some(&self.cusp)
    }
}

impl<P: Plant> Clone for LoopWorkspace<P>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    fn clone(&self) -> Self {
        Self {
            plant: self.plant.clone(),
            base: self.base.clone(),
            cusp: self.cusp.clone(),
            has_cusp: self.has_cusp,
            buf: self.buf.clone(),
        }
    }
}

impl<P: Plant> std::fmt::Debug for LoopWorkspace<P>
where
    DefaultAllocator: PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopWorkspace")
            .field("plant", &self.plant)
            .field("base", &self.base)
            .finish()
    }
}

/// What a pass computes besides `ẋ`.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Pass<'a, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// A stage of an integrator: `ẋ` only.
    Rhs,
    /// An accepted state: health check and the observer's diagnostics.
    Observe,
    /// As `Observe`, plus the analytic non-smooth Jacobian.
    ObserveWithCusp,
    /// A stage with the law's non-smooth dependence on `ż` frozen at this rate (finite
    /// differences of the smooth part).
    FixedBoundRate(&'a OVector<f64, N>),
}

impl<N: Dim> Pass<'_, N>
where
    DefaultAllocator: Allocator<N>,
{
    pub(super) fn observes(self) -> bool {
        matches!(self, Pass::Observe | Pass::ObserveWithCusp)
    }
}

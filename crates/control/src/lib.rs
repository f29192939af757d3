//! Plant-agnostic robust task-space control: the non-singular terminal sliding mode (TSM)
//! and the estimated extended transposed-Jacobian law of "Robust Trajectory Tracking Control
//! of Space Manipulators in Extended Task Space" (Section 3), and two baselines on the same
//! interface.
//!
//! The crate knows no robot. A plant with `N` task coordinates (= its generalised
//! velocities: the extended task space is square) supplies a [`ControlInput`] — the task
//! error and its rate, `p̈_d`, the bound's ingredients, the estimate `Ĵ` and, for
//! model-based laws, its model of `M` and `C v` — and a [`Controller`] returns a [`Command`]:
//! a generalised force `y` to be realised by the plant's inputs through the allocation (9)
//! `v = B̂⁺ y` ([`allocate`], [`Command::inputs`]), with diagnostics.
//!
//! - [`Tsm`]: sliding vector (12) `s = ė − ė(0) + z`, `ż = ω0 sig(e)^α1 + ω1 sig(ė)^α2`;
//!   bound (14) `W = w1‖v‖² + w2 α + ‖ż − p̈_d‖`; laws (15) (sign) and (20) (boundary
//!   layer), `u = −(c/a)(W + c0) s / max(‖s‖, ε)`; gain `c = c' / (1 − (b1 + b2)/a)`
//!   (Theorem 1); `y = Ĵᵀ u`.
//! - [`TransposePd`]: `y = Ĵᵀ (−K_p e − K_d ė)`; [`ComputedTorque`]:
//!   `y = M̂ Ĵ⁻¹(p̈_d − K_d ė − K_p e − J̇v) + Ĉv`.
//! - [`Uncertainty`]: the injection (27) `Ĵ = J + ΔJ`, `B̂ = B + ΔB`.
//!
//! A law is an immutable value; its memory is explicit: what it fixes at the start
//! ([`Controller::start`]: the TSM's `ė(0)`) and an integrated state `z` (`N` numbers; the
//! TSM's integral of (12)) whose rate the command returns. One law drives any number of runs
//! in parallel. Laws are generic over nalgebra dimensions: `Const<N>` for a fixed-size
//! plant, `Dyn` for one sized at run time, from the same code.
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use spacemanip_control::{ControlInput, Controller, Gains, Tsm};
//! let law = Tsm::new(Gains::paper()).unwrap();
//! let (e, e_dot) = (SVector::<f64, 2>::from([1e-3, -2e-3]), SVector::zeros());
//! let (zero, j_hat) = (SVector::zeros(), SMatrix::<f64, 2, 2>::identity());
//! let input = ControlInput {
//!     e: &e,
//!     e_dot: &e_dot,
//!     pdd_d: &zero,
//!     bias: &zero,
//!     v_norm_sq: 0.0,
//!     disturbance_gain: 0.0,
//!     j_hat: &j_hat,
//!     mass: &j_hat,
//!     nle: &zero,
//!     bound_rate: None,
//! };
//! let start = law.start(&input);
//! let command = law.control(&start, &SVector::zeros(), &input).unwrap();
//! // s = 0 at t = 0 by construction of (12), so u = 0.
//! assert_eq!(command.s, SVector::<f64, 2>::zeros());
//! let v = command.inputs(&SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0)).unwrap();
//! assert_eq!(v.len(), 3);
//! ```

mod allocation;
mod computed_torque;
mod config;
mod error;
mod transpose_pd;
mod tsm;
mod uncertainty;

pub use allocation::{RANK_TOL, allocate, pseudo_inverse};
pub use computed_torque::ComputedTorque;
pub use config::{AnyController, AnyStart, ControllerConfig, PdGains, RegisteredLaw};
pub use error::Error;
pub use spacemanip_settings::InvalidConfig;
pub use transpose_pd::TransposePd;
pub use tsm::{Gains, Law, Tsm, TsmStart, sig};
pub use uncertainty::Uncertainty;

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// What a law sees of the plant at one instant, in task coordinates (`N` of them) unless
/// said otherwise.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a, N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// Task error `e = f(q) − p_d(t)`, measured with the true kinematics.
    pub e: &'a OVector<f64, N>,
    /// Its rate `ė = J(q) v − ṗ_d(t)`.
    pub e_dot: &'a OVector<f64, N>,
    /// Desired task acceleration `p̈_d(t)`.
    pub pdd_d: &'a OVector<f64, N>,
    /// The task's velocity-product bias `J̇ v` (`ë = J v̇ + J̇ v − p̈_d`).
    pub bias: &'a OVector<f64, N>,
    /// `‖v‖²` of the generalised velocity, for the bound (14).
    pub v_norm_sq: f64,
    /// `‖J_dᵀ‖₂` of the disturbance frame's Jacobian: a law assuming `‖F‖ ≤ F_bound` bounds
    /// the disturbance (2) by `α = ‖J_dᵀ‖₂ F_bound`.
    pub disturbance_gain: f64,
    /// The estimated task Jacobian `Ĵ` (N × N).
    pub j_hat: &'a OMatrix<f64, N, N>,
    /// The law's model of the mass matrix `M(q)` (generalised coordinates, N × N).
    pub mass: &'a OMatrix<f64, N, N>,
    /// The law's model of `C(q, v) v`.
    pub nle: &'a OVector<f64, N>,
    /// For finite differences of the smooth part of the closed loop: a law whose command
    /// depends on its own state rate `ż` through a non-smooth term (the TSM's
    /// `W ∋ ‖ż − p̈_d‖`) uses this rate there instead. `None` in normal use.
    pub bound_rate: Option<&'a OVector<f64, N>>,
}

/// A law's output at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Command<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// The generalised force to realise, `y` (N): the inputs are `v = scale · B̂⁺ y` (9).
    pub y: OVector<f64, N>,
    /// Its scale (see `y`): the TSM returns `y = Ĵᵀ s` and `scale = κ` of `u = κ s`, so that
    /// the allocation, which is linear, need not wait for `κ`; 1 for the others.
    pub scale: f64,
    /// The control in the law's own space (task space for the TSM and PD: `u`; joint space
    /// for computed torque: `τ`).
    pub u: OVector<f64, N>,
    /// Sliding vector `s` (12) (zero for laws without one).
    pub s: OVector<f64, N>,
    /// Bound `W` (14) (zero for laws without one).
    pub w_bound: f64,
    /// The rate `ż` of the law's integrated state (zero for laws without one).
    pub z_dot: OVector<f64, N>,
}

impl<N: Dim> Command<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// A command of `n` zeros: the buffers [`Controller::control_into`] writes into.
    pub fn zeros_generic(n: N) -> Self {
        let zero = OVector::<f64, N>::zeros_generic(n, nalgebra::U1);
        Self {
            y: zero.clone(),
            scale: 1.0,
            u: zero.clone(),
            s: zero.clone(),
            w_bound: 0.0,
            z_dot: zero,
        }
    }

    /// The plant's inputs `v = scale · B̂⁺ y` for its estimated actuation matrix `b_hat`
    /// (N × M, full row rank), by the general allocation (9) ([`allocate`]).
    ///
    /// # Errors
    /// [`Error::RankDeficient`] as [`allocate`].
    pub fn inputs<M: Dim>(&self, b_hat: &OMatrix<f64, N, M>) -> Result<OVector<f64, M>, Error>
    where
        DefaultAllocator: Allocator<M> + Allocator<N, M> + Allocator<N, N>,
    {
        Ok(allocate(b_hat, &self.y)? * self.scale)
    }
}

/// The analytic non-smooth part of a law's slopes ([`Controller::cusp`]): the TSM's
/// fractional powers have cusps at `e_i, ė_i = 0` whose slopes grow without bound, which no
/// finite difference resolves.
#[derive(Debug, Clone, PartialEq)]
pub struct Cusp<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// `∂ż_i/∂e_i` (`ż` is element-wise in `e`, `ė`).
    pub z_e: OVector<f64, N>,
    /// `∂ż_i/∂ė_i`.
    pub z_e_dot: OVector<f64, N>,
    /// Whether the command depends on `ż` through one scalar `φ` (the TSM's
    /// `W ∋ ‖ż − p̈_d‖`); then `dy_dphi` and `dphi_dz` hold its slopes, else they are not read.
    pub through_rate: bool,
    /// `∂y/∂φ` (read if `through_rate`).
    pub dy_dphi: OVector<f64, N>,
    /// `∂φ/∂ż` (read if `through_rate`).
    pub dphi_dz: OVector<f64, N>,
}

impl<N: Dim> Cusp<N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Slopes of `n` zeros, no rate dependence: the buffers [`Controller::cusp_into`]
    /// writes into.
    pub fn zeros_generic(n: N) -> Self {
        let zero = OVector::<f64, N>::zeros_generic(n, nalgebra::U1);
        Self {
            z_e: zero.clone(),
            z_e_dot: zero.clone(),
            through_rate: false,
            dy_dphi: zero.clone(),
            dphi_dz: zero,
        }
    }
}

/// A task-space control law with explicit memory: an immutable value (its gains).
pub trait Controller<N: Dim>: Send + Sync + std::fmt::Debug
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// What the law fixes at the start of a run (the TSM: `ė(0)`).
    type Start: Clone + std::fmt::Debug;

    /// Short name for tables and figures (`"tsm"`, `"transpose-pd"`, …).
    fn name(&self) -> &'static str;

    /// The memory fixed by the first input of a run.
    fn start(&self, input: &ControlInput<'_, N>) -> Self::Start;

    /// The command at one instant, with the integrated state `z`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] if an input is not finite; a model-based law may also fail on
    /// its model ([`Error::SingularJacobian`]).
    fn control(
        &self,
        start: &Self::Start,
        z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
    ) -> Result<Command<N>, Error>;

    /// [`Controller::control`] written into `out` (a command of this law's size, e.g. from
    /// [`Command::zeros_generic`]), so that a loop sized at run time reuses its buffers. By
    /// default the owned command moved in (which allocates for run-time sizes).
    ///
    /// # Errors
    /// As [`Controller::control`].
    fn control_into(
        &self,
        start: &Self::Start,
        z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
        out: &mut Command<N>,
    ) -> Result<(), Error> {
        *out = self.control(start, z, input)?;
        Ok(())
    }

    /// Whether the law reads the model `mass` and `nle` of its [`ControlInput`] (a plant
    /// need not compute them for one that does not). By default `true`.
    fn reads_model(&self) -> bool {
        true
    }

    /// The analytic non-smooth slopes at `input` with sliding vector `s` and state rate
    /// `z_dot` of [`Controller::control`]'s command; `None` (the default) for a smooth law.
    fn cusp(
        &self,
        input: &ControlInput<'_, N>,
        s: &OVector<f64, N>,
        z_dot: &OVector<f64, N>,
    ) -> Option<Cusp<N>> {
        let _ = (input, s, z_dot);
        None
    }

    /// [`Controller::cusp`] written into `out` (of this law's size, e.g. from
    /// [`Cusp::zeros_generic`]); `false` for a smooth law. By default the owned slopes moved
    /// in.
    fn cusp_into(
        &self,
        input: &ControlInput<'_, N>,
        s: &OVector<f64, N>,
        z_dot: &OVector<f64, N>,
        out: &mut Cusp<N>,
    ) -> bool {
        match self.cusp(input, s, z_dot) {
            Some(c) => {
                *out = c;
                true
            }
            None => false,
        }
    }

    /// The width `ε` of the law's boundary layer, if it has one (for chattering
    /// diagnostics).
    fn boundary_layer(&self) -> Option<f64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{SMatrix, SVector};

    use super::*;

    /// `v = scale · B̂⁺ y` by hand: for `B̂ = [[1, 0, 0], [0, 1, 1]]`, `B̂B̂ᵀ = diag(1, 2)`,
    /// so `B̂⁺ (1, 2) = B̂ᵀ (1, 1) = (1, 1, 1)`, scaled by 2.5.
    #[test]
    fn inputs_are_the_scaled_minimum_norm_allocation() {
        let command = Command {
            y: SVector::<f64, 2>::new(1.0, 2.0),
            scale: 2.5,
            u: SVector::zeros(),
            s: SVector::zeros(),
            w_bound: 0.0,
            z_dot: SVector::zeros(),
        };
        let b_hat = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0);
        let v = command.inputs(&b_hat).unwrap();
        assert!((v - SVector::<f64, 3>::repeat(2.5)).amax() < 1e-15, "{v}");
    }
}

//! The controlled robot as a closed loop sees it: [`Plant`].
//!
//! In the Pinocchio spirit, a plant is an immutable model plus a caller-owned
//! [`Plant::Workspace`] that [`Plant::evaluate`] fills at one state `(q, v)` and the accessor
//! methods read — no allocation per call for fixed-size plants, one workspace per thread.
//! A plant is everything between the controller's command and the task error: the
//! equations of motion (1) `M(q) v̇ + C(q, v) v = B(q) u + d`, the actuators (the command
//! `u` becomes the applied input by [`Plant::apply_actuators`], e.g. the paper's
//! clip-and-double of push-only thrusters), the extended task map (5), (21)–(22) with its
//! Jacobian `J` and bias `J̇ v`, and the frame at which the disturbance force enters (23).
//!
//! Dimensions are nalgebra [`Dim`]s, so the same loop serves a plant of fixed size (the
//! paper's robot: `Const<6>` coordinates, `Const<11>` inputs) and one sized at run time (a
//! URDF robot: `Dyn`). The extended task space is square: the task has `nv` coordinates.
//!
//! Configurations need not be Euclidean: a free-flying base has a unit quaternion
//! (`nq = nv + 1`). An integrator then works in the chart `q = q_b ⊕ δ` around a base point
//! `q_b` ([`Plant::retract`]), where `δ ∈ R^nv` obeys `δ̇ = dexp⁻¹_δ(v)`
//! ([`Plant::chart_rate`]) — a Lie-group (Munthe-Kaas) integrator — and moves the base
//! point to the new configuration after each step. A Euclidean plant (`q̇ = v`,
//! [`Plant::is_euclidean`]) integrates `q` itself.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// nalgebra's storage for every vector and matrix a plant of dimensions `(Nq, Nv, Nu)`
/// exchanges with a loop: `q`, `v` and task vectors, inputs, `M`, `J`, `B`, `Bᵀ`.
pub trait PlantStorage<Nq: Dim, Nv: Dim, Nu: Dim>:
    Allocator<Nq>
    + Allocator<Nv>
    + Allocator<Nu>
    + Allocator<Nv, Nv>
    + Allocator<Nv, Nu>
    + Allocator<Nu, Nv>
{
}

impl<Nq: Dim, Nv: Dim, Nu: Dim> PlantStorage<Nq, Nv, Nu> for DefaultAllocator where
    DefaultAllocator: Allocator<Nq>
        + Allocator<Nv>
        + Allocator<Nu>
        + Allocator<Nv, Nv>
        + Allocator<Nv, Nu>
        + Allocator<Nu, Nv>
{
}

/// A world-frame force on the disturbance frame `[N]`, `(x, y, z)`: a planar robot's lies in
/// its plane (`z = 0`, [`Plant::force_dim`] = 2).
pub type Force = [f64; 3];

/// A sample `(p_d, ṗ_d, p̈_d)` of the desired task trajectory (task coordinates, `nv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskReference<Nv: Dim>
where
    DefaultAllocator: Allocator<Nv>,
{
    /// `p_d(t)`.
    pub p: OVector<f64, Nv>,
    /// `ṗ_d(t)`.
    pub p_dot: OVector<f64, Nv>,
    /// `p̈_d(t)`.
    pub p_ddot: OVector<f64, Nv>,
}

/// The task kinematics of one evaluation ([`Plant::task`]), in task coordinates.
#[derive(Debug, Clone, Copy)]
pub struct TaskKinematics<'w, Nv: Dim>
where
    DefaultAllocator: Allocator<Nv> + Allocator<Nv, Nv>,
{
    /// The task vector `p = f(q)` (for an orientation coordinate: its current value).
    pub p: &'w OVector<f64, Nv>,
    /// Task error `e` (`f(q) − p_d` for position-like coordinates).
    pub e: &'w OVector<f64, Nv>,
    /// Its rate `ė = J v − ṗ_d`, the exact time derivative of `e`.
    pub e_dot: &'w OVector<f64, Nv>,
    /// The task Jacobian `J` (nv × nv): `ė = J v − ṗ_d`.
    pub jacobian: &'w OMatrix<f64, Nv, Nv>,
    /// The velocity-product bias `J̇ v`: `ë = J v̇ + J̇ v − p̈_d`.
    pub bias: &'w OVector<f64, Nv>,
    /// The reference acceleration `a_d` of `ë = J v̇ + J̇ v − a_d` where it is not the
    /// trajectory's own `p̈_d` (orientation coordinates: `spacemanip_model::robot`); `None`:
    /// `a_d = p̈_d`.
    pub reference_acceleration: Option<&'w OVector<f64, Nv>>,
    /// `(∂e/∂t, ∂ė/∂t)` at fixed `(q, v)` where they are not `(−ṗ_d, −p̈_d)`; `None`: they
    /// are.
    pub time_rates: Option<TimeRates<'w, Nv>>,
}

/// `(∂e/∂t, ∂ė/∂t)` of a task at fixed `(q, v)` ([`TaskKinematics::time_rates`]).
pub type TimeRates<'w, Nv> = (&'w OVector<f64, Nv>, &'w OVector<f64, Nv>);

/// `B̂ B̂ᵀ` singular or too ill-conditioned for a structured allocation: the ratio of its
/// smallest to largest pivot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankDeficient {
    /// Smallest over largest pivot of the factorisation (0 if a pivot is not positive).
    pub ratio: f64,
}

/// How the commanded thruster forces become applied forces (Section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum ThrusterMode {
    /// The paper's post-processing: `v_i < 0 → 0`, else `v_i → 2 v_i` (push-only thrusters
    /// in opposite pairs). The default.
    #[default]
    ClipAndDouble,
    /// Apply the commanded forces unchanged (bidirectional thrusters).
    Bidirectional,
}

impl ThrusterMode {
    /// The applied force of one thruster commanded `v` `[N]`: clip-and-double applies a
    /// commanded `v ≤ 0` as `+0` (so a commanded −0, from `u = κ s` at `s = 0`, never shows).
    #[inline]
    pub fn apply(self, v: f64) -> f64 {
        match self {
            Self::ClipAndDouble => {
                if v <= 0.0 {
                    0.0
                } else {
                    2.0 * v
                }
            }
            Self::Bidirectional => v,
        }
    }

    /// The slope `∂ apply/∂v` at a command `v`: 0 or 2 for clip-and-double, 1 unchanged.
    #[inline]
    pub fn slope(self, v: f64) -> f64 {
        match self {
            Self::ClipAndDouble => {
                if v < 0.0 {
                    0.0
                } else {
                    2.0
                }
            }
            Self::Bidirectional => 1.0,
        }
    }
}

/// A robot drawn in the world frame `[m]` (planar robots at `z = 0`), for reports and
/// animations: its root body as a box, the points its links join, its end-effectors and
/// thrusters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Drawing {
    /// The root body's centre.
    pub base_center: [f64; 3],
    /// The root body's rotation (world from body), rows.
    pub base_rotation: [[f64; 3]; 3],
    /// The root body's half extents along its axes.
    pub base_half_extents: [f64; 3],
    /// Link segments `(from, to)`: mount to joint, joint to joint, joint to tip.
    pub segments: Vec<([f64; 3], [f64; 3])>,
    /// Joint origins.
    pub joints: Vec<[f64; 3]>,
    /// End-effector positions (the task's frames).
    pub end_effectors: Vec<[f64; 3]>,
    /// Thrusters: position and unit direction of the force they push with.
    pub thrusters: Vec<([f64; 3], [f64; 3])>,
}

/// What kind of actuator an input `u_k` (a column of the actuation map `B`) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A thruster on the root body: a force `[N]` along its direction.
    Thruster,
    /// A motor on a joint: a torque `[N m]` about a revolute joint, a force `[N]` along a
    /// prismatic one.
    Motor,
}

/// One actuator input, as its plant describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Its name: a thruster's (`thruster3`; the paper's `3`) or the motor's joint.
    pub name: String,
    /// Thruster or motor.
    pub kind: InputKind,
    /// The unit of its value: `N` or `N m`.
    pub unit: &'static str,
    /// The largest magnitude it applies (`None`: unlimited).
    pub limit: Option<f64>,
}

impl Input {
    /// What figures, summaries and messages call it: `thruster NAME` or `joint NAME`.
    pub fn label(&self) -> String {
        match self.kind {
            InputKind::Thruster => format!("thruster {}", self.name),
            InputKind::Motor => format!("joint {}", self.name),
        }
    }
}

/// How a run's columns and figures number a plant's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numbering {
    /// As the paper does: inputs `v1 … v11` by index (columns `v1`, `vcmd1`), its
    /// Figs. 2–15, the force on the end-effector.
    Paper,
    /// By name: columns `v_NAME`, `vcmd_NAME`; figures titled by the inputs' labels.
    ByName,
}

/// A plant's description of its coordinates and inputs: what a run's columns, figures,
/// report and monitor call them and how they read them. Built at set-up
/// ([`Plant::describe`]); nothing downstream guesses it from column names.
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    /// The dimension of a configuration `q` (`nq`).
    pub nq: usize,
    /// What each task entry is (`x_e`, `position(tool0).z`), `nv` of them.
    pub task: Vec<String>,
    /// What each velocity coordinate is (`θ`, `base vx`, `joint(elbow)`), `nv` of them.
    pub velocity: Vec<String>,
    /// The inputs in the order of `u` (`nu`): the thrusters first, then the motors.
    pub inputs: Vec<Input>,
    /// The joints with finite position limits: name, index in `q`, lower and upper limit.
    pub joint_limits: Vec<(String, usize, f64, f64)>,
    /// The dimension of the disturbance force (2 planar, 3 otherwise).
    pub force_dim: usize,
    /// How runs number the inputs and figures.
    pub numbering: Numbering,
}

impl Description {
    /// How many inputs are thrusters (they come first).
    pub fn thrusters(&self) -> usize {
        self.inputs
            .iter()
            .take_while(|i| i.kind == InputKind::Thruster)
            .count()
    }
}

/// A robot under control, as the closed loop needs it (see the module documentation).
///
/// The loop calls [`Plant::evaluate`] once per right-hand side and reads everything else
/// from the workspace; a method that takes `ws` reads the evaluation last written there.
pub trait Plant: Send + Sync
where
    DefaultAllocator: PlantStorage<Self::Nq, Self::Nv, Self::Nu>,
{
    /// Dimension of a configuration `q` (`nq`).
    type Nq: Dim;
    /// Dimension of a generalised velocity `v` and of the task (`nv`).
    type Nv: Dim;
    /// Number of actuator inputs `u` (thrusters and joint motors).
    type Nu: Dim;
    /// The buffers [`Plant::evaluate`] fills.
    type Workspace: Clone + Send + std::fmt::Debug;
    /// A structured solver of the allocation (9), if the plant has one
    /// ([`Plant::structured_allocator`]).
    type Allocator: Clone + Send + Sync + std::fmt::Debug;

    /// `nq`.
    fn nq(&self) -> Self::Nq;
    /// `nv`.
    fn nv(&self) -> Self::Nv;
    /// The number of inputs.
    fn nu(&self) -> Self::Nu;
    /// A workspace for [`Plant::evaluate`].
    fn workspace(&self) -> Self::Workspace;
    /// The components of the disturbance force that act: 2 (`x`, `y`) for a planar robot,
    /// 3 in space.
    fn force_dim(&self) -> usize;

    /// Whether `q̇ = v` on a Euclidean configuration space (`nq = nv`): then an integrator
    /// integrates `q` itself and never calls [`Plant::retract`] or [`Plant::chart_rate`].
    fn is_euclidean(&self) -> bool;

    /// The configuration `q_b ⊕ δ` of the chart at `q_b` (`δ`: nv local coordinates).
    fn retract(
        &self,
        base: &OVector<f64, Self::Nq>,
        delta: &OVector<f64, Self::Nv>,
    ) -> OVector<f64, Self::Nq>;

    /// `δ̇ = dexp⁻¹_δ(v)`: the rate of the chart coordinates `δ` at velocity `v`.
    fn chart_rate(
        &self,
        delta: &OVector<f64, Self::Nv>,
        v: &OVector<f64, Self::Nv>,
    ) -> OVector<f64, Self::Nv>;

    /// Evaluates the plant at `(q, v)` against the desired task sample `reference`, into `ws`:
    /// the mass matrix, `C(q, v) v`, the task kinematics, the actuation map and the
    /// disturbance map.
    fn evaluate(
        &self,
        q: &OVector<f64, Self::Nq>,
        v: &OVector<f64, Self::Nv>,
        reference: &TaskReference<Self::Nv>,
        ws: &mut Self::Workspace,
    );

    /// The mass matrix `M(q)` (nv × nv, symmetric positive definite).
    fn mass_matrix<'w>(&self, ws: &'w Self::Workspace) -> &'w OMatrix<f64, Self::Nv, Self::Nv>;

    /// `C(q, v) v` (nv): the velocity-product generalised forces.
    fn nle<'w>(&self, ws: &'w Self::Workspace) -> &'w OVector<f64, Self::Nv>;

    /// The task kinematics: `p`, `e`, `ė`, `J`, `J̇ v`.
    fn task<'w>(&self, ws: &'w Self::Workspace) -> TaskKinematics<'w, Self::Nv>;

    /// The controller's model of `M(q)` (for model-based laws), where it differs from the
    /// plant's own (e.g. scaled link inertias). By default [`Plant::mass_matrix`].
    fn model_mass_matrix<'w>(
        &self,
        ws: &'w Self::Workspace,
    ) -> &'w OMatrix<f64, Self::Nv, Self::Nv> {
        self.mass_matrix(ws)
    }

    /// The controller's model of `C(q, v) v`. By default [`Plant::nle`].
    fn model_nle<'w>(&self, ws: &'w Self::Workspace) -> &'w OVector<f64, Self::Nv> {
        self.nle(ws)
    }

    /// `M⁻¹ rhs`, or `None` if `M` is not positive definite.
    fn solve_mass(
        &self,
        ws: &Self::Workspace,
        rhs: &OVector<f64, Self::Nv>,
    ) -> Option<OVector<f64, Self::Nv>>;

    /// `B(q) u`: the generalised force of the inputs `u`.
    fn actuate(&self, ws: &Self::Workspace, u: &OVector<f64, Self::Nu>) -> OVector<f64, Self::Nv>;

    /// `B(q)ᵀ y` for a generalised force `y`.
    fn actuate_transpose(
        &self,
        ws: &Self::Workspace,
        y: &OVector<f64, Self::Nv>,
    ) -> OVector<f64, Self::Nu>;

    /// The dense actuation matrix `B(q)` (nv × nu).
    fn actuation_matrix(&self, ws: &Self::Workspace) -> OMatrix<f64, Self::Nv, Self::Nu>;

    /// The generalised force `J_dᵀ F` of a world-frame force `F` on the disturbance frame
    /// (23).
    fn disturbance(&self, ws: &Self::Workspace, force: &Force) -> OVector<f64, Self::Nv>;

    /// `‖J_dᵀ‖₂`, the largest gain from a disturbance force to its generalised force: the
    /// bound (2) is `α = ‖J_dᵀ‖₂ F_bound`.
    fn disturbance_gain(&self, ws: &Self::Workspace) -> f64;

    /// A structured solver of the allocation (9) `u = B̂⁺ y` for `B̂(q) = B(q) + ΔB`, built
    /// once for the constant `ΔB` (nv × nu), with the rank test at `rank_tol`; `None` (the
    /// default): the loop factorises `B̂B̂ᵀ` densely.
    fn structured_allocator(
        &self,
        db: &OMatrix<f64, Self::Nv, Self::Nu>,
        rank_tol: f64,
    ) -> Option<Self::Allocator> {
        let _ = (db, rank_tol);
        None
    }

    /// `u = B̂⁺ y` with a [`Plant::structured_allocator`] at the state of `ws`.
    ///
    /// # Errors
    /// [`RankDeficient`] if `B̂B̂ᵀ` fails the allocator's rank test.
    fn allocate(
        &self,
        allocator: &Self::Allocator,
        ws: &Self::Workspace,
        y: &OVector<f64, Self::Nv>,
    ) -> Result<OVector<f64, Self::Nu>, RankDeficient>;

    /// The applied inputs of the commanded `u` (thruster post-processing, saturation).
    fn apply_actuators(&self, u: &OVector<f64, Self::Nu>) -> OVector<f64, Self::Nu>;

    /// The slope of [`Plant::apply_actuators`] at `u`, applied to a change `du` of the
    /// command (element-wise for the actuators of this crate).
    fn actuator_slope(
        &self,
        u: &OVector<f64, Self::Nu>,
        du: &OVector<f64, Self::Nu>,
    ) -> OVector<f64, Self::Nu>;

    /// The robot at configuration `q`, for drawing.
    fn drawing(&self, q: &OVector<f64, Self::Nq>) -> Drawing;

    /// What the plant's coordinates and inputs are called, their units and limits, and how
    /// runs number them (set-up only: it allocates).
    fn describe(&self) -> Description;

    // The forms below write into caller-owned buffers of the right size, so that a loop
    // over a plant sized at run time allocates nothing per evaluation. Each defaults to the
    // owned form moved in: allocation-free for fixed sizes, the same numbers for any.

    /// A workspace for [`Plant::evaluate`] that computes the controller's model
    /// ([`Plant::model_mass_matrix`], [`Plant::model_nle`]) only if `controller_model`
    /// (a law that never reads them need not pay for them). By default
    /// [`Plant::workspace`].
    fn workspace_for(&self, controller_model: bool) -> Self::Workspace {
        let _ = controller_model;
        self.workspace()
    }

    /// [`Plant::retract`] into `out` (nq).
    fn retract_into(
        &self,
        base: &OVector<f64, Self::Nq>,
        delta: &OVector<f64, Self::Nv>,
        out: &mut OVector<f64, Self::Nq>,
    ) {
        *out = self.retract(base, delta);
    }

    /// [`Plant::chart_rate`] into `out` (nv).
    fn chart_rate_into(
        &self,
        delta: &OVector<f64, Self::Nv>,
        v: &OVector<f64, Self::Nv>,
        out: &mut OVector<f64, Self::Nv>,
    ) {
        *out = self.chart_rate(delta, v);
    }

    /// [`Plant::solve_mass`] into `out` (nv); `false` if `M` is not positive definite.
    fn solve_mass_into(
        &self,
        ws: &Self::Workspace,
        rhs: &OVector<f64, Self::Nv>,
        out: &mut OVector<f64, Self::Nv>,
    ) -> bool {
        match self.solve_mass(ws, rhs) {
            Some(x) => {
                *out = x;
                true
            }
            None => false,
        }
    }

    /// [`Plant::actuate`] into `out` (nv).
    fn actuate_into(
        &self,
        ws: &Self::Workspace,
        u: &OVector<f64, Self::Nu>,
        out: &mut OVector<f64, Self::Nv>,
    ) {
        *out = self.actuate(ws, u);
    }

    /// [`Plant::disturbance`] into `out` (nv).
    fn disturbance_into(
        &self,
        ws: &Self::Workspace,
        force: &Force,
        out: &mut OVector<f64, Self::Nv>,
    ) {
        *out = self.disturbance(ws, force);
    }

    /// [`Plant::allocate`] into `out` (nu).
    ///
    /// # Errors
    /// As [`Plant::allocate`].
    fn allocate_into(
        &self,
        allocator: &Self::Allocator,
        ws: &Self::Workspace,
        y: &OVector<f64, Self::Nv>,
        out: &mut OVector<f64, Self::Nu>,
    ) -> Result<(), RankDeficient> {
        *out = self.allocate(allocator, ws, y)?;
        Ok(())
    }

    /// [`Plant::apply_actuators`] into `out` (nu).
    fn apply_actuators_into(&self, u: &OVector<f64, Self::Nu>, out: &mut OVector<f64, Self::Nu>) {
        *out = self.apply_actuators(u);
    }

    /// [`Plant::actuator_slope`] into `out` (nu).
    fn actuator_slope_into(
        &self,
        u: &OVector<f64, Self::Nu>,
        du: &OVector<f64, Self::Nu>,
        out: &mut OVector<f64, Self::Nu>,
    ) {
        *out = self.actuator_slope(u, du);
    }
}

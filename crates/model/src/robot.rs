//! Any URDF robot as a [`Plant`]: the multibody model ([`crate::multibody`]) with thrusters
//! on its root body, motors on its joints, and an extended task declared as a list of
//! coordinates.
//!
//! # Coordinates
//!
//! `q` and `v` are the multibody model's (Pinocchio's layout): a free-flyer's base pose
//! `(x, y, z, qx, qy, qz, qw)` with its velocity in the base frame, a planar base `(x, y, θ)`
//! with world-frame rates, then the joints. A free-flyer's configuration space is not
//! Euclidean: the loop integrates in the chart `q = q_b ⊕ δ` ([`Plant::retract`],
//! [`Plant::chart_rate`]).
//!
//! # The task
//!
//! The task vector is the concatenation of [`TaskCoordinate`]s, `nv` entries in all (the
//! extended task space is square). For each, the error `e`, its exact rate `ė = J v + ė_t`,
//! the rows of the task Jacobian `J = ∂ė/∂v`, and the split of `ë = J v̇ + b − a_d` into the
//! velocity-product bias `b` and the reference acceleration `a_d` (what the TSM bound (14)
//! takes for `p̈_d`):
//!
//! - **position** of a frame's origin `p(q)` (3; planar robots 2: `x, y`): `e = p − p_d`,
//!   `ė = J_p v − ṗ_d`, `b = J̇_p v`, `a_d = p̈_d`;
//! - **orientation** of a frame `R(q)` (3): `e = log(R_dᵀ R)`, with `A = J_r⁻¹(e)` and the
//!   frame's world angular velocity `ω = J_ω v`: `ė = A Rᵀ(ω − ω_d)`, `J = A Rᵀ J_ω`,
//!   `b = A Rᵀ J̇_ω v`, `a_d = A Rᵀ(ω̇_d − ω × ω_d) − Ȧ Rᵀ(ω − ω_d)` (crate::so3); the
//!   reference carries `R_d = exp([p_d]×)` as a rotation vector, `ω_d` and `ω̇_d` (world) in
//!   its `p`, `ṗ`, `p̈` slots. Planar robots (1): the angle about `z`, `e = wrap(φ − φ_d)`
//!   to `(−π, π]`, `ė = ω_z − φ̇_d`;
//! - **base pose** (6; planar 3): the root frame's position and orientation, as above;
//! - **joint** angle (1): `e = q_j − q_d`.
//!
//! # Actuators
//!
//! `u = (thrust of each thruster [N], torque or force of each motor [N·m or N])`. A thruster
//! at `r` in the root body's frame pushing along the unit direction `d` applies the world
//! force `f = R d u` at `p + R r` (`R`, `p`: the root frame's rotation and origin): the
//! generalised force of the wrench `(f, (p + R r) × f)`. Under
//! [`ThrusterMode::ClipAndDouble`] (the paper's Section 4) every thruster needs a partner
//! with the opposite wrench on the body, so that the pseudo-inverse's `(+f/2, −f/2)` pairs
//! become one push of `f`; a thruster's optional limit saturates its applied force.

use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Vector3};
use spacemanip_linalg::{cholesky, cholesky_solve, gram_lower, ldl, ldl_solve};

#[cfg(test)]
use crate::multibody::spatial::Force as Wrench;
use crate::multibody::spatial::Vec3;
use crate::multibody::{self, Data, Model as Multibody, RootJoint};
use crate::plant::{Drawing, Force, Plant, RankDeficient, TaskKinematics, TaskReference};
use crate::{ThrusterMode, so3};

/// A thruster on the root body.
#[derive(Debug, Clone, PartialEq)]
pub struct Thruster {
    /// Its name (columns and figures).
    pub name: String,
    /// Where it acts, in the root body's frame `[m]`.
    pub position: [f64; 3],
    /// The unit direction it pushes along, root body frame.
    pub direction: [f64; 3],
    /// The largest applied force `[N]` (`None`: unlimited).
    pub max_force: Option<f64>,
}

/// A motor on a one-degree-of-freedom joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    /// The joint's URDF name.
    pub joint: String,
    /// The largest applied torque `[N·m]` (force `[N]` for a prismatic joint), `None`:
    /// unlimited.
    pub max_effort: Option<f64>,
}

/// One block of the extended task.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskCoordinate {
    /// A frame origin's position (3; planar 2).
    Position {
        /// Link or joint name.
        frame: String,
    },
    /// A frame's orientation (3; planar 1).
    Orientation {
        /// Link or joint name.
        frame: String,
    },
    /// The root frame's pose (6; planar 3): position then orientation.
    BasePose,
    /// One joint's coordinate (1).
    Joint {
        /// The joint's URDF name.
        joint: String,
    },
}

impl TaskCoordinate {
    /// Its number of task entries on a robot whose root is `root`.
    pub fn dim(&self, root: RootJoint) -> usize {
        let planar = root == RootJoint::Planar;
        match self {
            Self::Position { .. } => {
                if planar {
                    2
                } else {
                    3
                }
            }
            Self::Orientation { .. } => {
                if planar {
                    1
                } else {
                    3
                }
            }
            Self::BasePose => {
                if planar {
                    3
                } else {
                    6
                }
            }
            Self::Joint { .. } => 1,
        }
    }

    /// `position(ee)`, `orientation(ee)`, `base-pose`, `joint(j4)`.
    pub fn label(&self) -> String {
        match self {
            Self::Position { frame } => format!("position({frame})"),
            Self::Orientation { frame } => format!("orientation({frame})"),
            Self::BasePose => "base-pose".into(),
            Self::Joint { joint } => format!("joint({joint})"),
        }
    }

    /// One label per task entry on a robot whose root is `root`: [`TaskCoordinate::label`]
    /// and the entry's axis, `position(ee).x`, `orientation(ee).rz` (a 3-D orientation's
    /// rotation-vector components), `base-pose.θ` (planar), `joint(j4)`.
    pub fn entry_labels(&self, root: RootJoint) -> Vec<String> {
        let planar = root == RootJoint::Planar;
        let axes: &[&str] = match (self, planar) {
            (Self::Position { .. }, true) => &["x", "y"],
            (Self::Position { .. }, false) => &["x", "y", "z"],
            (Self::Orientation { .. }, true) => &["θ"],
            (Self::Orientation { .. }, false) => &["rx", "ry", "rz"],
            (Self::BasePose, true) => &["x", "y", "θ"],
            (Self::BasePose, false) => &["x", "y", "z", "rx", "ry", "rz"],
            (Self::Joint { .. }, _) => return vec![self.label()],
        };
        let label = self.label();
        axes.iter().map(|a| format!("{label}.{a}")).collect()
    }

    /// Whether its entries (all or some) are a 3-D orientation error (for trajectories:
    /// those move about a fixed axis).
    pub fn rotation_block(&self, root: RootJoint) -> Option<usize> {
        match (self, root) {
            (Self::Orientation { .. }, r) if r != RootJoint::Planar => Some(0),
            (Self::BasePose, r) if r != RootJoint::Planar => Some(3),
            _ => None,
        }
    }
}

/// What a robot is made of (see the module documentation).
#[derive(Debug, Clone)]
pub struct RobotSpec {
    /// The multibody model (its root joint included).
    pub model: Multibody,
    /// Thrusters on the root body.
    pub thrusters: Vec<Thruster>,
    /// How commanded thrusts become applied ones.
    pub thruster_mode: ThrusterMode,
    /// Joint motors, in input order (`None`: one on every moving joint, unlimited).
    pub motors: Option<Vec<Motor>>,
    /// The extended task, `nv` entries in all.
    pub task: Vec<TaskCoordinate>,
    /// The frame the disturbance force acts on (a link or joint name).
    pub disturbance_frame: String,
    /// The controller's model of the robot, if it differs (e.g. scaled link inertias), for
    /// model-based laws: [`Robot::model_mass_matrix`].
    pub controller_model: Option<Multibody>,
}

/// Why a [`RobotSpec`] does not make a robot: each names the element and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// A frame name the URDF does not have.
    #[error("unknown frame `{name}` ({known})")]
    UnknownFrame {
        /// The name.
        name: String,
        /// The frames of the URDF's links and joints, or the nearest ones
        /// ([`crate::names::not_a_frame`]).
        known: String,
    },
    /// A joint name the URDF does not have, or one that cannot carry a motor or a task.
    #[error("joint `{name}`: {message}")]
    BadJoint {
        /// The name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// The task's entries do not add up to nv.
    #[error(
        "the task has {got} coordinates ({list}), the robot nv = {nv}: the extended task \
         space is square, so the task needs {nv}"
    )]
    TaskSize {
        /// Entries declared.
        got: usize,
        /// Generalised velocities.
        nv: usize,
        /// The coordinates with their sizes.
        list: String,
    },
    /// A thruster's setting is invalid.
    #[error("thruster {index} (`{name}`): {message}")]
    BadThruster {
        /// 0-based index.
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong, with the value.
        message: String,
    },
    /// A motor's setting is invalid.
    #[error("motor on joint `{joint}`: {message}")]
    BadMotor {
        /// The joint.
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// A fixed-base robot has no thrusters to carry; the rest is fine.
    #[error("{0}")]
    Other(String),
}

/// A task block resolved against the model: where its rows go and what it reads.
#[derive(Debug, Clone, PartialEq)]
struct Block {
    offset: usize,
    kind: BlockKind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum BlockKind {
    /// `dim` position rows of a frame (2 or 3).
    Position { frame: usize, dim: usize },
    /// 3-D orientation of a frame.
    Orientation { frame: usize },
    /// The angle about `z` of a frame (planar).
    Angle { frame: usize },
    /// A joint coordinate.
    Joint { idx_q: usize, idx_v: usize },
}

/// An URDF robot under control (see the module documentation).
#[derive(Debug, Clone)]
pub struct Robot {
    model: Multibody,
    controller_model: Option<Multibody>,
    thrusters: Vec<Thruster>,
    thruster_mode: ThrusterMode,
    motors: Vec<Motor>,
    /// `idx_v` of each motor's joint.
    motor_dofs: Vec<usize>,
    task: Vec<TaskCoordinate>,
    blocks: Vec<Block>,
    disturbance_frame: usize,
    /// Frames the task reads (drawn as end-effectors).
    task_frames: Vec<usize>,
    /// The distinct frames an evaluation needs (the task's, the root's, the disturbance's),
    /// each evaluated once into the workspace's [`FrameEval`]s.
    frames_used: Vec<usize>,
    /// The root frame's slot in `frames_used` (a planar root's attitude is read there).
    root_slot: usize,
    base_half_extents: [f64; 3],
}

/// The buffers of [`Robot`]'s evaluation.
#[derive(Debug, Clone)]
pub struct RobotWorkspace {
    data: Data,
    controller_data: Option<Data>,
    m: DMatrix<f64>,
    /// Cholesky factor of `m` (lower triangle), `None` if `m` is not positive definite.
    chol: DMatrix<f64>,
    chol_ok: bool,
    nle: DVector<f64>,
    model_m: DMatrix<f64>,
    model_nle: DVector<f64>,
    p: DVector<f64>,
    e: DVector<f64>,
    e_dot: DVector<f64>,
    e_t: DVector<f64>,
    e_dot_t: DVector<f64>,
    jacobian: DMatrix<f64>,
    bias: DVector<f64>,
    pdd: DVector<f64>,
    b: DMatrix<f64>,
    /// The disturbance frame's linear Jacobian rows (force_dim × nv).
    jd: DMatrix<f64>,
    d_gain: f64,
    /// One per [`Robot`]'s `frames_used`.
    frames: Vec<FrameEval>,
    /// The buffers of a state-dependent allocation (planar root), [`Plant::allocate_into`].
    allocation: std::cell::RefCell<AllocationScratch>,
}

/// The buffers of a planar root's allocation at one state: `R⁻¹ y₂` (nv − 2) and
/// `x = (B̂B̂ᵀ)⁻¹ y` (nv).
#[derive(Debug, Clone)]
struct AllocationScratch {
    w: Vec<f64>,
    x: Vec<f64>,
}

/// The structured allocation (9) `u = B̂⁺ y` of a [`Robot`] for a constant `ΔB`
/// ([`Plant::structured_allocator`]).
///
/// Thrusters fixed on the root body and motors on the joints make `B` constant in the
/// loop's velocity coordinates for a free-flying root (its velocity is in the root frame:
/// a thruster's column is its root-frame wrench `(d, r × d)`, a motor's a unit column) and
/// for a fixed root: `B̂⁺ = B̂ᵀ(B̂B̂ᵀ)⁻¹` is formed once. A planar root's velocity is in world
/// axes: `B(θ) = T(θ) B₀` rotates the thrusters' force rows 0, 1, and the Gram matrix is
/// solved by the block elimination of the paper's robot ([`crate::PlanarAllocator`]): its
/// lower-right block `R` (rows 2 … nv − 1) is constant, and what depends on `θ` is a 2 × 2
/// Schur complement of rotated constant blocks.
#[derive(Debug, Clone)]
pub struct RobotAllocator {
    db: DMatrix<f64>,
    rank_tol: f64,
    /// What is formed once; `Err` holds the smallest-to-largest pivot ratio that failed the
    /// rank test at every state.
    structure: Result<AllocationStructure, f64>,
}

/// The parts of [`RobotAllocator`] formed once.
#[derive(Debug, Clone)]
enum AllocationStructure {
    /// `B̂⁺` (nu × nv) of a constant `B̂`.
    Constant(DMatrix<f64>),
    /// A planar root's block elimination.
    Planar(PlanarGram),
}

/// The constant blocks of a planar root's Gram matrix `G(θ) = B̂B̂ᵀ`, `B̂ = T(θ) B₀ + ΔB`,
/// split after its two force rows (`k = nv − 2`; the derivation is
/// [`crate::PlanarAllocator`]'s, at run-time size). Matrices by columns.
#[derive(Debug, Clone)]
struct PlanarGram {
    /// `R⁻¹` (k × k).
    r_inv: Vec<f64>,
    /// `Pᵀ`, `Fᵀ` (k × 2): `G₁₂(θ) = Rot P + F`.
    p_t: Vec<f64>,
    f_t: Vec<f64>,
    /// `R⁻¹ Pᵀ`, `R⁻¹ Fᵀ` (k × 2).
    r_inv_p_t: Vec<f64>,
    r_inv_f_t: Vec<f64>,
    schur: crate::allocation::RotatedSchur,
    /// The smallest and largest pivot of `R = L D Lᵀ`.
    r_pivots: (f64, f64),
}

impl PlanarGram {
    /// The blocks of `B₀ = B(θ = 0)` (nv × nu) and `ΔB`; `Err(0)` if `R` is not positive
    /// definite (then `B̂` is rank deficient at every attitude; the rank test on `R`'s pivots
    /// is made with `S`'s, at each state).
    fn new(b0: &DMatrix<f64>, db: &DMatrix<f64>) -> Result<Self, f64> {
        let nv = b0.nrows();
        let k = nv - 2;
        let s0 = b0 * b0.transpose();
        let kk = b0 * db.transpose();
        let s1 = db * db.transpose();
        let g0 = &s0 + &kk + kk.transpose() + &s1;
        let r = g0.view((2, 2), (k, k)).clone_owned();
        let Some(ch) = r.cholesky() else {
            return Err(0.0);
        };
        let d = ch.l().diagonal().map(|l| l * l);
        let r_inv = ch.inverse();
        let p = (&s0 + &kk).view((0, 2), (2, k)).clone_owned();
        let f = (kk.transpose() + &s1).view((0, 2), (2, k)).clone_owned();
        let (r_inv_p_t, r_inv_f_t) = (&r_inv * p.transpose(), &r_inv * f.transpose());
        let top_left = |m: &DMatrix<f64>| nalgebra::Matrix2::from_fn(|i, j| m[(i, j)]);
        let schur = crate::allocation::RotatedSchur::new(
            &(top_left(&s0) - top_left(&(&p * &r_inv_p_t))),
            &(top_left(&kk) - top_left(&(&p * &r_inv_f_t))),
            &(top_left(&s1) - top_left(&(&f * &r_inv_f_t))),
        );
        Ok(Self {
            r_inv: r_inv.as_slice().to_vec(),
            p_t: p.transpose().as_slice().to_vec(),
            f_t: f.transpose().as_slice().to_vec(),
            r_inv_p_t: r_inv_p_t.as_slice().to_vec(),
            r_inv_f_t: r_inv_f_t.as_slice().to_vec(),
            schur,
            r_pivots: (d.min(), d.max()),
        })
    }

    /// `x = G(θ)⁻¹ y` at `(sin θ, cos θ)` by block elimination, `w` (≥ k) a buffer.
    fn solve(
        &self,
        sin_cos: (f64, f64),
        y: &[f64],
        rank_tol: f64,
        w: &mut [f64],
        x: &mut [f64],
    ) -> Result<(), RankDeficient> {
        spacemanip_linalg::at_fixed_size!(
            y.len() - 2,
            planar_gram_solve(self, sin_cos, y, rank_tol, w, x)
        )
    }
}

/// [`PlanarGram::solve`] with `k = nv − 2` given (a literal for the sizes compiled for).
#[inline(always)]
fn planar_gram_solve(
    k: usize,
    gram: &PlanarGram,
    sin_cos: (f64, f64),
    y: &[f64],
    rank_tol: f64,
    w: &mut [f64],
    x: &mut [f64],
) -> Result<(), RankDeficient> {
    let (sn, cs) = sin_cos;
    let (y, x) = (&y[..k + 2], &mut x[..k + 2]);
    let (y1, y2) = y.split_at(2);
    let w = &mut w[..k];
    // w = R⁻¹ y₂, a sum of scaled columns.
    w.fill(0.0);
    for (column, &yj) in gram.r_inv.chunks_exact(k).zip(y2) {
        for (wi, &r) in w.iter_mut().zip(column) {
            *wi += r * yj;
        }
    }
    // r₁ = y₁ − G₁₂ w, G₁₂ w = Rot (P w) + F w.
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    let (p_t0, p_t1) = gram.p_t.split_at(k);
    let (f_t0, f_t1) = gram.f_t.split_at(k);
    let pw = [dot(p_t0, w), dot(p_t1, w)];
    let fw = [dot(f_t0, w), dot(f_t1, w)];
    let r1 = [
        y1[0] - (cs * pw[0] - sn * pw[1] + fw[0]),
        y1[1] - (sn * pw[0] + cs * pw[1] + fw[1]),
    ];
    let x1 = gram.schur.solve(sin_cos, r1, gram.r_pivots, rank_tol)?;
    // x₂ = w − (R⁻¹Pᵀ)(Rotᵀ x₁) − (R⁻¹Fᵀ) x₁.
    let rx1 = [cs * x1[0] + sn * x1[1], cs * x1[1] - sn * x1[0]];
    let (a0, a1) = gram.r_inv_p_t.split_at(k);
    let (b0, b1) = gram.r_inv_f_t.split_at(k);
    x[..2].copy_from_slice(&x1);
    for (i, xi) in x[2..].iter_mut().enumerate() {
        *xi = w[i] - (a0[i] * rx1[0] + a1[i] * rx1[1]) - (b0[i] * x1[0] + b1[i] * x1[1]);
    }
    Ok(())
}

/// A frame at one evaluation: its world placement, Jacobian (6 × nv, linear rows first,
/// world-aligned) and `J̇ v`.
#[derive(Debug, Clone)]
struct FrameEval {
    placement: crate::multibody::spatial::Placement,
    jacobian: DMatrix<f64>,
    jdot_v: crate::multibody::spatial::Motion,
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

impl Robot {
    /// Resolves `spec` against its model: frames and joints by name, the task's size,
    /// the thrusters' directions and (for clip-and-double) their pairs.
    ///
    /// # Errors
    /// [`RobotError`] naming the element and the value.
    pub fn new(spec: RobotSpec) -> Result<Self, RobotError> {
        let model = spec.model;
        let root = model.root();
        let frame = |name: &str| {
            model.frame_id(name).map_err(|_| RobotError::UnknownFrame {
                name: name.to_string(),
                known: crate::names::not_a_frame(&model, name),
            })
        };
        let joint = |name: &str| -> Result<&multibody::JointInfo, RobotError> {
            let j = model.joint(name).ok_or_else(|| RobotError::BadJoint {
                name: name.to_string(),
                message: crate::names::not_a_moving_joint(&model, name),
            })?;
            Ok(j)
        };
        // The task.
        let mut blocks = Vec::new();
        let mut task_frames = Vec::new();
        let mut offset = 0;
        for c in &spec.task {
            let planar = root == RootJoint::Planar;
            let mut push = |kind: BlockKind, dim: usize| {
                blocks.push(Block { offset, kind });
                offset += dim;
            };
            match c {
                TaskCoordinate::Position { frame: f } => {
                    let id = frame(f)?;
                    task_frames.push(id);
                    let dim = c.dim(root);
                    push(BlockKind::Position { frame: id, dim }, dim);
                }
                TaskCoordinate::Orientation { frame: f } => {
                    let id = frame(f)?;
                    task_frames.push(id);
                    if planar {
                        push(BlockKind::Angle { frame: id }, 1);
                    } else {
                        push(BlockKind::Orientation { frame: id }, 3);
                    }
                }
                TaskCoordinate::BasePose => {
                    if root == RootJoint::Fixed {
                        return Err(RobotError::Other(
                            "task `base-pose` on a fixed-base robot: its base does not move".into(),
                        ));
                    }
                    let id = model.root_frame();
                    let dim = if planar { 2 } else { 3 };
                    push(BlockKind::Position { frame: id, dim }, dim);
                    if planar {
                        push(BlockKind::Angle { frame: id }, 1);
                    } else {
                        push(BlockKind::Orientation { frame: id }, 3);
                    }
                }
                TaskCoordinate::Joint { joint: name } => {
                    let j = joint(name)?;
                    push(
                        BlockKind::Joint {
                            idx_q: j.idx_q,
                            idx_v: j.idx_v,
                        },
                        1,
                    );
                }
            }
        }
        let nv = model.nv();
        if offset != nv {
            return Err(RobotError::TaskSize {
                got: offset,
                nv,
                list: spec
                    .task
                    .iter()
                    .map(|c| format!("{} {}", c.label(), c.dim(root)))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        // Thrusters.
        if root == RootJoint::Fixed && !spec.thrusters.is_empty() {
            return Err(RobotError::BadThruster {
                index: 0,
                name: spec.thrusters[0].name.clone(),
                message: "a fixed-base robot's root does not move: thrusters on it do nothing"
                    .into(),
            });
        }
        for (index, t) in spec.thrusters.iter().enumerate() {
            let bad = |message: String| RobotError::BadThruster {
                index,
                name: t.name.clone(),
                message,
            };
            let d = v3(t.direction);
            if !(t.position.iter().chain(&t.direction).all(|x| x.is_finite())) {
                return Err(bad(format!(
                    "position {:?} and direction {:?} must be finite",
                    t.position, t.direction
                )));
            }
            if (d.norm() - 1.0).abs() > 1e-9 {
                return Err(bad(format!(
                    "direction {:?} has length {}; expected a unit vector",
                    t.direction,
                    d.norm()
                )));
            }
            if root == RootJoint::Planar && (d.z.abs() > 1e-12 || t.position[2] != 0.0) {
                return Err(bad(format!(
                    "position {:?}, direction {:?}: a planar robot's thrusters act in its \
                     x–y plane (z = 0)",
                    t.position, t.direction
                )));
            }
            if let Some(m) = t.max_force
                && !(m.is_finite() && m > 0.0)
            {
                return Err(bad(format!("max_force = {m}; expected a force > 0 [N]")));
            }
        }
        if spec.thruster_mode == ThrusterMode::ClipAndDouble {
            let wrench = |t: &Thruster| {
                let (r, d) = (v3(t.position), v3(t.direction));
                (d, r.cross(&d))
            };
            for (index, t) in spec.thrusters.iter().enumerate() {
                let (f, n) = wrench(t);
                let paired = spec.thrusters.iter().enumerate().any(|(j, o)| {
                    let (fo, no) = wrench(o);
                    j != index
                        && (f + fo).norm() < 1e-9
                        && (n + no).norm() < 1e-9 * (1.0 + n.norm())
                });
                if !paired {
                    return Err(RobotError::BadThruster {
                        index,
                        name: t.name.clone(),
                        message: format!(
                            "has no partner with the opposite wrench on the body (force {:?}, \
                             moment {:?}): thrusters = \"clip-and-double\" turns each \
                             commanded (+f/2, −f/2) pair into one push, so every thruster \
                             needs one; pair it or use \"bidirectional\"",
                            [f.x, f.y, f.z],
                            [n.x, n.y, n.z]
                        ),
                    });
                }
            }
        }
        // Motors.
        let motors = match spec.motors {
            Some(m) => m,
            None => model
                .joints()
                .iter()
                .map(|j| Motor {
                    joint: j.name.clone(),
                    max_effort: None,
                })
                .collect(),
        };
        let mut motor_dofs = Vec::new();
        for m in &motors {
            let j = joint(&m.joint)?;
            if motor_dofs.contains(&j.idx_v) {
                return Err(RobotError::BadMotor {
                    joint: m.joint.clone(),
                    message: "listed twice".into(),
                });
            }
            if let Some(e) = m.max_effort
                && !(e.is_finite() && e > 0.0)
            {
                return Err(RobotError::BadMotor {
                    joint: m.joint.clone(),
                    message: format!("max_effort = {e}; expected > 0"),
                });
            }
            motor_dofs.push(j.idx_v);
        }
        let disturbance_frame = frame(&spec.disturbance_frame)?;
        if let Some(cm) = &spec.controller_model
            && (cm.nq(), cm.nv(), cm.root()) != (model.nq(), model.nv(), root)
        {
            return Err(RobotError::Other(
                "the controller's model has other dimensions than the robot".into(),
            ));
        }
        let mut frames_used: Vec<usize> = Vec::new();
        for f in task_frames
            .iter()
            .copied()
            .chain([model.root_frame(), disturbance_frame])
        {
            if !frames_used.contains(&f) {
                frames_used.push(f);
            }
        }
        let root_slot = frames_used
            .iter()
            .position(|&f| f == model.root_frame())
            .expect("the root frame is one of the frames used");
        // The base box: the thrusters' extent, at least 5 cm on each side.
        let mut half = [0.05f64; 3];
        for t in &spec.thrusters {
            for k in 0..3 {
                half[k] = half[k].max(t.position[k].abs());
            }
        }
        if root == RootJoint::Planar {
            half[2] = 0.5 * half[0].min(half[1]);
        }
        Ok(Self {
            model,
            controller_model: spec.controller_model,
            thrusters: spec.thrusters,
            thruster_mode: spec.thruster_mode,
            motors,
            motor_dofs,
            task: spec.task,
            blocks,
            disturbance_frame,
            task_frames,
            frames_used,
            root_slot,
            base_half_extents: half,
        })
    }

    /// The same robot with its root body drawn as a box of these half extents `[m]` (a
    /// `[robot.bus]`'s `size`), instead of one sized from the thrusters.
    pub fn with_base_half_extents(mut self, half: [f64; 3]) -> Self {
        self.base_half_extents = half;
        self
    }

    /// The same robot with the controller's model `model` (e.g. link inertias scaled by
    /// their errors) for model-based laws ([`Plant::model_mass_matrix`]).
    ///
    /// # Errors
    /// [`RobotError::Other`] if its dimensions differ from the robot's.
    pub fn with_controller_model(mut self, model: Multibody) -> Result<Self, RobotError> {
        if (model.nq(), model.nv(), model.root())
            != (self.model.nq(), self.model.nv(), self.model.root())
        {
            return Err(RobotError::Other(
                "the controller's model has other dimensions than the robot".into(),
            ));
        }
        self.controller_model = Some(model);
        Ok(self)
    }

    /// The joint limits of the URDF: `(name, idx_q, lower, upper)` of every joint with
    /// finite bounds.
    pub fn joint_limits(&self) -> Vec<(String, usize, f64, f64)> {
        self.model
            .joints()
            .iter()
            .filter(|j| j.limits.lower.is_finite() && j.limits.upper.is_finite())
            .map(|j| (j.name.clone(), j.idx_q, j.limits.lower, j.limits.upper))
            .collect()
    }

    /// The multibody model.
    pub fn model(&self) -> &Multibody {
        &self.model
    }

    /// The thrusters.
    pub fn thrusters(&self) -> &[Thruster] {
        &self.thrusters
    }

    /// The motors, in input order after the thrusters.
    pub fn motors(&self) -> &[Motor] {
        &self.motors
    }

    /// The frame the end-effector disturbance acts at (an index into the model's frames).
    pub fn disturbance_frame(&self) -> usize {
        self.disturbance_frame
    }

    /// One label per velocity coordinate: the root's (`base vx`, `base wz`: a free-flyer's
    /// in the base frame, a planar root's `base vx`, `base vy`, `base ω`), then each moving
    /// joint's `joint(name)`.
    pub fn velocity_labels(&self) -> Vec<String> {
        let model = &self.model;
        let root: &[&str] = match model.root() {
            RootJoint::FreeFlyer => &["vx", "vy", "vz", "wx", "wy", "wz"],
            RootJoint::Planar => &["vx", "vy", "ω"],
            RootJoint::Fixed => &[],
        };
        let mut labels: Vec<String> = root.iter().map(|c| format!("base {c}")).collect();
        labels.resize(model.nv(), String::new());
        for j in model.joints() {
            if let Some(l) = labels.get_mut(j.idx_v) {
                *l = format!("joint({})", j.name);
            }
        }
        labels
    }

    /// The task coordinates.
    pub fn task_coordinates(&self) -> &[TaskCoordinate] {
        &self.task
    }

    /// The thruster mode.
    pub fn thruster_mode(&self) -> ThrusterMode {
        self.thruster_mode
    }

    /// The names of the inputs `u`: the thrusters', then the motors' joints.
    pub fn input_names(&self) -> Vec<String> {
        self.thrusters
            .iter()
            .map(|t| t.name.clone())
            .chain(self.motors.iter().map(|m| m.joint.clone()))
            .collect()
    }

    /// The task vector `p(q)` (orientation blocks: the rotation vector of the frame's
    /// orientation, planar angles unwrapped by `atan2`) and the frames' rotations, for
    /// building trajectories about the initial configuration.
    pub fn task_value(&self, q: &[f64]) -> DVector<f64> {
        let mut data = Data::new(&self.model);
        multibody::forward_kinematics(&self.model, &mut data, q);
        let mut p = DVector::zeros(self.model.nv());
        for b in &self.blocks {
            match b.kind {
                BlockKind::Position { frame, dim } => {
                    let t = multibody::frame_placement(&self.model, &data, frame).translation;
                    for k in 0..dim {
                        p[b.offset + k] = t[k];
                    }
                }
                BlockKind::Orientation { frame } => {
                    let r = multibody::frame_placement(&self.model, &data, frame).rotation;
                    let phi = so3::log_matrix(&r);
                    for k in 0..3 {
                        p[b.offset + k] = phi[k];
                    }
                }
                BlockKind::Angle { frame } => {
                    let r = multibody::frame_placement(&self.model, &data, frame).rotation;
                    p[b.offset] = r[(1, 0)].atan2(r[(0, 0)]);
                }
                BlockKind::Joint { idx_q, .. } => p[b.offset] = q[idx_q],
            }
        }
        p
    }

    /// The rows of the task belonging to each coordinate: `(offset, dim)`.
    pub fn task_layout(&self) -> Vec<(usize, usize)> {
        let root = self.model.root();
        let mut offset = 0;
        self.task
            .iter()
            .map(|c| {
                let d = c.dim(root);
                offset += d;
                (offset - d, d)
            })
            .collect()
    }

    /// Applied thrust of one thruster commanded `v`.
    fn apply_thruster(&self, k: usize, v: f64) -> f64 {
        let a = self.thruster_mode.apply(v);
        match self.thrusters[k].max_force {
            Some(m) => a.clamp(-m, m),
            None => a,
        }
    }

    fn evaluate_task(
        &self,
        ws: &mut RobotWorkspace,
        q: &[f64],
        v: &DVector<f64>,
        r: &TaskReference<Dyn>,
    ) {
        // Columns of the frames' Jacobians (6 rows) and of the task's (`rows` rows), with
        // the velocity's entries: the matrices are column-major.
        let rows = ws.jacobian.nrows();
        let v = v.as_slice();
        for b in &self.blocks {
            let o = b.offset;
            match b.kind {
                BlockKind::Position { frame, dim } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let mut jv = [0.0; 3];
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        dst[o..o + dim].copy_from_slice(&src[..dim]);
                        for (j, &s) in jv.iter_mut().zip(&src[..dim]) {
                            *j += s * vc;
                        }
                    }
                    for k in 0..dim {
                        ws.p[o + k] = pl.translation[k];
                        ws.e[o + k] = pl.translation[k] - r.p[o + k];
                        ws.e_dot[o + k] = jv[k] - r.p_dot[o + k];
                        ws.bias[o + k] = jdv.linear[k];
                        ws.pdd[o + k] = r.p_ddot[o + k];
                        ws.e_t[o + k] = -r.p_dot[o + k];
                        ws.e_dot_t[o + k] = -r.p_ddot[o + k];
                    }
                }
                BlockKind::Angle { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let phi = pl.rotation[(1, 0)].atan2(pl.rotation[(0, 0)]);
                    let e = wrap_angle(phi - r.p[o]);
                    ws.p[o] = phi;
                    ws.e[o] = e;
                    let mut w = 0.0;
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        dst[o] = src[5];
                        w += src[5] * vc;
                    }
                    ws.e_dot[o] = w - r.p_dot[o];
                    ws.bias[o] = jdv.angular[2];
                    ws.pdd[o] = r.p_ddot[o];
                    ws.e_t[o] = -r.p_dot[o];
                    ws.e_dot_t[o] = -r.p_ddot[o];
                }
                BlockKind::Orientation { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let rot = pl.rotation;
                    let phi_d = Vector3::new(r.p[o], r.p[o + 1], r.p[o + 2]);
                    let w_d = Vector3::new(r.p_dot[o], r.p_dot[o + 1], r.p_dot[o + 2]);
                    let wd_d = Vector3::new(r.p_ddot[o], r.p_ddot[o + 1], r.p_ddot[o + 2]);
                    let r_d = so3::exp(&phi_d);
                    let e = so3::log_matrix(&(r_d.matrix().transpose() * rot));
                    let a = so3::right_jacobian_inv(&e);
                    let rt = rot.transpose();
                    let art = a * rt;
                    let mut w = Vector3::zeros();
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        let col = art * Vector3::new(src[3], src[4], src[5]);
                        for k in 0..3 {
                            dst[o + k] = col[k];
                            w[k] += src[3 + k] * vc;
                        }
                    }
                    let rel = w - w_d;
                    let e_dot = art * rel;
                    let a_dot = so3::right_jacobian_inv_rate(&e, &e_dot);
                    let bias = art * jdv.angular;
                    let pdd = art * (wd_d - w.cross(&w_d)) - a_dot * (rt * rel);
                    // At fixed q and v: ∂e/∂t = −A Rᵀ ω_d, ∂ė/∂t = (∂A/∂e · ∂e/∂t) Rᵀ(ω − ω_d)
                    // − A Rᵀ ω̇_d.
                    let e_t = -(art * w_d);
                    let e_dot_t = so3::right_jacobian_inv_rate(&e, &e_t) * (rt * rel) - art * wd_d;
                    let p_now = so3::log_matrix(&rot);
                    for k in 0..3 {
                        ws.p[o + k] = p_now[k];
                        ws.e[o + k] = e[k];
                        ws.e_dot[o + k] = e_dot[k];
                        ws.bias[o + k] = bias[k];
                        ws.pdd[o + k] = pdd[k];
                        ws.e_t[o + k] = e_t[k];
                        ws.e_dot_t[o + k] = e_dot_t[k];
                    }
                }
                BlockKind::Joint { idx_q, idx_v } => {
                    ws.p[o] = q[idx_q];
                    ws.e[o] = q[idx_q] - r.p[o];
                    for (c, dst) in ws
                        .jacobian
                        .as_mut_slice()
                        .chunks_exact_mut(rows)
                        .enumerate()
                    {
                        dst[o] = if c == idx_v { 1.0 } else { 0.0 };
                    }
                    ws.e_dot[o] = v[idx_v] - r.p_dot[o];
                    ws.bias[o] = 0.0;
                    ws.pdd[o] = r.p_ddot[o];
                    ws.e_t[o] = -r.p_dot[o];
                    ws.e_dot_t[o] = -r.p_ddot[o];
                }
            }
        }
    }

    /// The workspace slot of frame `frame` (one of `frames_used`).
    #[inline]
    fn slot(&self, frame: usize) -> usize {
        self.frames_used
            .iter()
            .position(|&f| f == frame)
            .expect("every frame a block reads is cached")
    }

    /// `B` in the loop's velocity coordinates where it is constant (free-flying and fixed
    /// roots; for a planar root the thrusters' columns at `θ = 0`): a thruster at `r`
    /// pushing along `d` (root frame) has the root-frame wrench `(d, r × d)`, the free-flyer's
    /// generalised force (its velocity is in the root frame); a planar root takes its
    /// `(d_x, d_y, (r × d)_z)`; a motor is a unit column.
    fn constant_actuation(&self) -> DMatrix<f64> {
        let (nv, n_thr) = (self.model.nv(), self.thrusters.len());
        let mut b = DMatrix::zeros(nv, n_thr + self.motors.len());
        for (k, t) in self.thrusters.iter().enumerate() {
            let (r, d) = (v3(t.position), v3(t.direction));
            let n = r.cross(&d);
            match self.model.root() {
                RootJoint::FreeFlyer => {
                    for i in 0..3 {
                        b[(i, k)] = d[i];
                        b[(3 + i, k)] = n[i];
                    }
                }
                RootJoint::Planar => {
                    b[(0, k)] = d.x;
                    b[(1, k)] = d.y;
                    b[(2, k)] = n.z;
                }
                RootJoint::Fixed => {}
            }
        }
        for (m, &dof) in self.motor_dofs.iter().enumerate() {
            b[(dof, n_thr + m)] = 1.0;
        }
        b
    }

    /// A planar root's thruster columns of `B(θ)` into `ws.b` after the kinematics: the
    /// force rows rotate with the root, `(R d)_{x,y}`; the moment about the root's origin,
    /// `(R r × R d)_z = (r × d)_z`, does not.
    fn planar_actuation(&self, ws: &mut RobotWorkspace) {
        let rot = ws.frames[self.root_slot].placement.rotation;
        for (k, t) in self.thrusters.iter().enumerate() {
            let f = rot * v3(t.direction);
            ws.b[(0, k)] = f.x;
            ws.b[(1, k)] = f.y;
        }
    }

    /// `B(q)` by the generalised force of each thruster's world wrench (the definition the
    /// structured forms are checked against).
    #[cfg(test)]
    fn actuation_reference(&self, ws: &RobotWorkspace) -> DMatrix<f64> {
        let model = &self.model;
        let nv = model.nv();
        let root = ws.frames[self.slot(model.root_frame())].placement;
        let mut b = self.constant_actuation();
        let mut column = vec![0.0; nv];
        for (k, t) in self.thrusters.iter().enumerate() {
            let f = root.rotation * v3(t.direction);
            let at = root.act_point(&v3(t.position));
            multibody::body_wrench_to_generalized(
                model,
                &ws.data,
                0,
                &Wrench::new(f, at.cross(&f)),
                &mut column,
            );
            for r in 0..nv {
                b[(r, k)] = column[r];
            }
        }
        b
    }

    /// `‖J_dᵀ‖₂` after the disturbance rows are in `ws.jd`.
    fn disturbance_gain_of(jd: &DMatrix<f64>) -> f64 {
        let fd = jd.nrows();
        let mut acc = [[0.0; 3]; 3];
        for col in jd.as_slice().chunks_exact(fd) {
            for r in 0..fd {
                for c in 0..=r {
                    acc[r][c] += col[r] * col[c];
                }
            }
        }
        let mut g = Matrix3::zeros();
        for r in 0..fd {
            for c in 0..=r {
                g[(r, c)] = acc[r][c];
                g[(c, r)] = acc[r][c];
            }
        }
        let lmax = if fd == 2 {
            let (a, b, c) = (g[(0, 0)], g[(0, 1)], g[(1, 1)]);
            0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt()
        } else {
            multibody::spatial::symmetric_eigenvalues3(&g)
                .into_iter()
                .fold(0.0, f64::max)
        };
        lmax.max(0.0).sqrt()
    }
}

/// `x` wrapped to `(−π, π]`, unchanged (to the bit) when it is already there.
fn wrap_angle(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if -PI < x && x <= PI {
        return x;
    }
    let y = x - TAU * (x / TAU).round();
    if y <= -PI {
        y + TAU
    } else if y > PI {
        y - TAU
    } else {
        y
    }
}

impl Plant for Robot {
    type Nq = Dyn;
    type Nv = Dyn;
    type Nu = Dyn;
    type Workspace = RobotWorkspace;
    type Allocator = RobotAllocator;

    fn nq(&self) -> Dyn {
        Dyn(self.model.nq())
    }

    fn nv(&self) -> Dyn {
        Dyn(self.model.nv())
    }

    fn nu(&self) -> Dyn {
        Dyn(self.thrusters.len() + self.motors.len())
    }

    /// A workspace computing the controller's model too (if the robot has one).
    fn workspace(&self) -> RobotWorkspace {
        let nv = self.model.nv();
        let fd = self.force_dim();
        RobotWorkspace {
            data: Data::new(&self.model),
            controller_data: self.controller_model.as_ref().map(Data::new),
            m: DMatrix::zeros(nv, nv),
            chol: DMatrix::zeros(nv, nv),
            chol_ok: false,
            nle: DVector::zeros(nv),
            model_m: DMatrix::zeros(nv, nv),
            model_nle: DVector::zeros(nv),
            p: DVector::zeros(nv),
            e: DVector::zeros(nv),
            e_dot: DVector::zeros(nv),
            e_t: DVector::zeros(nv),
            e_dot_t: DVector::zeros(nv),
            jacobian: DMatrix::zeros(nv, nv),
            bias: DVector::zeros(nv),
            pdd: DVector::zeros(nv),
            b: self.constant_actuation(),
            jd: DMatrix::zeros(fd, nv),
            d_gain: 0.0,
            frames: self
                .frames_used
                .iter()
                .map(|_| FrameEval {
                    placement: crate::multibody::spatial::Placement::IDENTITY,
                    jacobian: DMatrix::zeros(6, nv),
                    jdot_v: crate::multibody::spatial::Motion::ZERO,
                })
                .collect(),
            allocation: std::cell::RefCell::new(AllocationScratch {
                w: vec![0.0; nv],
                x: vec![0.0; nv],
            }),
        }
    }

    fn workspace_for(&self, controller_model: bool) -> RobotWorkspace {
        let mut ws = self.workspace();
        if !controller_model {
            ws.controller_data = None;
        }
        ws
    }

    fn force_dim(&self) -> usize {
        if self.model.root() == RootJoint::Planar {
            2
        } else {
            3
        }
    }

    fn is_euclidean(&self) -> bool {
        self.model.root() != RootJoint::FreeFlyer
    }

    fn retract(&self, base: &DVector<f64>, delta: &DVector<f64>) -> DVector<f64> {
        let mut out = DVector::zeros(self.model.nq());
        self.retract_into(base, delta, &mut out);
        out
    }

    fn chart_rate(&self, delta: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let mut out = v.clone();
        self.chart_rate_into(delta, v, &mut out);
        out
    }

    fn evaluate(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        reference: &TaskReference<Dyn>,
        ws: &mut RobotWorkspace,
    ) {
        let model = &self.model;
        let (qs, vs) = (q.as_slice(), v.as_slice());
        // M and C v from one pass of the kinematics (placements and velocities stay in
        // `data` for the frames below).
        multibody::crba_nle(model, &mut ws.data, qs, vs);
        ws.nle.copy_from(ws.data.tau());
        ws.m.as_mut_slice().copy_from_slice(ws.data.M().as_slice());
        ws.chol_ok = cholesky(ws.m.nrows(), ws.m.as_slice(), ws.chol.as_mut_slice());
        if let (Some(cm), Some(cd)) = (&self.controller_model, ws.controller_data.as_mut()) {
            multibody::crba_nle(cm, cd, qs, vs);
            ws.model_nle.copy_from(cd.tau());
            ws.model_m.as_mut_slice().copy_from_slice(cd.M().as_slice());
        }
        for (fe, &f) in ws.frames.iter_mut().zip(&self.frames_used) {
            fe.placement = multibody::frame_placement(model, &ws.data, f);
            fe.jdot_v = multibody::frame_jdot_v(model, &ws.data, f);
            multibody::frame_jacobian_into(model, &ws.data, f, fe.jacobian.as_mut_slice());
        }
        self.evaluate_task(ws, qs, v, reference);
        if model.root() == RootJoint::Planar {
            self.planar_actuation(ws);
        }
        let fd = self.force_dim();
        let jf = &ws.frames[self.slot(self.disturbance_frame)].jacobian;
        for (dst, src) in
            (ws.jd.as_mut_slice().chunks_exact_mut(fd)).zip(jf.as_slice().chunks_exact(6))
        {
            dst.copy_from_slice(&src[..fd]);
        }
        ws.d_gain = Self::disturbance_gain_of(&ws.jd);
    }

    fn mass_matrix<'w>(&self, ws: &'w RobotWorkspace) -> &'w DMatrix<f64> {
        &ws.m
    }

    fn nle<'w>(&self, ws: &'w RobotWorkspace) -> &'w DVector<f64> {
        &ws.nle
    }

    fn model_mass_matrix<'w>(&self, ws: &'w RobotWorkspace) -> &'w DMatrix<f64> {
        if ws.controller_data.is_some() {
            &ws.model_m
        } else {
            &ws.m
        }
    }

    fn model_nle<'w>(&self, ws: &'w RobotWorkspace) -> &'w DVector<f64> {
        if ws.controller_data.is_some() {
            &ws.model_nle
        } else {
            &ws.nle
        }
    }

    fn task<'w>(&self, ws: &'w RobotWorkspace) -> TaskKinematics<'w, Dyn> {
        TaskKinematics {
            p: &ws.p,
            e: &ws.e,
            e_dot: &ws.e_dot,
            jacobian: &ws.jacobian,
            bias: &ws.bias,
            reference_acceleration: Some(&ws.pdd),
            time_rates: Some((&ws.e_t, &ws.e_dot_t)),
        }
    }

    fn solve_mass(&self, ws: &RobotWorkspace, rhs: &DVector<f64>) -> Option<DVector<f64>> {
        let mut x = rhs.clone();
        self.solve_mass_into(ws, rhs, &mut x).then_some(x)
    }

    fn actuate(&self, ws: &RobotWorkspace, u: &DVector<f64>) -> DVector<f64> {
        &ws.b * u
    }

    fn actuate_transpose(&self, ws: &RobotWorkspace, y: &DVector<f64>) -> DVector<f64> {
        ws.b.tr_mul(y)
    }

    fn actuation_matrix(&self, ws: &RobotWorkspace) -> DMatrix<f64> {
        ws.b.clone()
    }

    fn disturbance(&self, ws: &RobotWorkspace, force: &Force) -> DVector<f64> {
        let f = DVector::from_column_slice(&force[..self.force_dim()]);
        ws.jd.tr_mul(&f)
    }

    fn disturbance_gain(&self, ws: &RobotWorkspace) -> f64 {
        ws.d_gain
    }

    fn structured_allocator(&self, db: &DMatrix<f64>, rank_tol: f64) -> Option<RobotAllocator> {
        let structure = if self.model.root() == RootJoint::Planar {
            PlanarGram::new(&self.constant_actuation(), db).map(AllocationStructure::Planar)
        } else {
            let (nv, nu) = db.shape();
            let b_hat = self.constant_actuation() + db;
            let (mut g, mut inv_d) = (DMatrix::zeros(nv, nv), DVector::zeros(nv));
            gram_lower(nv, nu, b_hat.as_slice(), g.as_mut_slice());
            let ratio = ldl(nv, g.as_mut_slice(), inv_d.as_mut_slice()).unwrap_or(0.0);
            (ratio > rank_tol).then_some(()).ok_or(ratio).map(|()| {
                // B̂⁺ = B̂ᵀ G⁻¹, column by column of G⁻¹.
                let mut pinv = DMatrix::zeros(nu, nv);
                let mut e = DVector::zeros(nv);
                for c in 0..nv {
                    e.fill(0.0);
                    e[c] = 1.0;
                    ldl_solve(nv, g.as_slice(), inv_d.as_slice(), e.as_mut_slice());
                    pinv.set_column(c, &b_hat.tr_mul(&e));
                }
                AllocationStructure::Constant(pinv)
            })
        };
        Some(RobotAllocator {
            db: db.clone(),
            rank_tol,
            structure,
        })
    }

    fn allocate(
        &self,
        allocator: &RobotAllocator,
        ws: &RobotWorkspace,
        y: &DVector<f64>,
    ) -> Result<DVector<f64>, RankDeficient> {
        let mut out = DVector::zeros(self.thrusters.len() + self.motors.len());
        self.allocate_into(allocator, ws, y, &mut out)?;
        Ok(out)
    }

    fn apply_actuators(&self, u: &DVector<f64>) -> DVector<f64> {
        let mut out = u.clone();
        self.apply_actuators_into(u, &mut out);
        out
    }

    fn actuator_slope(&self, u: &DVector<f64>, du: &DVector<f64>) -> DVector<f64> {
        let mut d = du.clone();
        self.actuator_slope_into(u, du, &mut d);
        d
    }

    fn retract_into(&self, base: &DVector<f64>, delta: &DVector<f64>, out: &mut DVector<f64>) {
        multibody::integrate(
            &self.model,
            base.as_slice(),
            delta.as_slice(),
            1.0,
            out.as_mut_slice(),
        );
    }

    fn chart_rate_into(&self, delta: &DVector<f64>, v: &DVector<f64>, out: &mut DVector<f64>) {
        out.copy_from(v);
        if self.model.root() == RootJoint::FreeFlyer {
            multibody::dexp_inv_left(&delta.as_slice()[..6], &mut out.as_mut_slice()[..6]);
        }
    }

    /// `M⁻¹ rhs` by the Cholesky factor of [`Plant::evaluate`]: two triangular solves.
    fn solve_mass_into(
        &self,
        ws: &RobotWorkspace,
        rhs: &DVector<f64>,
        x: &mut DVector<f64>,
    ) -> bool {
        if !ws.chol_ok {
            return false;
        }
        x.copy_from(rhs);
        cholesky_solve(rhs.len(), ws.chol.as_slice(), x.as_mut_slice());
        true
    }

    fn actuate_into(&self, ws: &RobotWorkspace, u: &DVector<f64>, out: &mut DVector<f64>) {
        ws.b.mul_to(u, out);
    }

    fn disturbance_into(&self, ws: &RobotWorkspace, force: &Force, out: &mut DVector<f64>) {
        let fd = self.force_dim();
        for (o, col) in out.iter_mut().zip(ws.jd.as_slice().chunks_exact(fd)) {
            let mut acc = 0.0;
            for (&j, &f) in col.iter().zip(force) {
                acc += j * f;
            }
            *o = acc;
        }
    }

    /// `B̂⁺ y`: one product with the `B̂⁺` formed once for a constant `B̂`; for a planar root
    /// `x = G(θ)⁻¹ y` by block elimination, then `B̂ᵀ x = B(θ)ᵀ x + ΔBᵀ x`.
    fn allocate_into(
        &self,
        allocator: &RobotAllocator,
        ws: &RobotWorkspace,
        y: &DVector<f64>,
        out: &mut DVector<f64>,
    ) -> Result<(), RankDeficient> {
        match &allocator.structure {
            Ok(AllocationStructure::Constant(pinv)) => {
                pinv.mul_to(y, out);
                Ok(())
            }
            Err(ratio) => Err(RankDeficient { ratio: *ratio }),
            Ok(AllocationStructure::Planar(gram)) => {
                // The root's attitude, (sin θ, cos θ), from its rotation about z.
                let rot = &ws.frames[self.root_slot].placement.rotation;
                let mut scratch = ws.allocation.borrow_mut();
                let AllocationScratch { w, x } = &mut *scratch;
                gram.solve(
                    (rot[(1, 0)], rot[(0, 0)]),
                    y.as_slice(),
                    allocator.rank_tol,
                    w,
                    x,
                )?;
                let nv = x.len();
                let columns =
                    ws.b.as_slice()
                        .chunks_exact(nv)
                        .zip(allocator.db.as_slice().chunks_exact(nv));
                for (o, (b, d)) in out.iter_mut().zip(columns) {
                    let mut acc = 0.0;
                    for ((&b, &d), &xi) in b.iter().zip(d).zip(x.iter()) {
                        acc += (b + d) * xi;
                    }
                    *o = acc;
                }
                Ok(())
            }
        }
    }

    fn apply_actuators_into(&self, u: &DVector<f64>, out: &mut DVector<f64>) {
        out.copy_from(u);
        let n_thr = self.thrusters.len();
        for k in 0..n_thr {
            out[k] = self.apply_thruster(k, u[k]);
        }
        for (m, motor) in self.motors.iter().enumerate() {
            if let Some(lim) = motor.max_effort {
                out[n_thr + m] = u[n_thr + m].clamp(-lim, lim);
            }
        }
    }

    fn actuator_slope_into(&self, u: &DVector<f64>, du: &DVector<f64>, d: &mut DVector<f64>) {
        d.copy_from(du);
        let n_thr = self.thrusters.len();
        for k in 0..n_thr {
            let mut s = self.thruster_mode.slope(u[k]);
            if let Some(m) = self.thrusters[k].max_force
                && self.thruster_mode.apply(u[k]).abs() >= m
            {
                s = 0.0;
            }
            d[k] *= s;
        }
        for (m, motor) in self.motors.iter().enumerate() {
            if let Some(lim) = motor.max_effort
                && u[n_thr + m].abs() >= lim
            {
                d[n_thr + m] = 0.0;
            }
        }
    }

    fn drawing(&self, q: &DVector<f64>) -> Drawing {
        let model = &self.model;
        let mut data = Data::new(model);
        multibody::forward_kinematics(model, &mut data, q.as_slice());
        let at = |p: &Vec3| [p.x, p.y, p.z];
        let root = multibody::frame_placement(model, &data, model.root_frame());
        let origin = |body: usize| data.body_placement(body).translation;
        let mut segments = Vec::new();
        let mut joints = Vec::new();
        for body in 1..model.n_bodies() {
            let parent = model.parent_body(body);
            segments.push((at(&origin(parent)), at(&origin(body))));
            joints.push(at(&origin(body)));
        }
        let mut end_effectors = Vec::new();
        for &f in self
            .task_frames
            .iter()
            .chain(std::iter::once(&self.disturbance_frame))
        {
            let fr = &model.frames()[f];
            if fr.body == 0 && f == model.root_frame() {
                continue;
            }
            let p = multibody::frame_placement(model, &data, f).translation;
            let from = origin(fr.body);
            if (p - from).norm() > 1e-12 {
                segments.push((at(&from), at(&p)));
            }
            if !end_effectors.contains(&at(&p)) {
                end_effectors.push(at(&p));
            }
        }
        let rot = root.rotation;
        Drawing {
            base_center: at(&root.translation),
            base_rotation: [
                [rot[(0, 0)], rot[(0, 1)], rot[(0, 2)]],
                [rot[(1, 0)], rot[(1, 1)], rot[(1, 2)]],
                [rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]],
            ],
            base_half_extents: self.base_half_extents,
            segments,
            joints,
            end_effectors,
            thrusters: self
                .thrusters
                .iter()
                .map(|t| {
                    let p = root.act_point(&v3(t.position));
                    let d = rot * v3(t.direction);
                    (at(&p), [d.x, d.y, d.z])
                })
                .collect(),
        }
    }
}

/// A thruster of a scenario's `[[robot.thruster]]` (the `[robot]` section).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ThrusterConfig {
    /// Its name (default `thrusterN`, 1-based).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub name: Option<String>,
    /// The body it is mounted on: the root link (absent: the root). A thruster on any other
    /// body is refused: thrusters are modelled as forces on the root body only.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub body: Option<String>,
    /// Where it acts in the root body's frame `[m]`.
    pub position: [f64; 3],
    /// The unit direction it pushes along (root body frame).
    pub direction: [f64; 3],
    /// The largest applied force `[N]` (absent: unlimited).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub max_force: Option<f64>,
}

/// A scenario's `[robot]` section: a URDF robot with its thrusters and motors.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct RobotConfig {
    /// The URDF file, relative to the scenario file.
    pub urdf: std::path::PathBuf,
    /// How the root link moves: `free-flyer` (the default), `planar` or `fixed`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub root: RootJoint,
    /// How commanded thrusts become applied ones (default `clip-and-double`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub thrusters: ThrusterMode,
    /// The thrusters on the root body.
    #[cfg_attr(feature = "serde", serde(default))]
    pub thruster: Vec<ThrusterConfig>,
    /// The joints with motors, in input order (absent: every moving joint).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub motors: Option<Vec<String>>,
    /// A torque (force) limit for every motor `[N·m]` (absent: unlimited).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub max_effort: Option<f64>,
    /// Per-joint limits, overriding `max_effort`.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")
    )]
    pub effort_limits: std::collections::BTreeMap<String, f64>,
    /// A spacecraft bus to mount the URDF's root link on ([`crate::bus`]); absent: the URDF's
    /// root link is the root body.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub bus: Option<crate::bus::BusConfig>,
}

impl RobotConfig {
    /// The thrusters and motors of the configuration.
    pub fn actuators(&self, model: &Multibody) -> (Vec<Thruster>, Option<Vec<Motor>>) {
        let thrusters = self
            .thruster
            .iter()
            .enumerate()
            .map(|(k, t)| Thruster {
                name: t
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("thruster{}", k + 1)),
                position: t.position,
                direction: t.direction,
                max_force: t.max_force,
            })
            .collect();
        let names: Option<Vec<String>> = match (
            &self.motors,
            self.max_effort.is_some() || !self.effort_limits.is_empty(),
        ) {
            (Some(m), _) => Some(m.clone()),
            (None, true) => Some(model.joints().iter().map(|j| j.name.clone()).collect()),
            (None, false) => None,
        };
        let motors = names.map(|names| {
            names
                .into_iter()
                .map(|joint| Motor {
                    max_effort: self.effort_limits.get(&joint).copied().or(self.max_effort),
                    joint,
                })
                .collect()
        });
        (thrusters, motors)
    }

    /// The `effort_limits` naming joints outside `motors` (a typo the motors would ignore).
    pub fn stray_limit(&self, model: &Multibody) -> Option<&str> {
        let motors: Vec<&str> = match &self.motors {
            Some(m) => m.iter().map(String::as_str).collect(),
            None => model.joints().iter().map(|j| j.name.as_str()).collect(),
        };
        self.effort_limits
            .keys()
            .find(|k| !motors.contains(&k.as_str()))
            .map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn urdf(name: &str) -> std::path::PathBuf {
        format!("{}/tests/data/robots/{name}", env!("CARGO_MANIFEST_DIR")).into()
    }

    /// Pairs of opposite thrusters at a few body points (z = 0 for the planar root).
    fn robot(name: &str, root: RootJoint) -> Robot {
        let model = Multibody::from_urdf_file(&urdf(name), root).unwrap();
        let planar = root == RootJoint::Planar;
        let mut thrusters = Vec::new();
        for (pos, dir) in [
            ([0.3, 0.2, 0.0], [1.0, 0.0, 0.0]),
            ([-0.2, -0.3, 0.0], [0.0, 1.0, 0.0]),
            ([0.1, -0.4, 0.0], [0.6, 0.8, 0.0]),
            ([0.3, 0.0, 0.3], [0.0, 0.0, 1.0]),
            ([0.0, 0.3, -0.2], [0.0, 0.6, -0.8]),
        ] {
            if planar && dir[2] != 0.0 {
                continue;
            }
            for sign in [1.0, -1.0] {
                thrusters.push(Thruster {
                    name: format!("t{}", thrusters.len()),
                    position: pos,
                    direction: dir.map(|d| sign * d),
                    max_force: None,
                });
            }
        }
        let task = if planar {
            vec![
                TaskCoordinate::Position { frame: "ee".into() },
                TaskCoordinate::Orientation { frame: "ee".into() },
                TaskCoordinate::BasePose,
            ]
        } else {
            vec![
                TaskCoordinate::BasePose,
                TaskCoordinate::Position { frame: "ee".into() },
            ]
        };
        Robot::new(RobotSpec {
            model,
            thrusters,
            thruster_mode: ThrusterMode::ClipAndDouble,
            motors: None,
            task,
            disturbance_frame: "ee".into(),
            controller_model: None,
        })
        .unwrap()
    }

    /// A planar root's block elimination refuses a `B̂` rank deficient at every attitude (a
    /// joint's row cancelled, so the constant block `R` is singular) and one deficient only
    /// where its force rows coincide (`θ = 0`: the Schur complement's pivot), and accepts it
    /// elsewhere; the tolerance is the caller's.
    #[test]
    fn planar_allocation_refuses_a_rank_deficient_estimate() {
        let robot = robot("paper_planar.urdf", RootJoint::Planar);
        let nv = robot.model().nv();
        let nu = nalgebra::Dim::value(&robot.nu());
        let b0 = robot.constant_actuation();
        let y = DVector::from_fn(nv, |i, _| (i as f64 * 0.9).sin() + 0.3);
        let zero = DVector::zeros(nv);
        let reference = TaskReference {
            p: zero.clone(),
            p_dot: zero.clone(),
            p_ddot: zero.clone(),
        };
        let mut ws = robot.workspace();
        let mut at = |theta: f64, alloc: &RobotAllocator| {
            let mut delta = DVector::zeros(nv);
            delta[2] = theta;
            let q = robot.retract(&robot.model().neutral(), &delta);
            robot.evaluate(&q, &zero, &reference, &mut ws);
            let mut out = DVector::zeros(nu);
            robot.allocate_into(alloc, &ws, &y, &mut out)
        };
        let mut db = DMatrix::zeros(nv, nu);
        db.set_row(4, &(-b0.row(4)));
        let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
        assert!(alloc.structure.is_err());
        assert!(at(0.3, &alloc).is_err());
        let mut db = DMatrix::zeros(nv, nu);
        db.set_row(1, &(b0.row(0) - b0.row(1)));
        let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
        assert!(at(0.0, &alloc).is_err());
        assert!(at(0.5, &alloc).is_ok());
        let mut db = DMatrix::zeros(nv, nu);
        db.set_row(5, &(b0.row(5) * (-1.0 + 1e-7)));
        assert!(at(0.2, &robot.structured_allocator(&db, 1e-12).unwrap()).is_err());
        assert!(at(0.2, &robot.structured_allocator(&db, 1e-15).unwrap()).is_ok());
    }

    /// The structured `B` (constant for a free-flyer, rotated rows for a planar root) equals
    /// the generalised force of each thruster's world wrench at arbitrary states, and the
    /// structured allocation equals `B̂ᵀ(B̂B̂ᵀ)⁻¹ y` formed densely.
    #[test]
    fn structured_actuation_and_allocation_match_their_definitions() {
        for (name, root) in [
            ("freeflyer_arm3.urdf", RootJoint::FreeFlyer),
            ("paper_planar.urdf", RootJoint::Planar),
        ] {
            let robot = robot(name, root);
            let (nq, nv) = (robot.model().nq(), robot.model().nv());
            let nu = nalgebra::Dim::value(&robot.nu());
            let db = DMatrix::from_fn(nv, nu, |r, c| 0.1 * ((3 * r + 7 * c) as f64).sin());
            let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
            assert_eq!(
                matches!(alloc.structure, Ok(AllocationStructure::Constant(_))),
                root == RootJoint::FreeFlyer
            );
            let mut ws = robot.workspace();
            for k in 0..5 {
                let delta = DVector::from_fn(nv, |i, _| 0.7 * ((k * nv + i) as f64).cos());
                let q = robot.retract(&robot.model().neutral(), &delta);
                assert_eq!(q.len(), nq);
                let v = DVector::from_fn(nv, |i, _| 0.1 * (i as f64 - 2.0));
                let zero = DVector::zeros(nv);
                let reference = TaskReference {
                    p: zero.clone(),
                    p_dot: zero.clone(),
                    p_ddot: zero,
                };
                robot.evaluate(&q, &v, &reference, &mut ws);
                let want = robot.actuation_reference(&ws);
                assert!(
                    (&ws.b - &want).amax() < 1e-12,
                    "{name}: B\n{}\n{want}",
                    ws.b
                );
                let b_hat = &want + &db;
                let y = DVector::from_fn(nv, |i, _| (i as f64 * 1.3 + k as f64).sin());
                let dense =
                    b_hat.transpose() * (&b_hat * b_hat.transpose()).cholesky().unwrap().solve(&y);
                let mut got = DVector::zeros(nu);
                robot.allocate_into(&alloc, &ws, &y, &mut got).unwrap();
                assert!(
                    (&got - &dense).amax() < 1e-10 * dense.amax(),
                    "{name}: {got} vs {dense}"
                );
            }
        }
    }
}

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

use crate::multibody::spatial::{Force as Wrench, Vec3};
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
    /// A thruster's generalised force.
    column: Vec<f64>,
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
        let model = &self.model;
        let nv = model.nv();
        for b in &self.blocks {
            let o = b.offset;
            match b.kind {
                BlockKind::Position { frame, dim } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jf, jdv) = (fe.placement, &fe.jacobian, fe.jdot_v);
                    for k in 0..dim {
                        ws.p[o + k] = pl.translation[k];
                        ws.e[o + k] = pl.translation[k] - r.p[o + k];
                        let mut jv = 0.0;
                        for c in 0..nv {
                            ws.jacobian[(o + k, c)] = jf[(k, c)];
                            jv += jf[(k, c)] * v[c];
                        }
                        ws.e_dot[o + k] = jv - r.p_dot[o + k];
                        ws.bias[o + k] = jdv.linear[k];
                        ws.pdd[o + k] = r.p_ddot[o + k];
                        ws.e_t[o + k] = -r.p_dot[o + k];
                        ws.e_dot_t[o + k] = -r.p_ddot[o + k];
                    }
                }
                BlockKind::Angle { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jf, jdv) = (fe.placement, &fe.jacobian, fe.jdot_v);
                    let phi = pl.rotation[(1, 0)].atan2(pl.rotation[(0, 0)]);
                    let e = wrap_angle(phi - r.p[o]);
                    ws.p[o] = phi;
                    ws.e[o] = e;
                    let mut w = 0.0;
                    for c in 0..nv {
                        ws.jacobian[(o, c)] = jf[(5, c)];
                        w += jf[(5, c)] * v[c];
                    }
                    ws.e_dot[o] = w - r.p_dot[o];
                    ws.bias[o] = jdv.angular[2];
                    ws.pdd[o] = r.p_ddot[o];
                    ws.e_t[o] = -r.p_dot[o];
                    ws.e_dot_t[o] = -r.p_ddot[o];
                }
                BlockKind::Orientation { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jf, jdv) = (fe.placement, &fe.jacobian, fe.jdot_v);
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
                    for c in 0..nv {
                        let col = art * Vector3::new(jf[(3, c)], jf[(4, c)], jf[(5, c)]);
                        for k in 0..3 {
                            ws.jacobian[(o + k, c)] = col[k];
                            w[k] += jf[(3 + k, c)] * v[c];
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
                    for c in 0..nv {
                        ws.jacobian[(o, c)] = 0.0;
                    }
                    ws.jacobian[(o, idx_v)] = 1.0;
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

    /// `B(q)` into `ws.b` after the kinematics.
    fn actuation(&self, ws: &mut RobotWorkspace) {
        let model = &self.model;
        let nv = model.nv();
        let root = ws.frames[self.slot(model.root_frame())].placement;
        for (k, t) in self.thrusters.iter().enumerate() {
            let f = root.rotation * v3(t.direction);
            let at = root.act_point(&v3(t.position));
            multibody::body_wrench_to_generalized(
                model,
                &ws.data,
                0,
                &Wrench::new(f, at.cross(&f)),
                &mut ws.column,
            );
            for r in 0..nv {
                ws.b[(r, k)] = ws.column[r];
            }
        }
        let n_thr = self.thrusters.len();
        for (m, &dof) in self.motor_dofs.iter().enumerate() {
            for r in 0..nv {
                ws.b[(r, n_thr + m)] = 0.0;
            }
            ws.b[(dof, n_thr + m)] = 1.0;
        }
    }

    /// `‖J_dᵀ‖₂` after the disturbance rows are in `ws.jd`.
    fn disturbance_gain_of(jd: &DMatrix<f64>) -> f64 {
        let g = jd * jd.transpose();
        let lmax = if g.nrows() == 2 {
            let (a, b, c) = (g[(0, 0)], g[(0, 1)], g[(1, 1)]);
            0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt()
        } else {
            let m = Matrix3::from_fn(|r, c| g[(r, c)]);
            multibody::spatial::symmetric_eigenvalues3(&m)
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

/// In-place Cholesky `M = L Lᵀ` (lower triangle of `out`); false if not positive definite.
fn cholesky_into(m: &DMatrix<f64>, out: &mut DMatrix<f64>) -> bool {
    let n = m.nrows();
    out.copy_from(m);
    for j in 0..n {
        let mut d = out[(j, j)];
        for k in 0..j {
            d -= out[(j, k)] * out[(j, k)];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        out[(j, j)] = d;
        for i in j + 1..n {
            let mut s = out[(i, j)];
            for k in 0..j {
                s -= out[(i, k)] * out[(j, k)];
            }
            out[(i, j)] = s / d;
        }
    }
    true
}

impl Plant for Robot {
    type Nq = Dyn;
    type Nv = Dyn;
    type Nu = Dyn;
    type Workspace = RobotWorkspace;
    type Allocator = ();

    fn nq(&self) -> Dyn {
        Dyn(self.model.nq())
    }

    fn nv(&self) -> Dyn {
        Dyn(self.model.nv())
    }

    fn nu(&self) -> Dyn {
        Dyn(self.thrusters.len() + self.motors.len())
    }

    fn workspace(&self) -> RobotWorkspace {
        let (nv, nu) = (self.model.nv(), self.thrusters.len() + self.motors.len());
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
            b: DMatrix::zeros(nv, nu),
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
            column: vec![0.0; nv],
        }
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
        multibody::integrate(
            &self.model,
            base.as_slice(),
            delta.as_slice(),
            1.0,
            out.as_mut_slice(),
        );
        out
    }

    fn chart_rate(&self, delta: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let mut out = v.clone();
        if self.model.root() == RootJoint::FreeFlyer {
            multibody::dexp_inv_left(&delta.as_slice()[..6], &mut out.as_mut_slice()[..6]);
        }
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
        ws.m.copy_from(ws.data.M());
        ws.chol_ok = cholesky_into(&ws.m, &mut ws.chol);
        if let (Some(cm), Some(cd)) = (&self.controller_model, ws.controller_data.as_mut()) {
            multibody::crba_nle(cm, cd, qs, vs);
            ws.model_nle.copy_from(cd.tau());
            ws.model_m.copy_from(cd.M());
        }
        for (slot, &f) in self.frames_used.iter().enumerate() {
            let placement = multibody::frame_placement(model, &ws.data, f);
            let jdot_v = multibody::frame_jdot_v(model, &ws.data, f);
            let jacobian = multibody::frame_jacobian(model, &mut ws.data, f);
            let fe = &mut ws.frames[slot];
            fe.placement = placement;
            fe.jdot_v = jdot_v;
            fe.jacobian.copy_from(jacobian);
        }
        self.evaluate_task(ws, qs, v, reference);
        self.actuation(ws);
        let fd = self.force_dim();
        let jf = &ws.frames[self.slot(self.disturbance_frame)].jacobian;
        for k in 0..fd {
            for c in 0..model.nv() {
                ws.jd[(k, c)] = jf[(k, c)];
            }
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
        if self.controller_model.is_some() {
            &ws.model_m
        } else {
            &ws.m
        }
    }

    fn model_nle<'w>(&self, ws: &'w RobotWorkspace) -> &'w DVector<f64> {
        if self.controller_model.is_some() {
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
        if !ws.chol_ok {
            return None;
        }
        let (l, n) = (&ws.chol, rhs.len());
        let mut x = rhs.clone();
        for i in 0..n {
            let mut s = x[i];
            for k in 0..i {
                s -= l[(i, k)] * x[k];
            }
            x[i] = s / l[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s -= l[(k, i)] * x[k];
            }
            x[i] = s / l[(i, i)];
        }
        Some(x)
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

    fn allocate(
        &self,
        _allocator: &(),
        _ws: &RobotWorkspace,
        _y: &DVector<f64>,
    ) -> Result<DVector<f64>, RankDeficient> {
        unreachable!("a robot has no structured allocator")
    }

    fn apply_actuators(&self, u: &DVector<f64>) -> DVector<f64> {
        let mut out = u.clone();
        let n_thr = self.thrusters.len();
        for k in 0..n_thr {
            out[k] = self.apply_thruster(k, u[k]);
        }
        for (m, motor) in self.motors.iter().enumerate() {
            if let Some(lim) = motor.max_effort {
                out[n_thr + m] = u[n_thr + m].clamp(-lim, lim);
            }
        }
        out
    }

    fn actuator_slope(&self, u: &DVector<f64>, du: &DVector<f64>) -> DVector<f64> {
        let mut d = du.clone();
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
        d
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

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

use nalgebra::{DMatrix, DVector, Dyn, Matrix3};
use spacemanip_linalg::{cholesky, cholesky_solve, gram_lower, ldl, ldl_solve};

#[cfg(test)]
use crate::multibody::spatial::Force as Wrench;
use crate::multibody::spatial::Vec3;
use crate::multibody::urdf::UrdfJointType;
use crate::multibody::{self, Data, Model as Multibody, RootJoint};
use crate::plant::{Drawing, Force, Plant, RankDeficient, TaskKinematics, TaskReference};
use crate::{ThrusterMode, so3};

mod allocation;
mod spec;
mod task;
#[cfg(test)]
mod tests;

pub use allocation::RobotAllocator;
use allocation::{AllocationScratch, AllocationStructure, PlanarGram};
pub use spec::{
    Motor, RobotConfig, RobotError, RobotSpec, TaskCoordinate, Thruster, ThrusterConfig,
};
use task::{Block, BlockKind};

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
            if ratio > rank_tol {
                // B̂⁺ = B̂ᵀ G⁻¹, column by column of G⁻¹.
                let mut pinv = DMatrix::zeros(nu, nv);
                let mut e = DVector::zeros(nv);
                for c in 0..nv {
                    e.fill(0.0);
                    e[c] = 1.0;
                    ldl_solve(nv, g.as_slice(), inv_d.as_slice(), e.as_mut_slice());
                    pinv.set_column(c, &b_hat.tr_mul(&e));
                }
                Ok(AllocationStructure::Constant(pinv))
            } else {
                Err(ratio)
            }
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

    fn describe(&self) -> crate::Description {
        use crate::{Input, InputKind};
        let m = &self.model;
        let thrusters = self.thrusters.iter().map(|t| Input {
            name: t.name.clone(),
            kind: InputKind::Thruster,
            unit: "N",
            limit: t.max_force,
        });
        let motors = self.motors.iter().map(|motor| {
            let prismatic = m
                .joints()
                .iter()
                .any(|j| j.name == motor.joint && j.kind == UrdfJointType::Prismatic);
            Input {
                name: motor.joint.clone(),
                kind: InputKind::Motor,
                unit: if prismatic { "N" } else { "N m" },
                limit: motor.max_effort,
            }
        });
        crate::Description {
            nq: m.nq(),
            task: self
                .task
                .iter()
                .flat_map(|c| c.entry_labels(m.root()))
                .collect(),
            velocity: self.velocity_labels(),
            inputs: thrusters.chain(motors).collect(),
            joint_limits: self.joint_limits(),
            force_dim: self.force_dim(),
            numbering: crate::Numbering::ByName,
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

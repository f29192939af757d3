//! Kinematics and dynamics of the planar free-flying space manipulator of
//! "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space",
//! Section 4: a spacecraft driven by eight thrusters carrying a three-link revolute arm.
//!
//! Generalised coordinates `q = (x_c, y_c, θ, y1, y2, y3)` (n = 6): the spacecraft's centre
//! of mass `[m]` and attitude `[rad]` in the world frame, and the relative joint angles
//! `[rad]`. Absolute link angles are `φ_i = θ + y1 + … + y_i`. Controls
//! `v = (v1..v8, v9..v11)` (m = 11): thruster forces `[N]` and joint torques `[N·m]`.
//!
//! The crate implements
//! - the equations of motion (1) `M(q) q̈ + C(q, q̇) q̇ = B(q) v + d`,
//! - the extended kinematics (5), (21)–(22) `p = f(q) = (x_e, y_e, φ_3, x_c, y_c, θ)`,
//!   the extended Jacobian `J = ∂f/∂q` and the bias `J̇ q̇`,
//! - the control matrix (25) `B(q)` and the disturbance map (23) `d = J_{e,xy}ᵀ F`,
//! - linear and angular momentum and kinetic energy (for conservation checks),
//! - the joint and end-effector points (for drawing the robot).
//!
//! # Algorithm
//! Closed form, written as a sum over the four rigid bodies: each body's centre-of-mass
//! Jacobian `J_b` (2×6) has, column by column, perpendiculars of the lever arms
//! (`∂r/∂θ = (r − c)^⊥`, `∂r/∂y_j = (r − joint_j)^⊥`), then
//! `M = Σ_b m_b J_bᵀ J_b + I_b j_ω j_ωᵀ` and `C q̇ = Σ_b m_b J_bᵀ (J̇_b q̇)`, where
//! `J̇_b q̇ = −Σ_k φ̇_k² d_k` sums the centripetal terms of the segments `d_k` leading to
//! the body. For a six-coordinate planar chain this is cheaper than a recursive algorithm
//! (no spatial algebra, one `sin_cos` per body), allocation-free and easy to audit; it is
//! checked against Pinocchio's CRBA and RNEA in the tests.
//!
//! # Any robot: [`multibody`]
//!
//! The module [`multibody`] reads any robot from a URDF file — a free-flying, planar or
//! fixed base carrying a tree of revolute, continuous, prismatic and fixed joints — with
//! Pinocchio's conventions and Featherstone's algorithms (forward kinematics, frame
//! Jacobians and `J̇v`, CRBA, RNEA, ABA, momentum, `q ⊕ v`, RKMK-4); it matches Pinocchio
//! 4.1 to 1e-13 and is faster than it (`docs/model.md`). The paper's robot through it
//! equals the closed form of [`Model`] to 1e-12.
//!
//! ```
//! use spacemanip_model::multibody::{self, Data, Model, RootJoint};
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/robots/freeflyer_arm3.urdf");
//! let model = Model::from_urdf_file(path.as_ref(), RootJoint::FreeFlyer).unwrap();
//! let mut data = Data::new(&model);
//! let q = model.neutral();
//! let m = multibody::crba(&model, &mut data, q.as_slice());
//! assert_eq!(m.shape(), (9, 9));
//! assert!((m[(0, 0)] - model.total_mass()).abs() < 1e-12);
//! let ee = model.frame_id("ee").unwrap();
//! multibody::forward_kinematics(&model, &mut data, q.as_slice());
//! let j = multibody::frame_jacobian(&model, &mut data, ee);
//! assert_eq!(j.shape(), (6, 9));
//! ```
//!
//! # A URDF robot under control: [`robot`]
//!
//! [`robot::Robot`] puts a multibody model under the closed loop's [`Plant`] interface:
//! thrusters on its root body, motors on its joints, an extended task declared as a list of
//! positions, orientations, the base pose and joint angles (orientation errors
//! `log(R_dᵀ R)` with exact rates, [`so3`]).
//!
//! # Example: the paper's robot in closed form
//!
//! ```
//! use spacemanip_model::{Model, Params, Vec6};
//! let model = Model::new(Params::default()).unwrap();
//! let q = Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]);
//! let dynamics = model.evaluate(&q, &Vec6::zeros());
//! let qdd = dynamics.acceleration(&spacemanip_model::Vec11::zeros(), &Vec6::zeros()).unwrap();
//! assert!(qdd.norm() < 1e-12);
//! ```

mod allocation;
pub mod bus;
mod error;
pub mod files;
pub mod math;
pub mod multibody;
pub mod names;
mod params;
mod planar;
pub mod plant;
pub mod robot;
pub mod so3;

pub use allocation::PlanarAllocator;
pub use error::Error;
pub use math::{M as NUM_CONTROLS, Mat2x6, Mat6, Mat6x11, N as NUM_COORDS, Vec2, Vec6, Vec11};
pub use params::Params;
pub use planar::{
    ControlMatrix, Dynamics, Model, Momentum, PlanarWorkspace, Points, THRUSTER_PAIRS,
    body_rotation, description as paper_description,
};
pub use plant::{
    Description, Drawing, Force, Input, InputKind, Numbering, Plant, PlantStorage, RankDeficient,
    TaskKinematics, TaskReference, ThrusterMode,
};

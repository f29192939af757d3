//! Any robot's dynamics: a floating-base (or planar, or fixed-base) multibody model read
//! from a URDF file, with Pinocchio's conventions and algorithms from Featherstone's *Rigid
//! Body Dynamics Algorithms* (2008).
//!
//! The model ([`Model`], immutable) and its workspace ([`Data`], preallocated) follow
//! Pinocchio's Model/Data split; the algorithms are free functions over both and allocate
//! nothing. See `docs/model.md` for the conventions, the algorithms with their chapter
//! numbers, and the validation against Pinocchio.
//!
//! ```
//! use spacemanip_model::multibody::{self, Data, Model, RootJoint};
//! let urdf = r#"<robot name="two">
//!   <link name="base"><inertial><mass value="10"/>
//!     <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
//!   <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
//!     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
//!     <limit lower="-2" upper="2" effort="10" velocity="3"/></joint>
//!   <link name="arm"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>
//!     <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
//! </robot>"#;
//! let model = Model::from_urdf_str(urdf, RootJoint::FreeFlyer).unwrap();
//! assert_eq!((model.nq(), model.nv()), (8, 7));
//! let mut data = Data::new(&model);
//! let q = model.neutral();
//! let v = nalgebra::DVector::from_element(7, 0.1);
//! let tau = nalgebra::DVector::zeros(7);
//! // Free flight: the momentum does not change.
//! let ddq = multibody::aba(&model, &mut data, q.as_slice(), v.as_slice(), tau.as_slice()).clone();
//! let rate = multibody::momentum_rate(&model, &mut data, q.as_slice(), v.as_slice(), ddq.as_slice());
//! assert!(rate.linear.norm() < 1e-12 && rate.angular.norm() < 1e-12);
//! let m = multibody::crba(&model, &mut data, q.as_slice());
//! assert!((m[(0, 0)] - 11.0).abs() < 1e-12);
//! ```

mod algorithms;
mod configuration;
mod crba;
mod derivatives;
mod linalg;
mod model;
mod rkmk;
pub mod spatial;
pub mod urdf;

pub use algorithms::{
    aba, body_wrench_to_generalized, center_of_mass, centroidal_momentum, crba, crba_nle,
    forward_kinematics, forward_kinematics_velocity, frame_force_to_generalized, frame_jacobian,
    frame_jacobian_into, frame_jdot_v, frame_placement, frame_velocity, kinetic_energy, momentum,
    momentum_rate, nle, rnea,
};
pub(crate) use configuration::dexp_inv_left;
pub use configuration::{difference, integrate, normalize};
pub use derivatives::{aba_derivatives, frame_acceleration_derivatives, rnea_derivatives};
pub use linalg::{ltdl_factor, ltdl_solve};
pub use model::{Data, Frame, FrameKind, JointAxis, JointInfo, LinkInfo, MAX_NV, Model, RootJoint};
pub use rkmk::integrate_rkmk4;
pub use urdf::Limits;

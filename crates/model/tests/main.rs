//! Integration tests of the model crate against independent references: Pinocchio's CRBA and
//! RNEA on the same model, finite differences, the Christoffel form of `C q̇`, and the
//! conservation laws of free flight.

mod bus;
mod conservation;
mod multibody_checks;
mod multibody_derivatives;
mod multibody_fuzz;
mod multibody_limits;
mod multibody_paper;
mod multibody_physics;
mod multibody_reference;
mod pinocchio;
mod planar_parts;
mod properties;
mod robot;
mod robot_drawing;
mod urdf_messages;

//! Fixed-size linear-algebra aliases used on the hot path (no allocation).

use nalgebra::{SMatrix, SVector};

/// Number of generalised coordinates, `n = 6`: `q = (x_c, y_c, θ, y1, y2, y3)`.
pub const N: usize = 6;
/// Number of controls, `m = 11`: eight thruster forces and three joint torques.
pub const M: usize = 11;

/// A 2-vector (planar position, velocity or force).
pub type Vec2 = SVector<f64, 2>;
/// A vector of generalised coordinates or forces, dimension `n = 6`.
pub type Vec6 = SVector<f64, N>;
/// A control vector, dimension `m = 11`.
pub type Vec11 = SVector<f64, M>;
/// An `n × n` matrix (mass matrix, extended Jacobian).
pub type Mat6 = SMatrix<f64, N, N>;
/// The `n × m` control matrix `B(q)`.
pub type Mat6x11 = SMatrix<f64, N, M>;
/// A `2 × n` point Jacobian.
pub type Mat2x6 = SMatrix<f64, 2, N>;

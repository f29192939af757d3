//! The paper's planar free-flying manipulator (Section 4, Fig. 1): a spacecraft driven by
//! eight thrusters carrying a three-link revolute arm, in closed form.
//!
//! Generalised coordinates `q = (x_c, y_c, θ, y1, y2, y3)` (n = 6), controls
//! `v = (v1..v8, v9..v11)` (m = 11). [`Model::evaluate`] gives `M`, `C q̇`, `p`, `J`, `J̇ q̇`
//! and `B` in one pass (see the crate documentation for the algorithm); the model is a
//! [`crate::Plant`] (`crate::plant` for the trait, this module's `impl` below) whose task is
//! the paper's extended task vector (21)–(22).

use crate::math;
use crate::{Error, Mat6, Mat6x11, Params, Vec2, Vec6, Vec11};
use nalgebra::Matrix3;

/// The perpendicular `(−v_y, v_x)`: `∂(R(φ)r)/∂φ = (R(φ)r)^⊥`.
#[inline]
fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// Everything the closed loop needs from the plant at one state `(q, q̇)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)] // M, J, B are the paper's names.
pub struct Dynamics {
    /// Mass matrix `M(q)` (6×6, symmetric positive definite) `[kg, kg·m, kg·m²]`.
    pub M: Mat6,
    /// Centrifugal and Coriolis forces `C(q, q̇) q̇` (6).
    pub c_qd: Vec6,
    /// Extended task vector `p = f(q)`, eqs (21)–(22): `(x_e, y_e, φ_3, x_c, y_c, θ)`.
    pub p: Vec6,
    /// Extended Jacobian `J(q) = ∂f/∂q` (6×6), eq. (5).
    pub J: Mat6,
    /// `J̇(q, q̇) q̇` (6), the velocity-product part of `p̈`.
    pub jdot_qd: Vec6,
    /// Control matrix `B(q)` (6×11), eq. (25), as a structured operator ([`ControlMatrix`]:
    /// `B v`, `Bᵀ y` and the dense matrix).
    pub B: ControlMatrix,
}

/// The control matrix (25) `B(q) = blockdiag(Rot(θ), I3) · [[B_spacecraft, 0], [0, I3]]`
/// (docs/interpretation.md) at one attitude `θ = q₂`, as an operator.
///
/// Only the attitude and the thruster arm enter, and `B_spacecraft` is a sign pattern, so
/// `B v` and `Bᵀ y` cost a rotation and a few additions (instead of the 66 multiplications
/// of the dense 6×11 product); [`ControlMatrix::matrix`] forms the matrix itself.
///
/// Thruster `i` (0-based) pushes along the body-frame direction `(f_x, f_y)` with torque
/// `±w` about the centre: `0: (−1, 0, +w)`, `1: (0, −1, −w)`, `2: (0, −1, +w)`,
/// `3: (+1, 0, −w)`, `4: (+1, 0, +w)`, `5: (0, +1, −w)`, `6: (0, +1, +w)`,
/// `7: (−1, 0, −w)`; `v9..v11` are the joint torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlMatrix {
    /// `(sin θ, cos θ)` of the spacecraft attitude.
    pub sin_cos: (f64, f64),
    /// Thruster moment arm `w` `[m]`.
    pub thruster_arm: f64,
}

impl ControlMatrix {
    /// The body-frame directions `(f_x, f_y)` of the eight thrusters (the torque sign
    /// alternates `+w, −w, …`), eq. (25).
    const DIRECTIONS: [(f64, f64); 8] = [
        (-1.0, 0.0),
        (0.0, -1.0),
        (0.0, -1.0),
        (1.0, 0.0),
        (1.0, 0.0),
        (0.0, 1.0),
        (0.0, 1.0),
        (-1.0, 0.0),
    ];

    /// The dense matrix `B(q)` (6×11).
    pub fn matrix(&self) -> Mat6x11 {
        let (s, c) = self.sin_cos;
        let w = self.thruster_arm;
        let mut b = Mat6x11::zeros();
        for (j, &(fx, fy)) in Self::DIRECTIONS.iter().enumerate() {
            b[(0, j)] = c * fx - s * fy;
            b[(1, j)] = s * fx + c * fy;
            b[(2, j)] = if j % 2 == 0 { w } else { -w };
        }
        b[(3, 8)] = 1.0;
        b[(4, 9)] = 1.0;
        b[(5, 10)] = 1.0;
        b
    }

    /// `B v`: the generalised force of the inputs `v` `[N, N·m]` — the world-frame
    /// thrust, the torque about the spacecraft centre, and the joint torques.
    #[inline]
    pub fn mul(&self, v: &Vec11) -> Vec6 {
        let (s, c) = self.sin_cos;
        // Body-frame force and torque of the thrusters.
        let fx = (v[3] + v[4]) - (v[0] + v[7]);
        let fy = (v[5] + v[6]) - (v[1] + v[2]);
        let torque =
            self.thruster_arm * ((v[0] + v[2] + v[4] + v[6]) - (v[1] + v[3] + v[5] + v[7]));
        Vec6::new(c * fx - s * fy, s * fx + c * fy, torque, v[8], v[9], v[10])
    }

    /// `Bᵀ y` for a generalised force `y`.
    #[inline]
    pub fn tr_mul(&self, y: &Vec6) -> Vec11 {
        let (s, c) = self.sin_cos;
        // The force rows rotated into the body frame, and the torque row scaled by w.
        let bx = c * y[0] + s * y[1];
        let by = c * y[1] - s * y[0];
        let t = self.thruster_arm * y[2];
        Vec11::from([
            t - bx,
            -by - t,
            t - by,
            bx - t,
            bx + t,
            by - t,
            by + t,
            -bx - t,
            y[3],
            y[4],
            y[5],
        ])
    }
}

impl Dynamics {
    /// The disturbance's generalised force `d = J_{e,xy}ᵀ F`, eq. (23), for a world-frame
    /// force `F` `[N]` on the end-effector.
    #[inline]
    pub fn disturbance(&self, force: &Vec2) -> Vec6 {
        self.J.fixed_rows::<2>(0).tr_mul(force)
    }

    /// Solves (1) for `q̈ = M⁻¹ (B v + d − C q̇)`.
    ///
    /// Returns `None` if the Cholesky factorisation of `M` fails (M not positive definite).
    #[inline]
    pub fn acceleration(&self, v: &Vec11, d: &Vec6) -> Option<Vec6> {
        let rhs = self.B.mul(v) + d - self.c_qd;
        spacemanip_linalg::solve_spd(&self.M, &rhs)
    }
}

/// Planar momentum of the whole system in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Momentum {
    /// Linear momentum `Σ m_b v_b` `[kg·m/s]`.
    pub linear: Vec2,
    /// Angular momentum about the world origin `Σ (r_b × m_b v_b + I_b φ̇_b)` `[kg·m²/s]`.
    pub angular: f64,
}

/// World-frame points of the robot at a configuration `q` `[m]`, for drawing it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Points {
    /// Spacecraft centre `(x_c, y_c)`.
    pub center: Vec2,
    /// The four corners of the spacecraft body (square of half-diagonal = thruster arm),
    /// counter-clockwise starting at the body-frame `(+, +)` corner.
    pub corners: [Vec2; 4],
    /// Joints 1, 2, 3 (joint 1 is the mounting point).
    pub joints: [Vec2; 3],
    /// End-effector (tip of link 3).
    pub end_effector: Vec2,
    /// Centres of mass of links 1, 2, 3.
    pub link_coms: [Vec2; 3],
}

/// The geometry of one configuration, relative to the spacecraft centre (world axes).
struct Geometry {
    /// Absolute angles `(θ, φ1, φ2, φ3)`.
    angles: [f64; 4],
    /// `(sin θ, cos θ)`.
    sin_cos: (f64, f64),
    /// Mount vector `R(θ)(p1, p2)`.
    mount: Vec2,
    /// Link direction unit vectors `u(φ_i)`.
    dirs: [Vec2; 3],
    /// Joints relative to the centre.
    joints: [Vec2; 3],
    /// Link centres of mass relative to the centre.
    coms: [Vec2; 3],
    /// End-effector relative to the centre.
    tip: Vec2,
}

/// The model: validated [`Params`] and the algorithms over them. Immutable; share it freely
/// between threads.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    params: Params,
}

impl Model {
    /// Builds a model after validating `params`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if any parameter is out of range.
    pub fn new(params: Params) -> Result<Self, Error> {
        params.validate()?;
        Ok(Self { params })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The components of the end-effector force (23): `(F1, F2)` in the plane.
    pub const FORCE_DIM: usize = 2;

    fn geometry(&self, q: &Vec6) -> Geometry {
        let p = &self.params;
        let theta = q[2];
        let angles = [
            theta,
            theta + q[3],
            theta + q[3] + q[4],
            theta + q[3] + q[4] + q[5],
        ];
        // The four sines and cosines side by side (one vectorised evaluation).
        let (sin, cos) = math::sin_cos_lanes(angles);
        let (s0, c0) = (sin[0], cos[0]);
        let mount = Vec2::new(
            p.mount[0] * c0 - p.mount[1] * s0,
            p.mount[0] * s0 + p.mount[1] * c0,
        );
        let mut dirs = [Vec2::zeros(); 3];
        for (k, d) in dirs.iter_mut().enumerate() {
            *d = Vec2::new(cos[k + 1], sin[k + 1]);
        }
        let mut joints = [mount; 3];
        for k in 1..3 {
            joints[k] = joints[k - 1] + dirs[k - 1] * p.l[k - 1];
        }
        let tip = joints[2] + dirs[2] * p.l[2];
        let mut coms = [Vec2::zeros(); 3];
        for k in 0..3 {
            coms[k] = joints[k] + dirs[k] * p.lc[k];
        }
        Geometry {
            angles,
            sin_cos: (s0, c0),
            mount,
            dirs,
            joints,
            coms,
            tip,
        }
    }

    /// `J̇ q̇` (2) of a point `r` (relative to the centre) fixed to link `body` (1..=3):
    /// the centripetal accelerations `−φ̇_k² d_k` of the segments leading to it.
    fn point_bias(&self, g: &Geometry, w: &[f64; 4], r: Vec2, body: usize) -> Vec2 {
        let mut a = -g.mount * (w[0] * w[0]);
        for k in 0..2 {
            if k + 1 < body {
                a -= g.dirs[k] * (self.params.l[k] * w[k + 1] * w[k + 1]);
            }
        }
        a - (r - g.joints[body - 1]) * (w[body] * w[body])
    }

    /// Absolute angular rates `(θ̇, φ̇1, φ̇2, φ̇3)` `[rad/s]`.
    fn angular_rates(qd: &Vec6) -> [f64; 4] {
        let w0 = qd[2];
        let w1 = w0 + qd[3];
        let w2 = w1 + qd[4];
        [w0, w1, w2, w2 + qd[5]]
    }

    /// Evaluates `M`, `C q̇`, `p`, `J`, `J̇ q̇` and `B` at `(q, q̇)` in one pass.
    ///
    /// `q` `[m, m, rad, rad, rad, rad]`, `q̇` in the matching rates.
    ///
    /// The body Jacobians are not formed: column `2 + i` of body `k`'s Jacobian is the
    /// perpendicular of a lever arm `a_i` (`a_0 = r − c`, `a_{j+1} = r − joint_j`), and
    /// perpendiculars preserve dot products, so `M_{2+i, 2+l} += m_k a_i·a_l`,
    /// `M_{0, 2+i} += −m_k a_{i,y}`, `M_{1, 2+i} += m_k a_{i,x}`, and the Coriolis column
    /// `(J_bᵀ J̇_b q̇)_{2+i} = a_i × J̇_b q̇`. Only the upper triangle is accumulated; the
    /// lower one is mirrored. The attitude's `sin_cos` is shared with `B(q)`.
    #[allow(non_snake_case)] // M, J, B are the paper's names.
    pub fn evaluate(&self, q: &Vec6, qd: &Vec6) -> Dynamics {
        let mut dy = Dynamics {
            M: Mat6::zeros(),
            c_qd: Vec6::zeros(),
            p: Vec6::zeros(),
            J: Mat6::zeros(),
            jdot_qd: Vec6::zeros(),
            B: ControlMatrix {
                sin_cos: (0.0, 1.0),
                thruster_arm: self.params.thruster_arm,
            },
        };
        self.evaluate_into(q, qd, &mut dy);
        dy
    }

    /// [`Model::evaluate`] written into `out` (a workspace's buffers: no copy of the result).
    #[allow(non_snake_case)] // M, J, B are the paper's names.
    pub fn evaluate_into(&self, q: &Vec6, qd: &Vec6, out: &mut Dynamics) {
        let p = &self.params;
        let g = self.geometry(q);
        let w = Self::angular_rates(qd);
        let cross = |a: Vec2, b: Vec2| a.x * b.y - a.y * b.x;

        // Spacecraft: translational mass on (x_c, y_c), rotational inertia on θ.
        let mut M = Mat6::zeros();
        let m_total = p.m0 + p.m[0] + p.m[1] + p.m[2];
        M[(0, 0)] = m_total;
        M[(1, 1)] = m_total;
        M[(2, 2)] = p.i0;
        let mut c_qd = Vec6::zeros();
        for k in 0..3 {
            let body = k + 1;
            let mk = p.m[k];
            let r = g.coms[k];
            // Lever arms of the columns 2..=2+body. (Every loop here runs over a full
            // constant range with the used part selected by index comparisons, so that the
            // compiler unrolls them and folds the comparisons.)
            let mut arm = [r; 4];
            for j in 0..3 {
                if j < body {
                    arm[j + 1] = r - g.joints[j];
                }
            }
            let bias = self.point_bias(&g, &w, r, body);
            c_qd[0] += mk * bias.x;
            c_qd[1] += mk * bias.y;
            for i in 0..4 {
                if i > body {
                    continue;
                }
                let a = arm[i];
                M[(0, 2 + i)] -= mk * a.y;
                M[(1, 2 + i)] += mk * a.x;
                // Angular Jacobian (0, 0, 1, 1.., 0..): adds I_k on the block [2..=2+body]².
                for l in 0..4 {
                    if i <= l && l <= body {
                        M[(2 + i, 2 + l)] += mk * a.dot(&arm[l]) + p.i[k];
                    }
                }
                c_qd[2 + i] += mk * cross(a, bias);
            }
        }
        for r in 0..6 {
            for c in 0..6 {
                if c < r {
                    M[(r, c)] = M[(c, r)];
                }
            }
        }

        let J = Self::extended_jacobian(&g);
        let bias_e = self.point_bias(&g, &w, g.tip, 3);
        let mut jdot_qd = Vec6::zeros();
        jdot_qd[0] = bias_e.x;
        jdot_qd[1] = bias_e.y;

        let pos = Vec6::new(
            q[0] + g.tip.x,
            q[1] + g.tip.y,
            g.angles[3],
            q[0],
            q[1],
            q[2],
        );
        *out = Dynamics {
            M,
            c_qd,
            p: pos,
            J,
            jdot_qd,
            B: ControlMatrix {
                sin_cos: g.sin_cos,
                thruster_arm: p.thruster_arm,
            },
        };
    }

    /// The thruster block `B_spacecraft` (3×8) of eq. (25) in the body frame: rows are the
    /// body-frame force `(f_x, f_y)` `[N]` and the torque about the centre `[N·m]` per unit
    /// thrust of each thruster.
    pub fn thruster_matrix(&self) -> nalgebra::SMatrix<f64, 3, 8> {
        let w = self.params.thruster_arm;
        nalgebra::SMatrix::<f64, 3, 8>::from_row_slice(&[
            -1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, -1.0, //
            0.0, -1.0, -1.0, 0.0, 0.0, 1.0, 1.0, 0.0, //
            w, -w, w, -w, w, -w, w, -w,
        ])
    }

    /// Control matrix (25), read as
    /// `B(q) = blockdiag(Rot(θ), I3) · [[B_spacecraft, 0_{3×3}], [0_{3×8}, I3]]` (docs/interpretation.md).
    pub fn control_matrix(&self, q: &Vec6) -> Mat6x11 {
        ControlMatrix {
            sin_cos: math::sin_cos(q[2]),
            thruster_arm: self.params.thruster_arm,
        }
        .matrix()
    }

    /// Extended forward kinematics `p = f(q)`, eqs (21)–(22).
    pub fn forward_kinematics(&self, q: &Vec6) -> Vec6 {
        let g = self.geometry(q);
        Vec6::new(
            q[0] + g.tip.x,
            q[1] + g.tip.y,
            g.angles[3],
            q[0],
            q[1],
            q[2],
        )
    }

    /// Extended Jacobian `J(q) = ∂f/∂q`, eq. (5).
    ///
    /// Only the geometry and `J` are computed (no `M`, `C q̇`, `B`): the integrators check
    /// `Ĵ` at every accepted step.
    #[allow(non_snake_case)] // J is the paper's name.
    pub fn jacobian(&self, q: &Vec6) -> Mat6 {
        Self::extended_jacobian(&self.geometry(q))
    }

    /// `J(q)` from the geometry: the end-effector rows `(tip − c)^⊥`, `(tip − joint_j)^⊥`,
    /// `φ_3 = θ + y1 + y2 + y3`, and the spacecraft rows (identity on `x_c, y_c, θ`).
    #[allow(non_snake_case)] // J is the paper's name.
    fn extended_jacobian(g: &Geometry) -> Mat6 {
        let mut J = Mat6::zeros();
        J[(0, 0)] = 1.0;
        J[(1, 1)] = 1.0;
        let mut arm = |a: Vec2, col: usize| {
            J[(0, col)] = -a.y;
            J[(1, col)] = a.x;
        };
        arm(g.tip, 2);
        for j in 0..3 {
            arm(g.tip - g.joints[j], 3 + j);
        }
        for c in 2..6 {
            J[(2, c)] = 1.0;
        }
        J[(3, 0)] = 1.0;
        J[(4, 1)] = 1.0;
        J[(5, 2)] = 1.0;
        J
    }

    /// The world-frame points of the robot at `q`.
    pub fn points(&self, q: &Vec6) -> Points {
        let g = self.geometry(q);
        let center = Vec2::new(q[0], q[1]);
        let (s, c) = math::sin_cos(q[2]);
        let h = self.params.thruster_arm / std::f64::consts::SQRT_2;
        let body = |x: f64, y: f64| center + Vec2::new(c * x - s * y, s * x + c * y);
        Points {
            center,
            corners: [body(h, h), body(-h, h), body(-h, -h), body(h, -h)],
            joints: g.joints.map(|j| center + j),
            end_effector: center + g.tip,
            link_coms: g.coms.map(|j| center + j),
        }
    }

    /// World-frame velocities of the link centres of mass, computed from the segment rates
    /// (independently of the Jacobians): `v = v_c + Σ_k φ̇_k d_k^⊥`.
    fn com_velocities(&self, g: &Geometry, qd: &Vec6) -> [Vec2; 3] {
        let w = Self::angular_rates(qd);
        let vc = Vec2::new(qd[0], qd[1]);
        let mut base = vc + perp(g.mount) * w[0];
        let mut out = [Vec2::zeros(); 3];
        for k in 0..3 {
            out[k] = base + perp(g.dirs[k]) * (self.params.lc[k] * w[k + 1]);
            base += perp(g.dirs[k]) * (self.params.l[k] * w[k + 1]);
        }
        out
    }

    /// Total linear and angular momentum at `(q, q̇)`, from the body velocities directly
    /// (not from `M`), so that conservation checks are independent of the mass matrix.
    pub fn momentum(&self, q: &Vec6, qd: &Vec6) -> Momentum {
        let p = &self.params;
        let g = self.geometry(q);
        let w = Self::angular_rates(qd);
        let center = Vec2::new(q[0], q[1]);
        let vc = Vec2::new(qd[0], qd[1]);
        let vel = self.com_velocities(&g, qd);
        let cross = |r: Vec2, v: Vec2| r.x * v.y - r.y * v.x;
        let mut linear = vc * p.m0;
        let mut angular = p.m0 * cross(center, vc) + p.i0 * w[0];
        for k in 0..3 {
            linear += vel[k] * p.m[k];
            angular += p.m[k] * cross(center + g.coms[k], vel[k]) + p.i[k] * w[k + 1];
        }
        Momentum { linear, angular }
    }

    /// Kinetic energy `Σ ½ m_b |v_b|² + ½ I_b φ̇_b²` `[J]`, from the body velocities.
    pub fn kinetic_energy(&self, q: &Vec6, qd: &Vec6) -> f64 {
        let p = &self.params;
        let g = self.geometry(q);
        let w = Self::angular_rates(qd);
        let vc = Vec2::new(qd[0], qd[1]);
        let vel = self.com_velocities(&g, qd);
        let mut ke = 0.5 * (p.m0 * vc.norm_squared() + p.i0 * w[0] * w[0]);
        for k in 0..3 {
            ke += 0.5 * (p.m[k] * vel[k].norm_squared() + p.i[k] * w[k + 1] * w[k + 1]);
        }
        ke
    }
}

/// Rotation of the body-frame thruster wrench into the world frame (the `Tr(θ)` of eq. 25).
pub fn body_rotation(theta: f64) -> Matrix3<f64> {
    let (s, c) = math::sin_cos(theta);
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The eight thruster columns of `B_spacecraft` form four opposite pairs `(i, j)` with
/// `b_i = −b_j` (0-based): a push-only thruster pair can produce either sign of its force.
pub const THRUSTER_PAIRS: [(usize, usize); 4] = [(0, 3), (1, 6), (2, 5), (4, 7)];

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out `B(q)` equals the product form of eq. (25) as docs/interpretation.md reads it.
    #[test]
    fn control_matrix_equals_the_block_product_of_eq_25() {
        let model = Model::new(Params::default()).unwrap();
        for theta in [-2.5, -0.3, 0.0, 1.1, 3.0] {
            let q = Vec6::new(0.1, -0.2, theta, 0.3, -0.4, 0.5);
            let mut want = Mat6x11::zeros();
            want.fixed_view_mut::<3, 8>(0, 0)
                .copy_from(&(body_rotation(theta) * model.thruster_matrix()));
            want.fixed_view_mut::<3, 3>(3, 8)
                .copy_from(&Matrix3::identity());
            assert!((model.control_matrix(&q) - want).amax() < 1e-15);
            let b = model.evaluate(&q, &Vec6::zeros()).B;
            assert_eq!(b.matrix(), model.control_matrix(&q));
            // The structured products equal the dense ones.
            let v = Vec11::from_fn(|i, _| (i as f64 * 0.77).sin() + 0.1 * i as f64);
            let y = Vec6::from_fn(|i, _| (i as f64 * 1.3).cos() - 0.2);
            assert!((b.mul(&v) - want * v).amax() < 1e-14);
            assert!((b.tr_mul(&y) - want.transpose() * y).amax() < 1e-14);
        }
    }
}

/// `‖Aᵀ‖₂` of the 2×6 end-effector Jacobian `A`, rows 0–1 of `j`: `√λ_max(A Aᵀ)`, in
/// closed form (the Gram entries summed in column order, as the matrix product would).
#[inline]
fn spectral_norm_2x6(j: &Mat6) -> f64 {
    let (mut g00, mut g01, mut g11) = (0.0, 0.0, 0.0);
    for c in 0..6 {
        let (a0, a1) = (j[(0, c)], j[(1, c)]);
        g00 += a0 * a0;
        g01 += a0 * a1;
        g11 += a1 * a1;
    }
    let (half_tr, half_diff) = (0.5 * (g00 + g11), 0.5 * (g00 - g11));
    // No overflow at these magnitudes, so `sqrt` rather than the slower `hypot`.
    (half_tr + (half_diff * half_diff + g01 * g01).sqrt()).sqrt()
}

/// The paper's robot evaluated at one state ([`crate::Plant::evaluate`]): its dynamics and
/// the task error against the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarWorkspace {
    /// `M`, `C q̇`, `p`, `J`, `J̇ q̇`, `B` ([`Model::evaluate`]).
    pub dynamics: Dynamics,
    /// Task error `e = f(q) − p_d(t)`.
    pub e: Vec6,
    /// Its rate `ė = J q̇ − ṗ_d(t)`.
    pub e_dot: Vec6,
}

type C6 = nalgebra::Const<6>;
type C11 = nalgebra::Const<11>;

/// The paper's robot as a plant: the extended task (21)–(22) `p = (x_e, y_e, φ_3, x_c, y_c, θ)`,
/// the thrusters' post-processing of [`Params::thrusters`], the end-effector force (23), and
/// the structured allocation of [`crate::PlanarAllocator`].
/// The paper's robot as its runs name it ([`crate::Plant::describe`]): the task `(x_e, y_e,
/// φ_3, x_c, y_c, θ)` of (3), the velocity `(ẋ_c, ẏ_c, θ̇, q̇_1, q̇_2, q̇_3)`, the thrusters
/// 1–8 of (25) `[N]` and the joint motors 1–3 `[N m]`, none limited, numbered as the paper
/// numbers them. It does not depend on the parameters.
pub fn description() -> crate::Description {
    use crate::{Input, InputKind};
    let input = |kind, k: usize, unit| Input {
        name: k.to_string(),
        kind,
        unit,
        limit: None,
    };
    crate::Description {
        nq: 6,
        task: ["x_e", "y_e", "φ_3", "x_c", "y_c", "θ"]
            .map(String::from)
            .to_vec(),
        velocity: ["x_c", "y_c", "θ", "joint 1", "joint 2", "joint 3"]
            .map(String::from)
            .to_vec(),
        inputs: (1..=8)
            .map(|k| input(InputKind::Thruster, k, "N"))
            .chain((1..=3).map(|k| input(InputKind::Motor, k, "N m")))
            .collect(),
        joint_limits: Vec::new(),
        force_dim: 2,
        numbering: crate::Numbering::Paper,
    }
}

impl crate::Plant for Model {
    type Nq = C6;
    type Nv = C6;
    type Nu = C11;
    type Workspace = PlanarWorkspace;
    type Allocator = crate::PlanarAllocator;

    fn nq(&self) -> C6 {
        C6 {}
    }

    fn nv(&self) -> C6 {
        C6 {}
    }

    fn nu(&self) -> C11 {
        C11 {}
    }

    fn workspace(&self) -> PlanarWorkspace {
        PlanarWorkspace {
            dynamics: self.evaluate(&Vec6::zeros(), &Vec6::zeros()),
            e: Vec6::zeros(),
            e_dot: Vec6::zeros(),
        }
    }

    fn force_dim(&self) -> usize {
        Self::FORCE_DIM
    }

    fn is_euclidean(&self) -> bool {
        true
    }

    fn retract(&self, base: &Vec6, delta: &Vec6) -> Vec6 {
        base + delta
    }

    fn chart_rate(&self, _delta: &Vec6, v: &Vec6) -> Vec6 {
        *v
    }

    #[inline]
    fn evaluate(
        &self,
        q: &Vec6,
        v: &Vec6,
        reference: &crate::TaskReference<C6>,
        ws: &mut PlanarWorkspace,
    ) {
        self.evaluate_into(q, v, &mut ws.dynamics);
        let dy = &ws.dynamics;
        ws.e = dy.p - reference.p;
        ws.e_dot = dy.J * v - reference.p_dot;
    }

    #[inline]
    fn mass_matrix<'w>(&self, ws: &'w PlanarWorkspace) -> &'w Mat6 {
        &ws.dynamics.M
    }

    #[inline]
    fn nle<'w>(&self, ws: &'w PlanarWorkspace) -> &'w Vec6 {
        &ws.dynamics.c_qd
    }

    #[inline]
    fn task<'w>(&self, ws: &'w PlanarWorkspace) -> crate::TaskKinematics<'w, C6> {
        crate::TaskKinematics {
            p: &ws.dynamics.p,
            e: &ws.e,
            e_dot: &ws.e_dot,
            jacobian: &ws.dynamics.J,
            bias: &ws.dynamics.jdot_qd,
            reference_acceleration: None,
            time_rates: None,
        }
    }

    #[inline]
    fn solve_mass(&self, ws: &PlanarWorkspace, rhs: &Vec6) -> Option<Vec6> {
        spacemanip_linalg::solve_spd(&ws.dynamics.M, rhs)
    }

    #[inline]
    fn actuate(&self, ws: &PlanarWorkspace, u: &Vec11) -> Vec6 {
        ws.dynamics.B.mul(u)
    }

    #[inline]
    fn actuate_transpose(&self, ws: &PlanarWorkspace, y: &Vec6) -> Vec11 {
        ws.dynamics.B.tr_mul(y)
    }

    fn actuation_matrix(&self, ws: &PlanarWorkspace) -> Mat6x11 {
        ws.dynamics.B.matrix()
    }

    #[inline]
    fn disturbance(&self, ws: &PlanarWorkspace, force: &crate::Force) -> Vec6 {
        ws.dynamics.disturbance(&Vec2::new(force[0], force[1]))
    }

    #[inline]
    fn disturbance_gain(&self, ws: &PlanarWorkspace) -> f64 {
        spectral_norm_2x6(&ws.dynamics.J)
    }

    fn structured_allocator(&self, db: &Mat6x11, rank_tol: f64) -> Option<crate::PlanarAllocator> {
        Some(crate::PlanarAllocator::new(self, db, rank_tol))
    }

    #[inline]
    fn allocate(
        &self,
        allocator: &crate::PlanarAllocator,
        ws: &PlanarWorkspace,
        y: &Vec6,
    ) -> Result<Vec11, crate::RankDeficient> {
        allocator.allocate(&ws.dynamics.B, y)
    }

    #[inline]
    fn apply_actuators(&self, u: &Vec11) -> Vec11 {
        let mut v = *u;
        for vi in v.iter_mut().take(8) {
            *vi = self.params.thrusters.apply(*vi);
        }
        v
    }

    fn actuator_slope(&self, u: &Vec11, du: &Vec11) -> Vec11 {
        let mut d = *du;
        if self.params.thrusters == crate::ThrusterMode::ClipAndDouble {
            for i in 0..8 {
                d[i] *= self.params.thrusters.slope(u[i]);
            }
        }
        d
    }

    fn describe(&self) -> crate::Description {
        description()
    }

    fn drawing(&self, q: &Vec6) -> crate::Drawing {
        let pts = self.points(q);
        let at = |p: Vec2| [p.x, p.y, 0.0];
        let (s, c) = math::sin_cos(q[2]);
        let h = self.params.thruster_arm / std::f64::consts::SQRT_2;
        let b = self.thruster_matrix();
        // Thruster k sits at the corner its column's torque and outward flame imply (two per
        // corner, counter-clockwise from (+, +): crates/report/src/robot.rs), pushing along its
        // body-frame direction.
        let thrusters = (0..8)
            .map(|k| {
                let corner = pts.corners[k / 2];
                let (fx, fy) = (b[(0, k)], b[(1, k)]);
                (at(corner), [c * fx - s * fy, s * fx + c * fy, 0.0])
            })
            .collect();
        let mut chain = vec![at(pts.joints[0]), at(pts.joints[1]), at(pts.joints[2])];
        chain.push(at(pts.end_effector));
        crate::Drawing {
            base_center: at(pts.center),
            base_rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            base_half_extents: [h, h, 0.5 * h],
            segments: std::iter::once((at(pts.center), chain[0]))
                .chain(chain.windows(2).map(|w| (w[0], w[1])))
                .collect(),
            joints: pts.joints.iter().map(|&j| at(j)).collect(),
            end_effectors: vec![at(pts.end_effector)],
            thrusters,
        }
    }
}

//! Fixed-size spatial algebra (Featherstone, *Rigid Body Dynamics Algorithms*, Ch. 2), in
//! Pinocchio's layout: a spatial vector is a pair of 3-vectors, **linear first, then
//! angular** (Featherstone writes angular first; the algebra is the same).
//!
//! - [`Motion`] `(v, ω)`: a velocity or acceleration; `v` is the velocity of the body point
//!   that coincides with the origin of the frame the vector is expressed in `[m/s]`, `ω` the
//!   angular velocity `[rad/s]`.
//! - [`Force`] `(f, n)`: a wrench; `f` the force `[N]`, `n` the moment about that origin
//!   `[N·m]`.
//! - [`Placement`] `(R, p)`: a rigid transform (an element of SE(3)) taking coordinates of a
//!   child frame to its parent, `x_parent = R x_child + p` (Pinocchio's `SE3`, Featherstone's
//!   `X` of §2.8 for motions and `X*` for forces).
//! - [`Inertia`]: a body's mass, centre of mass and rotational inertia about the centre of
//!   mass, in its own frame (§2.13); [`WorldInertia`]: the same about the world origin in
//!   ten numbers (mass, first moment, rotational inertia about the origin), closed under
//!   addition, which is what composite inertias need (§6.2).
//! - [`ArticulatedInertia`]: a symmetric 6 × 6 articulated-body inertia (§7.2).
//!
//! All of it is `Copy` and lives on the stack.

use nalgebra::{Matrix3, SMatrix, Vector3};

/// A rotation matrix `R` (orthonormal, det +1): columns are the child axes in the parent.
pub type Rotation = Matrix3<f64>;
/// A 3-vector: a position `[m]`, a linear or angular velocity, a force or a moment.
pub type Vec3 = Vector3<f64>;
/// A 6 × 6 spatial matrix, rows and columns `(linear; angular)`.
pub type SpatialMatrix = SMatrix<f64, 6, 6>;

/// The cross-product matrix `[a]×` (`[a]× b = a × b`).
#[inline]
pub fn skew(a: &Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A spatial motion vector `(linear, angular)` (Featherstone §2.2, Pinocchio `Motion`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Linear part: velocity of the point at the frame's origin `[m/s]` (or its rate).
    pub linear: Vec3,
    /// Angular velocity `[rad/s]` (or its rate).
    pub angular: Vec3,
}

/// A spatial force vector `(linear, angular)` (Featherstone §2.3, Pinocchio `Force`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Force `[N]`.
    pub linear: Vec3,
    /// Moment about the frame's origin `[N·m]`.
    pub angular: Vec3,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Motion = Motion {
        linear: Vec3::new(0.0, 0.0, 0.0),
        angular: Vec3::new(0.0, 0.0, 0.0),
    };

    /// `(linear, angular)`.
    #[inline]
    pub fn new(linear: Vec3, angular: Vec3) -> Self {
        Self { linear, angular }
    }

    /// From six numbers `(v_x, v_y, v_z, ω_x, ω_y, ω_z)`.
    #[inline]
    pub fn from_slice(s: &[f64]) -> Self {
        Self {
            linear: Vec3::new(s[0], s[1], s[2]),
            angular: Vec3::new(s[3], s[4], s[5]),
        }
    }

    /// The motion cross product `self × m` (Featherstone §2.9, `crm`).
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// The force cross product `self ×* f` (Featherstone §2.9, `crf`).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// The scalar product with a force: power `[W]`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }

    /// `self · k`.
    #[inline]
    pub fn scale(&self, k: f64) -> Motion {
        Motion {
            linear: self.linear * k,
            angular: self.angular * k,
        }
    }

    /// The same motion expressed about another origin `p` (same axes): the velocity of the
    /// point `p` is `v + ω × p`.
    #[inline]
    pub fn at_point(&self, p: &Vec3) -> Vec3 {
        self.linear + self.angular.cross(p)
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::AddAssign for Motion {
    #[inline]
    fn add_assign(&mut self, o: Motion) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Motion {
    type Output = Motion;
    #[inline]
    fn sub(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

impl Force {
    /// The zero force.
    pub const ZERO: Force = Force {
        linear: Vec3::new(0.0, 0.0, 0.0),
        angular: Vec3::new(0.0, 0.0, 0.0),
    };

    /// `(linear, angular)`.
    #[inline]
    pub fn new(linear: Vec3, angular: Vec3) -> Self {
        Self { linear, angular }
    }

    /// `self · k`.
    #[inline]
    pub fn scale(&self, k: f64) -> Force {
        Force {
            linear: self.linear * k,
            angular: self.angular * k,
        }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    #[inline]
    fn sub(self, o: Force) -> Force {
        Force {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

/// A rigid transform `(R, p)` from a child frame to its parent: `x_parent = R x_child + p`
/// (Pinocchio `SE3`; Featherstone §2.8 writes the inverse, `X` from parent to child).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation: the child's axes in the parent's coordinates.
    pub rotation: Rotation,
    /// Position of the child's origin in the parent's coordinates `[m]`.
    pub translation: Vec3,
}

impl Default for Placement {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Placement {
    /// The identity.
    pub const IDENTITY: Placement = Placement {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vec3::new(0.0, 0.0, 0.0),
    };

    /// `(R, p)`.
    #[inline]
    pub fn new(rotation: Rotation, translation: Vec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// URDF's `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes X, Y, Z).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: rotation_rpy(rpy),
            translation: Vec3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// The composition `self · b` (first `b`, then `self`).
    #[inline]
    pub fn compose(&self, b: &Placement) -> Placement {
        Placement {
            rotation: self.rotation * b.rotation,
            translation: self.rotation * b.translation + self.translation,
        }
    }

    /// The inverse `(Rᵀ, −Rᵀ p)`.
    #[inline]
    pub fn inverse(&self) -> Placement {
        let rt = self.rotation.transpose();
        Placement {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// A point from child to parent coordinates, `R x + p`.
    #[inline]
    pub fn act_point(&self, x: &Vec3) -> Vec3 {
        self.rotation * x + self.translation
    }

    /// A motion from child to parent coordinates (Featherstone's `X⁻¹ m`):
    /// `(R v + p × R ω, R ω)`.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let w = self.rotation * m.angular;
        Motion {
            linear: self.rotation * m.linear + self.translation.cross(&w),
            angular: w,
        }
    }

    /// A motion from parent to child coordinates: `(Rᵀ (v − p × ω), Rᵀ ω)`.
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
            angular: rt * m.angular,
        }
    }

    /// A force from child to parent coordinates (Featherstone's `X*`): `(R f, R n + p × R f)`.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rotation * f.linear;
        Force {
            linear: lin,
            angular: self.rotation * f.angular + self.translation.cross(&lin),
        }
    }

    /// A force from parent to child coordinates: `(Rᵀ f, Rᵀ (n − p × f))`.
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force {
            linear: rt * f.linear,
            angular: rt * (f.angular - self.translation.cross(&f.linear)),
        }
    }
}

/// `R = Rz(y) Ry(p) Rx(r)` for URDF's `rpy = (r, p, y)` `[rad]`.
pub fn rotation_rpy(rpy: [f64; 3]) -> Rotation {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` `[rad]` about the unit `axis` (Rodrigues' formula), from its
/// `(sin, cos)`.
#[inline]
pub fn rotation_about(axis: &Vec3, sin: f64, cos: f64) -> Rotation {
    let k = skew(axis);
    Matrix3::identity() * cos + k * sin + axis * axis.transpose() * (1.0 - cos)
}

/// The eigenvalues of a symmetric 3 × 3 matrix, ascending, in closed form (Smith 1961:
/// the trigonometric solution of the characteristic cubic). No iteration: non-finite input
/// gives NaN, never a hang.
pub fn symmetric_eigenvalues3(a: &Matrix3<f64>) -> [f64; 3] {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let mut e = if p1 == 0.0 {
        [a[(0, 0)], a[(1, 1)], a[(2, 2)]]
    } else {
        let q = a.trace() / 3.0;
        let p2 =
            (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = (a - Matrix3::identity() * q) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let e1 = q + 2.0 * p * phi.cos();
        let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [e3, 3.0 * q - e1 - e3, e1]
    };
    e.sort_by(f64::total_cmp);
    e
}

/// A rigid body's inertia in its own frame (Featherstone §2.13, Pinocchio `Inertia`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass `[kg]`.
    pub mass: f64,
    /// Centre of mass in the body frame `[m]`.
    pub com: Vec3,
    /// Rotational inertia about the centre of mass, body axes `[kg·m²]` (symmetric).
    pub rotational: Matrix3<f64>,
}

impl Inertia {
    /// No mass, no inertia.
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        com: Vec3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// The inertia with its mass scaled by `mass_factor` and its rotational inertia about
    /// the centre of mass by `inertia_factor` (the centre of mass kept): a controller's
    /// model of a body whose URDF values are uncertain.
    pub fn scaled(&self, mass_factor: f64, inertia_factor: f64) -> Inertia {
        Inertia {
            mass: self.mass * mass_factor,
            com: self.com,
            rotational: self.rotational * inertia_factor,
        }
    }

    /// The same body seen from a parent frame, with `placement` the body frame in the
    /// parent: centre `R c + p`, rotational inertia `R I Rᵀ`.
    pub fn transformed(&self, placement: &Placement) -> Inertia {
        let r = placement.rotation;
        Inertia {
            mass: self.mass,
            com: placement.act_point(&self.com),
            rotational: r * self.rotational * r.transpose(),
        }
    }

    /// The inertia of two bodies rigidly joined, both expressed in the same frame (parallel
    /// axis theorem; Featherstone §2.13).
    pub fn merged(&self, other: &Inertia) -> Inertia {
        let m = self.mass + other.mass;
        if !(m > 0.0) {
            return Inertia {
                mass: 0.0,
                com: Vec3::zeros(),
                rotational: self.rotational + other.rotational,
            };
        }
        let c = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |i: &Inertia| {
            let d = i.com - c;
            i.rotational + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia {
            mass: m,
            com: c,
            rotational: shift(self) + shift(other),
        }
    }

    /// The inertia in world form, for a body whose frame is at `placement` in the world.
    #[inline(always)]
    pub fn to_world(&self, placement: &Placement) -> WorldInertia {
        let r = &placement.rotation;
        let c = placement.act_point(&self.com);
        let h = c * self.mass;
        // I_O = R I_c Rᵀ + m [c]×ᵀ [c]× = R I_c Rᵀ + m (|c|² 1 − c cᵀ); the symmetric
        // product from its six distinct entries.
        let a = r * self.rotational;
        let dot = |i: usize, j: usize| {
            a[(i, 0)] * r[(j, 0)] + a[(i, 1)] * r[(j, 1)] + a[(i, 2)] * r[(j, 2)]
        };
        let (xx, yy, zz) = (dot(0, 0), dot(1, 1), dot(2, 2));
        let (xy, xz, yz) = (dot(0, 1), dot(0, 2), dot(1, 2));
        let m = self.mass;
        let (cx, cy, cz) = (c.x, c.y, c.z);
        let io = Matrix3::new(
            xx + m * (cy * cy + cz * cz),
            xy - h.x * cy,
            xz - h.x * cz,
            xy - h.x * cy,
            yy + m * (cx * cx + cz * cz),
            yz - h.y * cz,
            xz - h.x * cz,
            yz - h.y * cz,
            zz + m * (cx * cx + cy * cy),
        );
        WorldInertia {
            mass: self.mass,
            first_moment: h,
            rotational: io,
        }
    }

    /// The inertia about the body frame's origin, in its axes, in ten numbers: `(m, m c,
    /// I_c + m (|c|² 1 − c cᵀ))` (Featherstone §2.13, eq. 2.63).
    #[inline(always)]
    pub fn about_origin(&self) -> WorldInertia {
        let m = self.mass;
        let c = self.com;
        let h = c * m;
        let i = &self.rotational;
        WorldInertia {
            mass: m,
            first_moment: h,
            rotational: Matrix3::new(
                i[(0, 0)] + h.y * c.y + h.z * c.z,
                i[(0, 1)] - h.x * c.y,
                i[(0, 2)] - h.x * c.z,
                i[(1, 0)] - h.y * c.x,
                i[(1, 1)] + h.x * c.x + h.z * c.z,
                i[(1, 2)] - h.y * c.z,
                i[(2, 0)] - h.z * c.x,
                i[(2, 1)] - h.z * c.y,
                i[(2, 2)] + h.x * c.x + h.y * c.y,
            ),
        }
    }

    /// The momentum `I m` of the body moving with `m` (both in the body frame).
    #[inline]
    pub fn mul(&self, m: &Motion) -> Force {
        // Linear momentum m (v + ω × c); angular about the origin c × p + I_c ω.
        let vc = m.linear + m.angular.cross(&self.com);
        let p = vc * self.mass;
        Force {
            linear: p,
            angular: self.com.cross(&p) + self.rotational * m.angular,
        }
    }
}

/// A body (or composite) inertia about the world origin, world axes, in ten numbers:
/// mass `m`, first moment `h = m c`, rotational inertia about the origin `I_O`
/// (Featherstone §2.13, with the origin as the reference point). The spatial matrix is
/// `[[m 1, −[h]×], [[h]×, I_O]]` in Pinocchio's `(linear; angular)` order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldInertia {
    /// Mass `[kg]`.
    pub mass: f64,
    /// First moment `m c` `[kg·m]`.
    pub first_moment: Vec3,
    /// Rotational inertia about the world origin `[kg·m²]`.
    pub rotational: Matrix3<f64>,
}

impl WorldInertia {
    /// No mass.
    pub const ZERO: WorldInertia = WorldInertia {
        mass: 0.0,
        first_moment: Vec3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// `I m`: the momentum of a body moving with `m` (world frame, about the origin).
    #[inline(always)]
    pub fn mul(&self, m: &Motion) -> Force {
        Force {
            linear: m.linear * self.mass - self.first_moment.cross(&m.angular),
            angular: self.first_moment.cross(&m.linear) + self.rotational * m.angular,
        }
    }

    /// The same inertia expressed in a parent frame, with `placement` the frame it is
    /// expressed in (the child) as seen from the parent (Featherstone's `X*ᵀ I X` of eq.
    /// 2.66 on the ten numbers; Pinocchio's `SE3::act(Inertia)`): rotated by `R`, then
    /// [`WorldInertia::translated`] by `t`.
    #[inline(always)]
    pub fn act(&self, placement: &Placement) -> WorldInertia {
        let r = &placement.rotation;
        // R I Rᵀ from its six distinct entries.
        let a = r * self.rotational;
        let dot = |i: usize, j: usize| {
            a[(i, 0)] * r[(j, 0)] + a[(i, 1)] * r[(j, 1)] + a[(i, 2)] * r[(j, 2)]
        };
        let (xx, yy, zz) = (dot(0, 0), dot(1, 1), dot(2, 2));
        let (xy, xz, yz) = (dot(0, 1), dot(0, 2), dot(1, 2));
        WorldInertia {
            mass: self.mass,
            first_moment: r * self.first_moment,
            rotational: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
        .translated(&placement.translation)
    }

    /// The same inertia about the origin of a frame translated by `−t` (the frame it is
    /// expressed in sits at `t`, same axes): `h_P = h + m t`, `I_P = I + 2 (t·h) 1 − (t hᵀ +
    /// h tᵀ) + m (|t|² 1 − t tᵀ)` (the parallel-axis theorem, Featherstone eq. 2.63).
    #[inline(always)]
    pub fn translated(&self, t: &Vec3) -> WorldInertia {
        let m = self.mass;
        let h = self.first_moment;
        let hp = h + t * m;
        // Diagonal: t_y (2 h_y + m t_y) + t_z (2 h_z + m t_z) for xx, and so on; off the
        // diagonal: −t_x (h_y + m t_y) − t_y h_x for xy, and so on.
        let g = h + hp;
        let i = &self.rotational;
        let xx = i[(0, 0)] + t.y * g.y + t.z * g.z;
        let yy = i[(1, 1)] + t.x * g.x + t.z * g.z;
        let zz = i[(2, 2)] + t.x * g.x + t.y * g.y;
        let xy = i[(0, 1)] - t.x * hp.y - t.y * h.x;
        let xz = i[(0, 2)] - t.x * hp.z - t.z * h.x;
        let yz = i[(1, 2)] - t.y * hp.z - t.z * h.y;
        WorldInertia {
            mass: m,
            first_moment: hp,
            rotational: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }

    /// The spatial matrix `[[m 1, −[h]×], [[h]×, I_O]]`.
    #[inline]
    pub fn matrix(&self) -> SpatialMatrix {
        let mut out = SpatialMatrix::zeros();
        let h = skew(&self.first_moment);
        for i in 0..3 {
            out[(i, i)] = self.mass;
        }
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-h));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&h);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotational);
        out
    }

    /// The same inertia expressed in a frame at `placement` (in the world): mass, first
    /// moment and rotational inertia about that frame's origin, in its axes.
    #[inline]
    pub fn to_local(&self, placement: &Placement) -> WorldInertia {
        // About the new origin p: I_p = I_O − m ([c]×ᵀ[c]× − [c−p]×ᵀ[c−p]×)
        //                             = I_O + (p hᵀ + h pᵀ − 2 (p·h) 1) + m (|p|² 1 − p pᵀ).
        let p = placement.translation;
        let h = self.first_moment;
        let m = self.mass;
        let ph = p.dot(&h);
        let i_p = self.rotational + p * h.transpose() + h * p.transpose()
            - Matrix3::identity() * (2.0 * ph)
            + (Matrix3::identity() * p.norm_squared() - p * p.transpose()) * m;
        let rt = placement.rotation.transpose();
        WorldInertia {
            mass: m,
            first_moment: rt * (h - p * m),
            rotational: rt * i_p * placement.rotation,
        }
    }
}

impl std::ops::AddAssign for WorldInertia {
    #[inline]
    fn add_assign(&mut self, o: WorldInertia) {
        self.mass += o.mass;
        self.first_moment += o.first_moment;
        self.rotational += o.rotational;
    }
}

/// A symmetric 6 × 6 articulated-body inertia (Featherstone §7.2), `(linear; angular)`.
pub type ArticulatedInertia = SpatialMatrix;

/// `A m` for a spatial matrix and a motion, giving a force.
#[inline]
pub fn spatial_mul(a: &SpatialMatrix, m: &Motion) -> Force {
    let x = nalgebra::Vector6::new(
        m.linear.x,
        m.linear.y,
        m.linear.z,
        m.angular.x,
        m.angular.y,
        m.angular.z,
    );
    let y = a * x;
    Force {
        linear: Vec3::new(y[0], y[1], y[2]),
        angular: Vec3::new(y[3], y[4], y[5]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_placement() -> Placement {
        Placement::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.7, 1.1])
    }

    /// The closed form against nalgebra's iterative symmetric eigensolver, on matrices with
    /// distinct, repeated and diagonal spectra. A repeated pair comes out to `√ε` of the
    /// spread only (the `acos` of the cubic's discriminant near ±1: 1.0e-8 of it on
    /// `(−3, ½, ½)`), a distinct spectrum to rounding.
    #[test]
    fn symmetric_eigenvalues3_are_nalgebras() {
        let r = rotation_rpy([0.4, -0.7, 1.1]);
        for (spectrum, tol) in [
            ([1.0, 2.0, 5.0], 1e-14),
            ([1e-3, 1.0, 1e3], 1e-14),
            ([-3.0, 0.5, 0.5], 3e-8),
            ([2.0, 2.0, 7.0], 3e-8),
        ] {
            let a = r * Matrix3::from_diagonal(&Vec3::from(spectrum)) * r.transpose();
            let a = (a + a.transpose()) * 0.5;
            let mut want: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
            want.sort_by(f64::total_cmp);
            let got = symmetric_eigenvalues3(&a);
            let spread = spectrum[2] - spectrum[0];
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < tol * spread,
                    "{got:?} vs {want:?}"
                );
            }
        }
        let diagonal = Matrix3::from_diagonal(&Vec3::new(3.0, -1.0, 2.0));
        assert_eq!(symmetric_eigenvalues3(&diagonal), [-1.0, 2.0, 3.0]);
    }

    #[test]
    fn rpy_is_rz_ry_rx_and_orthonormal() {
        let rpy = [0.4, -0.7, 1.1];
        let r = rotation_rpy(rpy);
        let rx = rotation_about(&Vec3::x(), rpy[0].sin(), rpy[0].cos());
        let ry = rotation_about(&Vec3::y(), rpy[1].sin(), rpy[1].cos());
        let rz = rotation_about(&Vec3::z(), rpy[2].sin(), rpy[2].cos());
        assert!((r - rz * ry * rx).amax() < 1e-15);
        assert!((r * r.transpose() - Matrix3::identity()).amax() < 1e-15);
    }

    #[test]
    fn power_is_invariant_under_placements() {
        // m·f is frame-independent: act_motion and act_force are dual (Featherstone §2.8).
        let x = sample_placement();
        let m = Motion::new(Vec3::new(0.1, 0.2, -0.3), Vec3::new(-0.5, 0.4, 0.9));
        let f = Force::new(Vec3::new(1.0, -2.0, 0.5), Vec3::new(0.3, 0.1, -0.7));
        let p0 = m.dot(&f);
        assert!((x.act_motion(&m).dot(&x.act_force(&f)) - p0).abs() < 1e-14);
        assert!((x.act_inv_motion(&m).dot(&x.act_inv_force(&f)) - p0).abs() < 1e-14);
        let back = x.act_inv_motion(&x.act_motion(&m));
        assert!((back.linear - m.linear).amax() < 1e-15);
        // The inverse placement acts as act_inv.
        let inv = x.inverse().act_motion(&m);
        assert!((inv.linear - x.act_inv_motion(&m).linear).amax() < 1e-15);
    }

    #[test]
    fn world_inertia_equals_the_body_inertia_moved() {
        let body = Inertia {
            mass: 2.5,
            com: Vec3::new(0.1, -0.05, 0.2),
            rotational: Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2),
        };
        let x = sample_placement();
        let w = body.to_world(&x);
        let m = Motion::new(Vec3::new(0.1, 0.2, -0.3), Vec3::new(-0.5, 0.4, 0.9));
        // Momentum computed in the body frame and moved to the world equals the world form.
        let want = x.act_force(&body.mul(&x.act_inv_motion(&m)));
        let got = w.mul(&m);
        assert!((got.linear - want.linear).amax() < 1e-14);
        assert!((got.angular - want.angular).amax() < 1e-14);
        assert!((spatial_mul(&w.matrix(), &m).angular - want.angular).amax() < 1e-14);
        // Back to the body frame.
        let local = w.to_local(&x);
        assert!((local.mass - body.mass).abs() < 1e-15);
        assert!((local.first_moment - body.com * body.mass).amax() < 1e-14);
        let io = body.rotational
            + (Matrix3::identity() * body.com.norm_squared() - body.com * body.com.transpose())
                * body.mass;
        assert!((local.rotational - io).amax() < 1e-14);
    }

    #[test]
    fn closed_form_eigenvalues_equal_nalgebra_s() {
        let a = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2);
        let mut want: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
        want.sort_by(f64::total_cmp);
        let got = symmetric_eigenvalues3(&a);
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-14, "{got:?} vs {want:?}");
        }
        assert_eq!(
            symmetric_eigenvalues3(&Matrix3::from_diagonal(&Vec3::new(3.0, 1.0, 2.0))),
            [1.0, 2.0, 3.0]
        );
        assert!(
            symmetric_eigenvalues3(&(a * f64::NAN))
                .iter()
                .all(|x| x.is_nan())
        );
    }

    #[test]
    fn merged_inertia_is_additive_in_world_form() {
        let a = Inertia {
            mass: 1.0,
            com: Vec3::new(0.1, 0.0, 0.0),
            rotational: Matrix3::identity() * 0.01,
        };
        let b = Inertia {
            mass: 3.0,
            com: Vec3::new(-0.2, 0.3, 0.1),
            rotational: Matrix3::new(0.2, 0.01, 0.0, 0.01, 0.1, 0.0, 0.0, 0.0, 0.3),
        };
        let x = sample_placement();
        let mut sum = a.to_world(&x);
        sum += b.to_world(&x);
        let merged = a.merged(&b).to_world(&x);
        assert!((merged.rotational - sum.rotational).amax() < 1e-14);
        assert!((merged.first_moment - sum.first_moment).amax() < 1e-14);
    }
}

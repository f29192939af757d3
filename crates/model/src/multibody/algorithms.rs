//! The algorithms, over a [`Model`] and its [`Data`]: forward kinematics, frames and their
//! Jacobians, CRBA, RNEA, ABA, centre of mass, momentum, kinetic energy.
//!
//! All of them but CRBA work in the **world frame** (spatial vectors about the world
//! origin, world axes), as Pinocchio 3's `WORLD` convention does: a joint's motion subspace
//! is formed once in world coordinates, body quantities are summed without transforms, and
//! the articulated inertias of ABA are added to their parents' as they are. CRBA works in
//! the bodies' own frames (Pinocchio's `LOCAL` convention), where a joint's subspace is a
//! coordinate axis and crossing a joint is a turn about one. Each joint of the tree has one
//! degree of freedom; the root joint (free-flyer, planar) is treated on its own.

use nalgebra::{Matrix3, Vector6};

use super::model::{Data, JointAxis, Model, RootJoint};
use super::spatial::{Force, Motion, Placement, Vec3, spatial_mul};

/// The world acceleration that gravity is equivalent to, `(−g, 0)` (Featherstone §5.3).
#[inline]
fn gravity_acceleration(model: &Model) -> Motion {
    Motion::new(-model.gravity, Vec3::zeros())
}

/// The rotation of a unit quaternion `(x, y, z, w)` (the free-flyer's `q[3..7]`).
#[inline]
pub(crate) fn quaternion_rotation(x: f64, y: f64, z: f64, w: f64) -> Matrix3<f64> {
    // Eigen's (and so Pinocchio's) `toRotationMatrix`.
    let (tx, ty, tz) = (2.0 * x, 2.0 * y, 2.0 * z);
    let (twx, twy, twz) = (tx * w, ty * w, tz * w);
    let (txx, txy, txz) = (tx * x, ty * x, tz * x);
    let (tyy, tyz, tzz) = (ty * y, tz * y, tz * z);
    Matrix3::new(
        1.0 - (tyy + tzz),
        txy - twz,
        txz + twy,
        txy + twz,
        1.0 - (txx + tzz),
        tyz - twx,
        txz - twy,
        tyz + twx,
        1.0 - (txx + tyy),
    )
}

/// The world placement of the root body for configuration `q`.
#[inline]
fn root_placement(root: RootJoint, q: &[f64]) -> Placement {
    match root {
        RootJoint::FreeFlyer => Placement::new(
            quaternion_rotation(q[3], q[4], q[5], q[6]),
            Vec3::new(q[0], q[1], q[2]),
        ),
        RootJoint::Planar => {
            let (s, c) = q[2].sin_cos();
            Placement::new(
                Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
                Vec3::new(q[0], q[1], 0.0),
            )
        }
        RootJoint::Fixed => Placement::IDENTITY,
    }
}

/// Forward kinematics, positions only (Featherstone §4.1): every body's world placement
/// `oMi` and every joint's world motion subspace (for CRBA and Jacobians).
///
/// `q` (dim `model.nq()`), in the layout of [`RootJoint`].
///
/// # Panics
/// If `q.len() != model.nq()` (use [`Model::check_configuration`] on untrusted input).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    assert_eq!(q.len(), model.nq, "q has {} entries, expected nq", q.len());
    let m0 = root_placement(model.root, q);
    data.o_m[0] = m0;
    match model.root {
        RootJoint::FreeFlyer => {
            let r = m0.rotation;
            for k in 0..3 {
                let col: Vec3 = r.column(k).into();
                data.root_s[k] = Motion::new(col, Vec3::zeros());
                data.root_s[3 + k] = Motion::new(m0.translation.cross(&col), col);
            }
        }
        RootJoint::Planar => {
            let p = m0.translation;
            data.root_s[0] = Motion::new(Vec3::x(), Vec3::zeros());
            data.root_s[1] = Motion::new(Vec3::y(), Vec3::zeros());
            // Rotation about z through (x, y, 0): the origin's velocity is p × e_z.
            data.root_s[2] = Motion::new(Vec3::new(p.y, -p.x, 0.0), Vec3::z());
        }
        RootJoint::Fixed => {}
    }
    let q_off = model.root.nq();
    let n = model.parent.len();
    let angles = &q[q_off..];
    joint_sin_cos(model, data, angles);
    // The previous body's placement stays in registers: in a chain it is the parent, and
    // reloading it right after storing it stalls on store forwarding.
    let mut prev = m0;
    for i in 1..n {
        let p = model.parent[i];
        let parent = if p == i - 1 { prev } else { data.o_m[p] };
        let tree = &model.tree_placement[i];
        let (sn, cs) = data.sin_cos[i - 1];
        let qi = angles[i - 1];
        // liMi = X_tree · X_J(q): rotate the two columns the joint mixes.
        if model.tree_rotation_identity[i] {
            // X_tree is a pure translation (rpy = 0, the common case): R_i = R_λ R_J.
            let r = &parent.rotation;
            let (r0, r1, r2): (Vec3, Vec3, Vec3) =
                (r.column(0).into(), r.column(1).into(), r.column(2).into());
            let joint_origin = r * tree.translation + parent.translation;
            let (rot, a_w, origin) = match model.axes[i] {
                JointAxis::RevoluteX => (
                    Matrix3::from_columns(&[r0, r1 * cs + r2 * sn, r2 * cs - r1 * sn]),
                    r0,
                    joint_origin,
                ),
                JointAxis::RevoluteY => (
                    Matrix3::from_columns(&[r0 * cs - r2 * sn, r1, r0 * sn + r2 * cs]),
                    r1,
                    joint_origin,
                ),
                JointAxis::RevoluteZ => (
                    Matrix3::from_columns(&[r0 * cs + r1 * sn, r1 * cs - r0 * sn, r2]),
                    r2,
                    joint_origin,
                ),
                JointAxis::Revolute(a) => (
                    r * super::spatial::rotation_about(&a, sn, cs),
                    r * a,
                    joint_origin,
                ),
                JointAxis::PrismaticX => (*r, r0, joint_origin + r0 * qi),
                JointAxis::PrismaticY => (*r, r1, joint_origin + r1 * qi),
                JointAxis::PrismaticZ => (*r, r2, joint_origin + r2 * qi),
                JointAxis::Prismatic(a) => {
                    let aw = r * a;
                    (*r, aw, joint_origin + aw * qi)
                }
            };
            data.o_s[i] = if model.axes[i].is_revolute() {
                Motion::new(joint_origin.cross(&a_w), a_w)
            } else {
                Motion::new(a_w, Vec3::zeros())
            };
            prev = Placement::new(rot, origin);
            data.o_m[i] = prev;
            continue;
        }
        let t = &tree.rotation;
        let (t0, t1, t2): (Vec3, Vec3, Vec3) =
            (t.column(0).into(), t.column(1).into(), t.column(2).into());
        let (rot, trans, axis_local) = match model.axes[i] {
            JointAxis::RevoluteX => (
                Matrix3::from_columns(&[t0, t1 * cs + t2 * sn, t2 * cs - t1 * sn]),
                tree.translation,
                t0,
            ),
            JointAxis::RevoluteY => (
                Matrix3::from_columns(&[t0 * cs - t2 * sn, t1, t0 * sn + t2 * cs]),
                tree.translation,
                t1,
            ),
            JointAxis::RevoluteZ => (
                Matrix3::from_columns(&[t0 * cs + t1 * sn, t1 * cs - t0 * sn, t2]),
                tree.translation,
                t2,
            ),
            JointAxis::Revolute(a) => (
                t * super::spatial::rotation_about(&a, sn, cs),
                tree.translation,
                t * a,
            ),
            JointAxis::PrismaticX => (*t, tree.translation + t0 * qi, t0),
            JointAxis::PrismaticY => (*t, tree.translation + t1 * qi, t1),
            JointAxis::PrismaticZ => (*t, tree.translation + t2 * qi, t2),
            JointAxis::Prismatic(a) => {
                let aw = t * a;
                (*t, tree.translation + aw * qi, aw)
            }
        };
        let a_w = parent.rotation * axis_local;
        let joint_origin = parent.rotation * tree.translation + parent.translation;
        data.o_s[i] = if model.axes[i].is_revolute() {
            Motion::new(joint_origin.cross(&a_w), a_w)
        } else {
            Motion::new(a_w, Vec3::zeros())
        };
        prev = Placement::new(
            parent.rotation * rot,
            if model.axes[i].is_revolute() {
                joint_origin
            } else {
                parent.rotation * trans + parent.translation
            },
        );
        data.o_m[i] = prev;
    }
}

/// The tree joints' sines and cosines into [`Data::sin_cos`], four at a time (one
/// vectorised evaluation each); `angles` are the tree joints' coordinates (`q` past the
/// root's).
#[inline(always)]
fn joint_sin_cos(model: &Model, data: &mut Data, angles: &[f64]) {
    let n = model.parent.len();
    let mut k = 0;
    while k < n - 1 {
        let m = (n - 1 - k).min(4);
        // Built lane by lane (a memcpy here would make the vector loads stall).
        let x: [f64; 4] = std::array::from_fn(|l| angles.get(k + l).copied().unwrap_or(0.0));
        let (sn, cs) = crate::math::sin_cos_lanes(x);
        for l in 0..m {
            data.sin_cos[k + l] = (sn[l], cs[l]);
        }
        k += 4;
    }
}

/// Forward kinematics with velocities (Featherstone §5.3, first pass of RNEA): placements,
/// subspaces, every body's world spatial velocity and the velocity-product accelerations
/// `c_i` of the joints.
///
/// `q` (dim nq), `v` (dim nv).
///
/// # Panics
/// On wrong lengths.
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    velocities(model, data, v);
}

/// The velocity pass after [`forward_kinematics`].
fn velocities(model: &Model, data: &mut Data, v: &[f64]) {
    assert_eq!(v.len(), model.nv, "v has {} entries, expected nv", v.len());
    match model.root {
        RootJoint::FreeFlyer => {
            data.o_v[0] = data.o_m[0].act_motion(&Motion::from_slice(&v[0..6]));
            data.o_c[0] = Motion::ZERO;
        }
        RootJoint::Planar => {
            let s = &data.root_s;
            data.o_v[0] = s[0].scale(v[0]) + s[1].scale(v[1]) + s[2].scale(v[2]);
            // The rotation column moves with (x, y): d/dt (p × e_z) θ̇ = θ̇ (ẏ, −ẋ, 0).
            data.o_c[0] = Motion::new(Vec3::new(v[2] * v[1], -v[2] * v[0], 0.0), Vec3::zeros());
        }
        RootJoint::Fixed => {
            data.o_v[0] = Motion::ZERO;
            data.o_c[0] = Motion::ZERO;
        }
    }
    let v_off = model.root.nv();
    for i in 1..model.parent.len() {
        let sv = data.o_s[i].scale(v[v_off + i - 1]);
        let vp = data.o_v[model.parent[i]];
        data.o_c[i] = vp.cross(&sv);
        data.o_v[i] = vp + sv;
    }
}

/// World inertias of all bodies after [`forward_kinematics`].
fn world_inertias(model: &Model, data: &mut Data) {
    for i in 0..model.parent.len() {
        data.o_i[i] = model.inertias[i].to_world(&data.o_m[i]);
    }
}

/// Whether body `i` moves (the root body of a fixed base does not).
#[inline]
fn moves(model: &Model, i: usize) -> bool {
    i > 0 || model.root != RootJoint::Fixed
}

/// The mass matrix `M(q)` by the composite-rigid-body algorithm (Featherstone §6.2,
/// Table 6.2) in local coordinates, as Pinocchio's `crba` (`LOCAL` convention): each
/// composite inertia `Ic_i` is kept in its body's frame and moved to the parent's across
/// one joint, and the force `F = Ic_i S_i` is carried up the support, joint by joint, with
/// `M_ji = S_jᵀ F` read off in each joint's own frame. It needs only the joint transforms
/// `λMi(q)` (no world placement), and a free-flyer's base rows come out in the base frame.
///
/// `q` (dim nq). Returns `M` (nv × nv, symmetric, both triangles filled)
/// `[kg, kg·m, kg·m²]`, also kept in [`Data::M`]. The body placements of `data` are not
/// updated (call [`forward_kinematics`] for them).
///
/// # Panics
/// If `q.len() != model.nq()`.
#[allow(non_snake_case)] // M is the standard name.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d nalgebra::DMatrix<f64> {
    assert_eq!(q.len(), model.nq, "q has {} entries, expected nq", q.len());
    joint_sin_cos(model, data, &q[model.root.nq()..]);
    super::crba::crba_local(model, data, q);
    &data.M
}

/// [`crba`] and [`nle`] at one state with one pass of the kinematics (placements,
/// subspaces, velocities): `M` in [`Data::M`], `C(q, v) v + g(q)` in [`Data::tau`], and the
/// body velocities and velocity-product accelerations that [`frame_jdot_v`] reads.
///
/// # Panics
/// On wrong lengths.
pub fn crba_nle(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics_velocity(model, data, q, v);
    world_inertias(model, data);
    rnea_passes(model, data, None);
    super::crba::crba_local(model, data, q);
}

/// Inverse dynamics `τ = M(q) a + C(q, v) v + g(q)` by the recursive Newton–Euler
/// algorithm (Featherstone §5.3, Table 5.1), world coordinates.
///
/// `q` (dim nq), `v`, `a` (dim nv): for a free-flyer `a[0..6]` is the rate of the base
/// velocity expressed in the base frame, as Pinocchio's. Returns `τ` (dim nv): for a
/// free-flyer `τ[0..6]` is the wrench on the base in the base frame `[N, N·m]`. Kept in
/// [`Data::tau`].
///
/// # Panics
/// On wrong lengths.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> &'d nalgebra::DVector<f64> {
    assert_eq!(a.len(), model.nv, "a has {} entries, expected nv", a.len());
    forward_kinematics_velocity(model, data, q, v);
    world_inertias(model, data);
    rnea_passes(model, data, Some(a));
    &data.tau
}

/// The nonlinear effects `C(q, v) v + g(q)` (RNEA with zero acceleration; with the default
/// zero gravity, the Coriolis and centrifugal forces). Kept in [`Data::tau`].
///
/// # Panics
/// On wrong lengths.
pub fn nle<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
) -> &'d nalgebra::DVector<f64> {
    forward_kinematics_velocity(model, data, q, v);
    world_inertias(model, data);
    rnea_passes(model, data, None);
    &data.tau
}

/// RNEA's acceleration and force passes after the kinematics (`a = None`: zero).
fn rnea_passes(model: &Model, data: &mut Data, a: Option<&[f64]>) {
    let n = model.parent.len();
    let acc = |k: usize| a.map_or(0.0, |a| a[k]);
    let ag = gravity_acceleration(model);
    data.o_a[0] = match model.root {
        RootJoint::FreeFlyer => match a {
            Some(a) => data.o_m[0].act_motion(&Motion::from_slice(&a[0..6])) + ag,
            None => ag,
        },
        RootJoint::Planar => {
            let s = &data.root_s;
            s[0].scale(acc(0)) + s[1].scale(acc(1)) + s[2].scale(acc(2)) + data.o_c[0] + ag
        }
        RootJoint::Fixed => ag,
    };
    let nvr = model.root.nv();
    for i in 0..n {
        if i > 0 {
            data.o_a[i] =
                data.o_a[model.parent[i]] + data.o_s[i].scale(acc(nvr + i - 1)) + data.o_c[i];
        }
        if moves(model, i) {
            let h = data.o_i[i].mul(&data.o_v[i]);
            data.o_f[i] = data.o_i[i].mul(&data.o_a[i]) + data.o_v[i].cross_force(&h);
        } else {
            data.o_f[i] = Force::ZERO;
        }
    }
    for i in (1..n).rev() {
        data.tau[nvr + i - 1] = data.o_s[i].dot(&data.o_f[i]);
        let f = data.o_f[i];
        data.o_f[model.parent[i]] += f;
    }
    root_forces(model, data);
}

/// The root joint's generalised forces from the total force on the root body.
fn root_forces(model: &Model, data: &mut Data) {
    match model.root {
        RootJoint::FreeFlyer => {
            let fb = data.o_m[0].act_inv_force(&data.o_f[0]);
            for k in 0..3 {
                data.tau[k] = fb.linear[k];
                data.tau[3 + k] = fb.angular[k];
            }
        }
        RootJoint::Planar => {
            for k in 0..3 {
                data.tau[k] = data.root_s[k].dot(&data.o_f[0]);
            }
        }
        RootJoint::Fixed => {}
    }
}

/// Forward dynamics `q̈ = M⁻¹ (τ − C(q, v) v − g(q))` by the articulated-body algorithm
/// (Featherstone §7.3, Table 7.1), in world coordinates (as Pinocchio 3's
/// `aba` with the `WORLD` convention). The root's articulated inertia is solved directly:
/// a 6 × 6 `LDLᵀ` for a free-flyer, 3 × 3 for a planar base.
///
/// `q` (dim nq), `v`, `tau` (dim nv). Returns `q̈` (dim nv; for a free-flyer `q̈[0..6]` is
/// the rate of the base-frame base velocity). Kept in [`Data::ddq`].
///
/// # Panics
/// On wrong lengths.
pub fn aba<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> &'d nalgebra::DVector<f64> {
    assert_eq!(
        tau.len(),
        model.nv,
        "tau has {} entries, expected nv",
        tau.len()
    );
    forward_kinematics_velocity(model, data, q, v);
    let n = model.parent.len();
    // Pass 1: articulated inertias and bias forces start as the bodies' own.
    for i in 0..n {
        let oi = model.inertias[i].to_world(&data.o_m[i]);
        data.o_i[i] = oi;
        if moves(model, i) {
            data.ia[i] = oi.matrix();
            let h = oi.mul(&data.o_v[i]);
            data.pa[i] = data.o_v[i].cross_force(&h);
        } else {
            data.ia[i] = nalgebra::SMatrix::zeros();
            data.pa[i] = Force::ZERO;
        }
    }
    let nvr = model.root.nv();
    // Pass 2: from the leaves, project each body's articulated inertia across its joint.
    for i in (1..n).rev() {
        let s = data.o_s[i];
        let ia = data.ia[i];
        let u = spatial_mul(&ia, &s);
        let d = s.dot(&u);
        let d_inv = 1.0 / d;
        let ui = tau[nvr + i - 1] - s.dot(&data.pa[i]);
        data.u[i] = u;
        data.d_inv[i] = d_inv;
        data.u_tau[i] = ui;
        let uv = Vector6::new(
            u.linear.x,
            u.linear.y,
            u.linear.z,
            u.angular.x,
            u.angular.y,
            u.angular.z,
        );
        let ia_a = ia - uv * uv.transpose() * d_inv;
        let pa = data.pa[i] + spatial_mul(&ia_a, &data.o_c[i]) + u.scale(ui * d_inv);
        let p = model.parent[i];
        data.ia[p] += ia_a;
        data.pa[p] += pa;
    }
    // The root.
    let ag = gravity_acceleration(model);
    match model.root {
        RootJoint::FreeFlyer => {
            let ft = data.o_m[0].act_force(&Force::new(
                Vec3::new(tau[0], tau[1], tau[2]),
                Vec3::new(tau[3], tau[4], tau[5]),
            ));
            let rhs = ft - data.pa[0];
            let b = Vector6::new(
                rhs.linear.x,
                rhs.linear.y,
                rhs.linear.z,
                rhs.angular.x,
                rhs.angular.y,
                rhs.angular.z,
            );
            let a0 =
                spacemanip_linalg::solve_spd(&data.ia[0], &b).unwrap_or(Vector6::repeat(f64::NAN));
            let a0 = Motion::from_slice(a0.as_slice());
            data.o_a[0] = a0;
            let local = data.o_m[0].act_inv_motion(&(a0 - ag));
            for k in 0..3 {
                data.ddq[k] = local.linear[k];
                data.ddq[3 + k] = local.angular[k];
            }
        }
        RootJoint::Planar => {
            // (Sᵀ IA S) q̈ = τ − Sᵀ (pA + IA (c + a_g)).
            let ia = &data.ia[0];
            let bias = data.pa[0] + spatial_mul(ia, &(data.o_c[0] + ag));
            let mut d = nalgebra::Matrix3::zeros();
            let mut r = nalgebra::Vector3::zeros();
            for l in 0..3 {
                let f = spatial_mul(ia, &data.root_s[l]);
                for k in 0..3 {
                    d[(k, l)] = data.root_s[k].dot(&f);
                }
                r[l] = tau[l] - data.root_s[l].dot(&bias);
            }
            let x =
                spacemanip_linalg::solve_spd(&d, &r).unwrap_or(nalgebra::Vector3::repeat(f64::NAN));
            let s = &data.root_s;
            data.o_a[0] = s[0].scale(x[0]) + s[1].scale(x[1]) + s[2].scale(x[2]) + data.o_c[0] + ag;
            for k in 0..3 {
                data.ddq[k] = x[k];
            }
        }
        RootJoint::Fixed => data.o_a[0] = ag,
    }
    // Pass 3: accelerations from the root out.
    for i in 1..n {
        let a = data.o_a[model.parent[i]] + data.o_c[i];
        let u = &data.u[i];
        let qdd = data.d_inv[i] * (data.u_tau[i] - a.dot(u));
        data.ddq[nvr + i - 1] = qdd;
        data.o_a[i] = a + data.o_s[i].scale(qdd);
    }
    &data.ddq
}

/// The world placement of frame `frame` after [`forward_kinematics`]: `oMf`.
pub fn frame_placement(model: &Model, data: &Data, frame: usize) -> Placement {
    let f = &model.frames[frame];
    data.o_m[f.body].compose(&f.placement)
}

/// The Jacobian of frame `frame` after [`forward_kinematics`] (6 × nv, rows `(linear;
/// angular)`): the velocity of the frame's origin and the frame's angular velocity, both
/// in world axes (Pinocchio's `LOCAL_WORLD_ALIGNED`), `(v_f; ω_f) = J v`. Columns of
/// joints that do not move the frame are zero. Kept in [`Data`] and returned.
pub fn frame_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    frame: usize,
) -> &'d nalgebra::DMatrix<f64> {
    let mut j = std::mem::take(&mut data.frame_jacobian);
    frame_jacobian_into(model, data, frame, j.as_mut_slice());
    data.frame_jacobian = j;
    &data.frame_jacobian
}

/// [`frame_jacobian`] into `out`: the 6 × nv matrix in column-major order (each column
/// `(v_f; ω_f)` of one velocity coordinate), the zero columns included.
///
/// # Panics
/// If `out.len() != 6 nv`.
pub fn frame_jacobian_into(model: &Model, data: &Data, frame: usize, out: &mut [f64]) {
    assert_eq!(out.len(), 6 * model.nv, "a frame Jacobian has 6 nv entries");
    let body = model.frames[frame].body;
    let p = frame_placement(model, data, frame).translation;
    let put = |col: &mut [f64], s: &Motion| {
        let lin = s.at_point(&p);
        col[..3].copy_from_slice(lin.as_slice());
        col[3..].copy_from_slice(s.angular.as_slice());
    };
    let nvr = model.root.nv();
    let (root_cols, joint_cols) = out.split_at_mut(6 * nvr);
    if body > 0 || model.root != RootJoint::Fixed {
        for (col, s) in root_cols.chunks_exact_mut(6).zip(&data.root_s) {
            put(col, s);
        }
    } else {
        root_cols.fill(0.0);
    }
    // Joint columns: those on the frame's support (ascending body order) are written, the
    // others zeroed, in one sweep.
    let mut support = model.support[body].iter().copied().peekable();
    for (b, col) in (1..).zip(joint_cols.chunks_exact_mut(6)) {
        if support.next_if_eq(&b).is_some() {
            put(col, &data.o_s[b]);
        } else {
            col.fill(0.0);
        }
    }
}

/// `J̇ v` of frame `frame` after [`forward_kinematics_velocity`]: the classical
/// acceleration of the frame's origin and the frame's angular acceleration when `v̇ = 0`,
/// world axes (`LOCAL_WORLD_ALIGNED`), so that `(a_f; α_f) = J v̇ + J̇ v`. `[m/s², rad/s²]`.
pub fn frame_jdot_v(model: &Model, data: &Data, frame: usize) -> Motion {
    let body = model.frames[frame].body;
    let p = frame_placement(model, data, frame).translation;
    // Spatial acceleration at v̇ = 0: the root's and the joints' velocity products.
    let mut a = data.o_c[0];
    for &b in &model.support[body] {
        a += data.o_c[b];
    }
    let vel = data.o_v[body];
    let vp = vel.at_point(&p);
    Motion::new(a.at_point(&p) + vel.angular.cross(&vp), a.angular)
}

/// The velocity `(v_f; ω_f)` of frame `frame` (origin velocity and angular velocity, world
/// axes) after [`forward_kinematics_velocity`].
pub fn frame_velocity(model: &Model, data: &Data, frame: usize) -> Motion {
    let body = model.frames[frame].body;
    let p = frame_placement(model, data, frame).translation;
    let vel = data.o_v[body];
    Motion::new(vel.at_point(&p), vel.angular)
}

/// The generalised force of a force `force` `[N]` (world axes) applied at the origin of
/// frame `frame`: `J_linearᵀ F` (dim nv), written into `out`, after
/// [`forward_kinematics`].
///
/// # Panics
/// If `out.len() != model.nv()`.
pub fn frame_force_to_generalized(
    model: &Model,
    data: &Data,
    frame: usize,
    force: &Vec3,
    out: &mut [f64],
) {
    let body = model.frames[frame].body;
    let p = frame_placement(model, data, frame).translation;
    // The force at p as a world wrench about the origin: (F, p × F).
    body_wrench_to_generalized(model, data, body, &Force::new(*force, p.cross(force)), out);
}

/// The generalised force (dim nv, into `out`) of a wrench applied to body `body`, given in
/// the world frame about the world origin (`force` `[N]`, `moment` `[N·m]` as a
/// [`Force`]), after [`forward_kinematics`]: `τ = Σ_j S_jᵀ w` over the joints that move
/// the body (for a free-flyer's base dofs, the wrench in the base frame). E.g. the thrust
/// `F` of a thruster at world point `p` on the base is `Force::new(F, p × F)` on body 0.
///
/// # Panics
/// If `out.len() != model.nv()`.
pub fn body_wrench_to_generalized(
    model: &Model,
    data: &Data,
    body: usize,
    wrench: &Force,
    out: &mut [f64],
) {
    assert_eq!(
        out.len(),
        model.nv,
        "out has {} entries, expected nv",
        out.len()
    );
    out.fill(0.0);
    let nvr = model.root.nv();
    if body > 0 || model.root != RootJoint::Fixed {
        match model.root {
            RootJoint::FreeFlyer => {
                let fb = data.o_m[0].act_inv_force(wrench);
                for k in 0..3 {
                    out[k] = fb.linear[k];
                    out[3 + k] = fb.angular[k];
                }
            }
            _ => {
                for k in 0..nvr {
                    out[k] = data.root_s[k].dot(wrench);
                }
            }
        }
    }
    for &b in &model.support[body] {
        out[nvr + b - 1] = data.o_s[b].dot(wrench);
    }
}

/// Centre of mass of the moving bodies in the world `[m]` after [`forward_kinematics`]
/// (for a fixed base the root link and what is welded to it are left out, as Pinocchio's
/// `centerOfMass`). Zero if they have no mass.
pub fn center_of_mass(model: &Model, data: &Data) -> Vec3 {
    let mut m = 0.0;
    let mut h = Vec3::zeros();
    for i in 0..model.parent.len() {
        if moves(model, i) {
            let b = &model.inertias[i];
            m += b.mass;
            h += data.o_m[i].act_point(&b.com) * b.mass;
        }
    }
    if m > 0.0 { h / m } else { Vec3::zeros() }
}

/// The spatial momentum of the moving bodies after [`forward_kinematics_velocity`]: linear
/// momentum `[kg·m/s]` and angular momentum about the world origin `[kg·m²/s]`, world
/// frame (`h = Σ I_i v_i`, Featherstone §2.13).
pub fn momentum(model: &Model, data: &Data) -> Force {
    let mut h = Force::ZERO;
    for i in 0..model.parent.len() {
        if moves(model, i) {
            let oi = model.inertias[i].to_world(&data.o_m[i]);
            h += oi.mul(&data.o_v[i]);
        }
    }
    h
}

/// The centroidal momentum after [`forward_kinematics_velocity`]: linear momentum and the
/// angular momentum about the centre of mass, world axes.
pub fn centroidal_momentum(model: &Model, data: &Data) -> Force {
    let h = momentum(model, data);
    let c = center_of_mass(model, data);
    Force::new(h.linear, h.angular - c.cross(&h.linear))
}

/// The kinetic energy `½ Σ v_iᵀ I_i v_i` `[J]` after [`forward_kinematics_velocity`].
pub fn kinetic_energy(model: &Model, data: &Data) -> f64 {
    let mut e = 0.0;
    for i in 0..model.parent.len() {
        if moves(model, i) {
            let oi = model.inertias[i].to_world(&data.o_m[i]);
            e += data.o_v[i].dot(&oi.mul(&data.o_v[i]));
        }
    }
    0.5 * e
}

/// The rate of change of the spatial momentum `dh/dt` (world frame, about the world
/// origin) when the robot moves with accelerations `a` at `(q, v)`, from each body's
/// classical Newton–Euler terms: `Σ m a_c` and `Σ (c × m a_c + I_c α + ω × I_c ω)`, with
/// `a_c` the classical acceleration of the body's centre of mass. With no external force
/// and `a` from [`aba`] with zero input it is zero (a conservation check that does not go
/// through the spatial algebra of RNEA).
///
/// # Panics
/// On wrong lengths.
pub fn momentum_rate(model: &Model, data: &mut Data, q: &[f64], v: &[f64], a: &[f64]) -> Force {
    assert_eq!(a.len(), model.nv, "a has {} entries, expected nv", a.len());
    forward_kinematics_velocity(model, data, q, v);
    let nvr = model.root.nv();
    let root_acc = match model.root {
        RootJoint::FreeFlyer => data.o_m[0].act_motion(&Motion::from_slice(&a[0..6])),
        RootJoint::Planar => {
            let s = &data.root_s;
            s[0].scale(a[0]) + s[1].scale(a[1]) + s[2].scale(a[2]) + data.o_c[0]
        }
        RootJoint::Fixed => Motion::ZERO,
    };
    let mut rate = Force::ZERO;
    for i in 0..model.parent.len() {
        let acc = if i == 0 {
            root_acc
        } else {
            data.o_a[model.parent[i]] + data.o_s[i].scale(a[nvr + i - 1]) + data.o_c[i]
        };
        data.o_a[i] = acc;
        if !moves(model, i) {
            continue;
        }
        let b = &model.inertias[i];
        let r = data.o_m[i].rotation;
        let c = data.o_m[i].act_point(&b.com);
        let w = data.o_v[i].angular;
        let alpha = acc.angular;
        let vc = data.o_v[i].at_point(&c);
        let ac = acc.at_point(&c) + w.cross(&vc);
        let ic = r * b.rotational * r.transpose();
        let f = ac * b.mass;
        rate.linear += f;
        rate.angular += c.cross(&f) + ic * alpha + w.cross(&(ic * w));
    }
    rate
}

//! Analytic derivatives of the dynamics: the partial derivatives of inverse dynamics
//! (RNEA) and of forward dynamics (ABA) with respect to the configuration and the
//! velocity, by the recursions of Carpentier & Mansard, "Analytical Derivatives of Rigid
//! Body Dynamics Algorithms" (RSS 2018), in the world-frame form of Pinocchio's
//! `computeRNEADerivatives` and `computeABADerivatives`.
//!
//! Conventions (Pinocchio's): a derivative with respect to `q` is taken in the tangent
//! space at `q`, for the perturbation `q ⊕ δq` of [`super::integrate`] — for a free-flyer,
//! `δq[0..6]` is a twist of the base in the base frame — so every matrix is nv × nv. A
//! derivative with respect to `v` or `a` is the plain partial derivative.
//!
//! How it works. Moving coordinate `k` by `δ` moves every body of its subtree rigidly by
//! the world twist `J_k δ` (the joint's world motion subspace, Featherstone §4.4), so the
//! derivative of any world-frame quantity of those bodies is a spatial cross product with
//! `J_k` (Featherstone §2.9): `∂J_l/∂q_k = J_k × J_l` for a joint `l` beyond `k`,
//! `∂v_i/∂q_k = J_k × (v_i − v_λ(k))` for a body `i` beyond it (`λ(k)` the body before
//! joint `k`), and so on (Carpentier & Mansard 2018). One forward sweep of the kinematics
//! (the one of RNEA or ABA) and one backward sweep that accumulates the composite inertias
//! `Ycrb` (Featherstone §6.2), their "variations" `dYcrb = v ×* Y − Y v× + (Y v)×*` and the
//! subtree forces give every column of `∂τ/∂q`, `∂τ/∂v` and `∂τ/∂a = M` (the structure of
//! Pinocchio's `ComputeRNEADerivativesBackwardStep`).
//! Forward dynamics follow from `RNEA(q, v, ABA(q, v, τ)) = τ`:
//! `∂q̈/∂q = −M⁻¹ ∂τ/∂q|_{a = q̈}`, `∂q̈/∂v = −M⁻¹ ∂τ/∂v|_{a = q̈}`, `∂q̈/∂τ = M⁻¹`, with `M`
//! factorised by the sparse `LᵀDL` of Featherstone §6.5 and its sweeps run once over the
//! rows of `[1 | −∂τ/∂q | −∂τ/∂v]`.
//!
//! The root joint: a free-flyer is one six-dof joint whose parent is the world, as in
//! Pinocchio. A planar base is treated as the chain `PX → PY → RZ` of three one-dof joints
//! with massless intermediate bodies — the same mechanism as Pinocchio's composite joint,
//! whose *derivatives* in Pinocchio 4.1 are wrong (they differ from finite differences of
//! Pinocchio's own `rnea` by O(1); see `docs/model.md`); the chain of three joints gives
//! the true derivative, equal to Pinocchio's on a model built with three separate joints.

use nalgebra::{DMatrix, Matrix3};

use super::model::{Data, Model, RootJoint};
use super::spatial::{Force, Motion, Vec3, WorldInertia, skew};

/// The buffers of the derivative algorithms, allocated once with [`Data`].
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    /// One past the last velocity index of each body's subtree (bodies are numbered depth
    /// first, so a subtree's velocity indices are contiguous, its own joint's first).
    subtree_end: Vec<usize>,
    /// Composite inertias of the subtrees, world frame.
    ycrb: Vec<WorldInertia>,
    /// The subtree's `dYcrb = v ×* Y − Y v× + (Y v)×*` (6 × 6, world frame): it acts on the
    /// angular part of a motion only, `dY m = (−2 l × m_ω, A m_ω)`; `l` is the subtree's
    /// summed linear momentum …
    doy_lin: Vec<Vec3>,
    /// … and `A` the angular block.
    doy_ang: Vec<Matrix3<f64>>,
    /// Subtree forces, world frame (RNEA's `f_i` summed from the leaves).
    of: Vec<Force>,
    /// Per velocity index `k`: `Ycrb J_k` (a column of CRBA's forces) …
    dfda: Vec<Force>,
    /// … `∂f/∂q_k` of the subtree force of `k`'s joint …
    dfdq: Vec<Force>,
    /// … `∂f/∂v_k` …
    dfdv: Vec<Force>,
    /// … and the angular part of `dYcrbᵀ J_k` (its linear part is zero).
    dytj: Vec<Vec3>,
    /// `∂τ/∂q` (nv × nv).
    pub(crate) dtau_dq: DMatrix<f64>,
    /// `∂τ/∂v` (nv × nv).
    pub(crate) dtau_dv: DMatrix<f64>,
    /// `∂q̈/∂q` (nv × nv).
    pub(crate) ddq_dq: DMatrix<f64>,
    /// `∂q̈/∂v` (nv × nv).
    pub(crate) ddq_dv: DMatrix<f64>,
    /// `M⁻¹ = ∂q̈/∂τ` (nv × nv).
    pub(crate) minv: DMatrix<f64>,
    /// The right-hand sides `[1 | −∂τ/∂q | −∂τ/∂v]`, row-major nv × 3 nv, solved in place.
    rhs: Vec<f64>,
    /// A frame's `∂v_f/∂q`, `∂a_f/∂q`, `∂a_f/∂v`, `∂a_f/∂a = J` (6 × nv each).
    frame_v_dq: DMatrix<f64>,
    frame_a_dq: DMatrix<f64>,
    frame_a_dv: DMatrix<f64>,
    frame_j: DMatrix<f64>,
}

impl Workspace {
    pub(crate) fn new(model: &Model) -> Self {
        let n = model.parent.len();
        let nv = model.nv;
        let nvr = model.root.nv();
        // Subtree sizes from the leaves (children have higher numbers than their parents).
        let mut size = vec![1usize; n];
        for i in (1..n).rev() {
            let p = model.parent[i];
            size[p] += size[i];
        }
        let subtree_end = (0..n)
            .map(|i| if i == 0 { nv } else { nvr + i - 1 + size[i] })
            .collect();
        Workspace {
            subtree_end,
            ycrb: vec![WorldInertia::ZERO; n],
            doy_lin: vec![Vec3::zeros(); n],
            doy_ang: vec![Matrix3::zeros(); n],
            of: vec![Force::ZERO; n],
            dfda: vec![Force::ZERO; nv],
            dfdq: vec![Force::ZERO; nv],
            dfdv: vec![Force::ZERO; nv],
            dytj: vec![Vec3::zeros(); nv],
            dtau_dq: DMatrix::zeros(nv, nv),
            dtau_dv: DMatrix::zeros(nv, nv),
            ddq_dq: DMatrix::zeros(nv, nv),
            ddq_dv: DMatrix::zeros(nv, nv),
            minv: DMatrix::zeros(nv, nv),
            rhs: vec![0.0; 3 * nv * nv],
            frame_v_dq: DMatrix::zeros(6, nv),
            frame_a_dq: DMatrix::zeros(6, nv),
            frame_a_dv: DMatrix::zeros(6, nv),
            frame_j: DMatrix::zeros(6, nv),
        }
    }
}

/// The partial derivatives of inverse dynamics `τ = RNEA(q, v, a)` (Carpentier & Mansard
/// 2018, in Pinocchio's world-frame form): `∂τ/∂q` (in the tangent space at
/// `q`, for `q ⊕ δq`), `∂τ/∂v` and `∂τ/∂a = M(q)`, each nv × nv, kept in [`Data`]
/// (`M` in [`Data::M`], `τ` itself in [`Data::tau`]). Pairs of dofs of which neither
/// supports the other are zero.
///
/// `q` (dim nq), `v`, `a` (dim nv), in the layouts of [`super::rnea`]; gravity as set on
/// the model. Units: `∂τ/∂q` `[N·m/rad, N/m, …]`, `∂τ/∂v` `[N·m·s/rad, …]`.
///
/// # Panics
/// On wrong lengths.
#[allow(non_snake_case)] // M is the standard name.
pub fn rnea_derivatives<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> (&'d DMatrix<f64>, &'d DMatrix<f64>, &'d DMatrix<f64>) {
    // The kinematics (placements, subspaces, velocities, accelerations) and world
    // inertias of RNEA at (q, v, a).
    super::algorithms::rnea(model, data, q, v, a);
    let a_root = root_accelerations(model, a);
    passes(model, data, v, a_root);
    let ws = &data.derivatives;
    (&ws.dtau_dq, &ws.dtau_dv, &data.M)
}

/// The partial derivatives of forward dynamics `q̈ = ABA(q, v, τ)` (Carpentier & Mansard
/// 2018): `∂q̈/∂q` (tangent space at `q`, for `q ⊕ δq`), `∂q̈/∂v` and `∂q̈/∂τ = M⁻¹`,
/// each nv × nv, from `∂q̈/∂x = −M⁻¹ ∂τ/∂x` at `a = q̈`. Kept in [`Data`], with `q̈` in
/// [`Data::ddq`], `M` in [`Data::M`], and `∂τ/∂q`, `∂τ/∂v` at `a = q̈` (what
/// [`rnea_derivatives`] returns for that `a`).
///
/// `q` (dim nq), `v`, `tau` (dim nv), in the layouts of [`super::aba`]. If `M` is not
/// positive definite at `q` the three matrices are NaN.
///
/// # Panics
/// On wrong lengths.
pub fn aba_derivatives<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> (&'d DMatrix<f64>, &'d DMatrix<f64>, &'d DMatrix<f64>) {
    // ABA leaves RNEA's kinematics at a = q̈: placements, subspaces, velocities, the
    // accelerations (gravity included) and the world inertias.
    super::algorithms::aba(model, data, q, v, tau);
    let a_root = root_accelerations(model, data.ddq.as_slice());
    passes(model, data, v, a_root);
    let nv = model.nv;
    let factored = super::linalg::ltdl_factor(model, data).is_ok();
    let Data {
        ltdl,
        derivatives: ws,
        ..
    } = &mut *data;
    if factored {
        // [1 | −∂τ/∂q | −∂τ/∂v] row by row, solved at once: [M⁻¹ | ∂q̈/∂q | ∂q̈/∂v].
        let w = 3 * nv;
        for r in 0..nv {
            let row = &mut ws.rhs[r * w..(r + 1) * w];
            for c in 0..nv {
                row[c] = if r == c { 1.0 } else { 0.0 };
                row[nv + c] = -ws.dtau_dq[(r, c)];
                row[2 * nv + c] = -ws.dtau_dv[(r, c)];
            }
        }
        super::linalg::solve_factored_rows(model, ltdl.as_slice(), &mut ws.rhs, w);
        for r in 0..nv {
            let row = &ws.rhs[r * w..(r + 1) * w];
            for c in 0..nv {
                ws.minv[(r, c)] = row[c];
                ws.ddq_dq[(r, c)] = row[nv + c];
                ws.ddq_dv[(r, c)] = row[2 * nv + c];
            }
        }
    } else {
        for m in [&mut ws.ddq_dq, &mut ws.ddq_dv, &mut ws.minv] {
            m.fill(f64::NAN);
        }
    }
    let ws = &data.derivatives;
    (&ws.ddq_dq, &ws.ddq_dv, &ws.minv)
}

/// The derivatives of a frame's velocity and acceleration, Pinocchio's
/// `getFrameAccelerationDerivatives` with `LOCAL_WORLD_ALIGNED`: the frame's velocity
/// `v_f = (v_o, ω)` (the velocity of its origin and its angular velocity) and its spatial
/// acceleration at its origin `a_f = (a_b + α × p, α)` (`a_b` the linear part of the body's
/// world spatial acceleration, `p` the frame's origin; the classical acceleration of the
/// origin is `a_f,lin + ω × v_o`), both in world axes. Returns `(∂v_f/∂q, ∂a_f/∂q,
/// ∂a_f/∂v, ∂a_f/∂a)`, each 6 × nv (`∂v_f/∂v = ∂a_f/∂a = J`, the frame Jacobian of
/// [`super::frame_jacobian`]), `∂/∂q` in the tangent space at `q`.
///
/// Call it after [`super::rnea`] or [`rnea_derivatives`] at `(q, v, a)`, or after
/// [`super::aba`] or [`aba_derivatives`] (then `a = q̈`): it reads their placements,
/// velocities and accelerations.
///
/// How: moving coordinate `k` (a joint supporting the frame's body `b`) moves the bodies
/// beyond it by the twist `J_k`, so `∂v_b/∂q_k = J_k × (v_b − v_λ)`, `∂a_b/∂q_k = J_k × (a_b
/// − a_λ) + (v_λ × J_k) × (v_b − v_λ)`, `∂a_b/∂v_k = v_λ × J_k + J_k × (v_b − v_λ)` with
/// `v_λ`, `a_λ` the velocity and acceleration of the body before joint `k` (for the
/// free-flyer's columns, which have no velocity product among themselves, `∂a_b/∂v_k = J_k
/// × (v_b − v_0)` with the base's `v_0`), and the origin
/// moves by `∂p/∂q_k = J_k` at `p` (Carpentier & Mansard's recursions for the kinematics).
///
/// # Panics
/// If `frame` is not a frame of `model`.
pub fn frame_acceleration_derivatives<'d>(
    model: &Model,
    data: &'d mut Data,
    frame: usize,
) -> (
    &'d DMatrix<f64>,
    &'d DMatrix<f64>,
    &'d DMatrix<f64>,
    &'d DMatrix<f64>,
) {
    let body = model.frames[frame].body;
    let p = super::algorithms::frame_placement(model, data, frame).translation;
    super::algorithms::frame_jacobian(model, data, frame);
    let Data {
        o_v,
        o_a,
        o_s,
        o_c,
        root_s,
        frame_jacobian,
        derivatives: ws,
        ..
    } = data;
    ws.frame_j.copy_from(frame_jacobian);
    for m in [&mut ws.frame_v_dq, &mut ws.frame_a_dq, &mut ws.frame_a_dv] {
        m.fill(0.0);
    }
    let vb = o_v[body];
    let ab = o_a[body];
    let ag = Motion::new(-model.gravity, Vec3::zeros());
    // `v_own`: the velocity of the body moved by the joint of `k` less `J_k v_k` (the
    // parent's for a one-dof joint; for the free-flyer, whose six columns have no velocity
    // product among themselves, the base's own).
    let mut put = |k: usize, j: &Motion, v_par: &Motion, a_par: &Motion, v_own: &Motion| {
        let dvb_q = j.cross(&(vb - *v_par));
        let dab_q = j.cross(&(ab - *a_par)) + v_par.cross(j).cross(&(vb - *v_par));
        let dab_v = v_par.cross(j) + j.cross(&(vb - *v_own));
        let dp = j.at_point(&p);
        let lin_v = dvb_q.at_point(&p) + vb.angular.cross(&dp);
        let lin_a = dab_q.at_point(&p) + ab.angular.cross(&dp);
        let lin_av = dab_v.at_point(&p);
        for r in 0..3 {
            ws.frame_v_dq[(r, k)] = lin_v[r];
            ws.frame_v_dq[(3 + r, k)] = dvb_q.angular[r];
            ws.frame_a_dq[(r, k)] = lin_a[r];
            ws.frame_a_dq[(3 + r, k)] = dab_q.angular[r];
            ws.frame_a_dv[(r, k)] = lin_av[r];
            ws.frame_a_dv[(3 + r, k)] = dab_v.angular[r];
        }
    };
    let nvr = model.root.nv();
    if body > 0 || model.root != RootJoint::Fixed {
        match model.root {
            RootJoint::FreeFlyer => {
                for (k, j) in root_s.iter().enumerate() {
                    put(k, j, &Motion::ZERO, &ag, &o_v[0]);
                }
            }
            RootJoint::Planar => {
                // The chain PX → PY → RZ: the bodies after PX and PY move with (ẋ, 0) and
                // (ẋ, ẏ); their accelerations from the root body's, a_0 = ẍ e_x + ÿ e_y
                // + θ̈ S_θ + c_0 + a_g.
                let s2 = &root_s[2];
                let th_dd = o_a[0].angular.z;
                let lin = o_a[0].linear - s2.linear * th_dd - o_c[0].linear - ag.linear;
                let v0 = o_v[0];
                let th_d = v0.angular.z;
                let xy = v0.linear - s2.linear * th_d;
                let v_px = Motion::new(Vec3::new(xy.x, 0.0, 0.0), Vec3::zeros());
                let v_py = Motion::new(Vec3::new(xy.x, xy.y, 0.0), Vec3::zeros());
                let a_px = ag + Motion::new(Vec3::new(lin.x, 0.0, 0.0), Vec3::zeros());
                let a_py = ag + Motion::new(Vec3::new(lin.x, lin.y, 0.0), Vec3::zeros());
                put(0, &root_s[0], &Motion::ZERO, &ag, &Motion::ZERO);
                put(1, &root_s[1], &v_px, &a_px, &v_px);
                put(2, s2, &v_py, &a_py, &v_py);
            }
            RootJoint::Fixed => {}
        }
    }
    for &b in &model.support[body] {
        let par = model.parent[b];
        put(nvr + b - 1, &o_s[b], &o_v[par], &o_a[par], &o_v[par]);
    }
    (&ws.frame_v_dq, &ws.frame_a_dq, &ws.frame_a_dv, &ws.frame_j)
}

/// The planar root's accelerations `(ẍ, ÿ, θ̈)` (zero for other roots): the intermediate
/// bodies of its `PX → PY → RZ` chain need them.
#[inline]
fn root_accelerations(model: &Model, a: &[f64]) -> [f64; 3] {
    if model.root == RootJoint::Planar {
        [a[0], a[1], a[2]]
    } else {
        [0.0; 3]
    }
}

/// The subtree totals a joint's column is differentiated with.
struct Node<'a> {
    y: &'a WorldInertia,
    doy_lin: &'a Vec3,
    doy_ang: &'a Matrix3<f64>,
    of: &'a Force,
}

impl Node<'_> {
    /// `dYcrb m`.
    #[inline(always)]
    fn doy(&self, m: &Motion) -> Force {
        Force::new(
            self.doy_lin.cross(&m.angular) * -2.0,
            self.doy_ang * m.angular,
        )
    }
}

/// The backward sweep after the kinematics of RNEA (or ABA) at `(q, v, a)` are in `data`:
/// fills `∂τ/∂q`, `∂τ/∂v` and `M`.
#[allow(non_snake_case)] // M is the standard name.
fn passes(model: &Model, data: &mut Data, v: &[f64], a_root: [f64; 3]) {
    let Data {
        o_v,
        o_a,
        o_s,
        o_i,
        root_s,
        M,
        derivatives: ws,
        ..
    } = data;
    let n = model.parent.len();
    let nv = model.nv;
    let nvr = model.root.nv();
    let fixed = model.root == RootJoint::Fixed;
    // Each body's own force f_i = I_i a_i + v_i ×* I_i v_i and dY_i.
    for i in 0..n {
        if i == 0 && fixed {
            ws.ycrb[0] = WorldInertia::ZERO;
            ws.doy_lin[0] = Vec3::zeros();
            ws.doy_ang[0] = Matrix3::zeros();
            ws.of[0] = Force::ZERO;
            continue;
        }
        let y = o_i[i];
        let vel = o_v[i];
        let h = y.mul(&vel);
        ws.of[i] = y.mul(&o_a[i]) + vel.cross_force(&h);
        ws.ycrb[i] = y;
        ws.doy_lin[i] = h.linear;
        ws.doy_ang[i] = inertia_variation_angular(&y, &vel, &h);
    }
    let mm = M.as_mut_slice();
    let dq = ws.dtau_dq.as_mut_slice();
    let dv = ws.dtau_dv.as_mut_slice();
    let mut out = Out {
        nv,
        m: mm,
        dq,
        dv,
        dfda: &mut ws.dfda,
        dfdq: &mut ws.dfdq,
        dfdv: &mut ws.dfdv,
        dytj: &mut ws.dytj,
    };
    for i in (1..n).rev() {
        let p = model.parent[i];
        let node = Node {
            y: &ws.ycrb[i],
            doy_lin: &ws.doy_lin[i],
            doy_ang: &ws.doy_ang[i],
            of: &ws.of[i],
        };
        out.column(
            nvr + i - 1,
            ws.subtree_end[i],
            &o_s[i],
            &o_v[i],
            &o_v[p],
            &o_a[p],
            &node,
        );
        let (y, l, d, f) = (ws.ycrb[i], ws.doy_lin[i], ws.doy_ang[i], ws.of[i]);
        ws.ycrb[p] += y;
        ws.doy_lin[p] += l;
        ws.doy_ang[p] += d;
        ws.of[p] += f;
    }
    let ag = Motion::new(-model.gravity, Vec3::zeros());
    let node = Node {
        y: &ws.ycrb[0],
        doy_lin: &ws.doy_lin[0],
        doy_ang: &ws.doy_ang[0],
        of: &ws.of[0],
    };
    match model.root {
        RootJoint::FreeFlyer => out.free_flyer(root_s, &o_v[0], &ag, &node),
        RootJoint::Planar => {
            // PX → PY → RZ: the bodies after PX and PY are massless, so their subtree
            // totals are the whole robot's.
            let v0 = Motion::new(Vec3::new(v[0], 0.0, 0.0), Vec3::zeros());
            let v1 = Motion::new(Vec3::new(v[0], v[1], 0.0), Vec3::zeros());
            let a0 = ag + Motion::new(Vec3::new(a_root[0], 0.0, 0.0), Vec3::zeros());
            let a1 = ag + Motion::new(Vec3::new(a_root[0], a_root[1], 0.0), Vec3::zeros());
            out.column(2, nv, &root_s[2], &o_v[0], &v1, &a1, &node);
            out.column(1, nv, &root_s[1], &v1, &v0, &a0, &node);
            out.column(0, nv, &root_s[0], &v0, &Motion::ZERO, &ag, &node);
        }
        RootJoint::Fixed => {}
    }
}

/// The angular block `A` of `dY = v ×* Y − Y v× + (Y v)×*` for a world inertia `Y`
/// (mass `m`, first moment `c`, rotational inertia about the origin `I`), motion
/// `v = (u, ω)` and momentum `h = Y v`:
/// `A = −[u]×[c]× − [c]×[u]× + [ω]× I − I [ω]× − [h_ang]×`.
#[inline]
fn inertia_variation_angular(y: &WorldInertia, vel: &Motion, h: &Force) -> Matrix3<f64> {
    // [u]×[c]× + [c]×[u]× = c uᵀ + u cᵀ − 2 (u·c) 1, and with B = [ω]× I (I symmetric)
    // [ω]× I − I [ω]× = B + Bᵀ.
    let (u, c, w) = (&vel.linear, &y.first_moment, &vel.angular);
    let i = &y.rotational;
    let col = |k: usize| -> Vec3 { i.column(k).into() };
    let b = Matrix3::from_columns(&[w.cross(&col(0)), w.cross(&col(1)), w.cross(&col(2))]);
    let mut a = b + b.transpose() - c * u.transpose() - u * c.transpose() - skew(&h.angular);
    let d = 2.0 * u.dot(c);
    a[(0, 0)] += d;
    a[(1, 1)] += d;
    a[(2, 2)] += d;
    a
}

/// The outputs of the backward sweep.
struct Out<'a> {
    nv: usize,
    m: &'a mut [f64],
    dq: &'a mut [f64],
    dv: &'a mut [f64],
    dfda: &'a mut [Force],
    dfdq: &'a mut [Force],
    dfdv: &'a mut [Force],
    dytj: &'a mut [Vec3],
}

impl Out<'_> {
    /// The row and column of one-dof joint `k` (velocity index) over its subtree's indices
    /// `k..end`: `j` its world subspace, `ov` the velocity of the body it moves, `ov_par`
    /// and `oa_par` the velocity and acceleration (gravity included) of its parent body,
    /// `node` the subtree totals.
    #[inline]
    fn column(
        &mut self,
        k: usize,
        end: usize,
        j: &Motion,
        ov: &Motion,
        ov_par: &Motion,
        oa_par: &Motion,
        node: &Node<'_>,
    ) {
        let nv = self.nv;
        // ∂v/∂q_k, ∂a/∂q_k, ∂a/∂v_k of the body moved by joint k.
        let dvdq = ov_par.cross(j);
        let dadq = oa_par.cross(j) + ov_par.cross(&dvdq);
        let dadv = ov.cross(j) + dvdq;
        self.dfda[k] = node.y.mul(j);
        self.dfdq[k] = node.y.mul(&dadq) + node.doy(&dvdq);
        self.dfdv[k] = node.doy(j) + node.y.mul(&dadv);
        // Row k over the subtree (own column first): τ_k = J_kᵀ f_k.
        for c in k..end {
            let x = j.dot(&self.dfda[c]);
            self.m[c * nv + k] = x;
            self.m[k * nv + c] = x;
            self.dq[c * nv + k] = j.dot(&self.dfdq[c]);
            self.dv[c * nv + k] = j.dot(&self.dfdv[c]);
        }
        // Column k over the strict descendants' rows.
        for c in k + 1..end {
            self.dq[k * nv + c] = dadq.dot(&self.dfda[c]) + self.dytj[c].dot(&dvdq.angular);
            self.dv[k * nv + c] = dadv.dot(&self.dfda[c]) + self.dytj[c].dot(&j.angular);
        }
        // For the ancestors: the subtree force is carried along by J_k, and dYᵀ J_k.
        self.dfdq[k] += j.cross_force(node.of);
        self.dytj[k] = node.doy_lin.cross(&j.linear) * 2.0 + node.doy_ang.transpose() * j.angular;
    }

    /// The free-flyer's six columns (one joint whose parent is the world, at rest, with
    /// acceleration `ag`): rows `0..6` over every index, and columns `0..6` over the rows
    /// of the joints.
    fn free_flyer(&mut self, root_s: &[Motion; 6], ov: &Motion, ag: &Motion, node: &Node<'_>) {
        let nv = self.nv;
        let mut dadq = [Motion::ZERO; 6];
        let mut dadv = [Motion::ZERO; 6];
        for c in 0..6 {
            let j = &root_s[c];
            dadq[c] = ag.cross(j);
            dadv[c] = ov.cross(j);
            self.dfda[c] = node.y.mul(j);
            self.dfdq[c] = node.y.mul(&dadq[c]);
            self.dfdv[c] = node.doy(j) + node.y.mul(&dadv[c]);
        }
        for r in 0..6 {
            let j = &root_s[r];
            for c in 0..nv {
                let x = j.dot(&self.dfda[c]);
                self.m[c * nv + r] = x;
                self.m[r * nv + c] = x;
                self.dq[c * nv + r] = j.dot(&self.dfdq[c]);
                self.dv[c * nv + r] = j.dot(&self.dfdv[c]);
            }
        }
        for c in 0..6 {
            for r in 6..nv {
                self.dq[c * nv + r] = dadq[c].dot(&self.dfda[r]);
                self.dv[c * nv + r] =
                    dadv[c].dot(&self.dfda[r]) + self.dytj[r].dot(&root_s[c].angular);
            }
        }
    }
}

//! The composite-rigid-body algorithm in local coordinates (Featherstone §6.2, Table 6.2;
//! Pinocchio's `LOCAL` convention), behind [`super::crba`] and [`super::crba_nle`].
//!
//! Each composite inertia `Ic_i` is kept in its body's frame and moved to the parent's
//! across one joint; the forces `F_j = Ic_j S_j` of a subtree travel up the tree together
//! (Pinocchio's force set `Fcrb`), and row `i` of `M` is read off them in joint `i`'s frame,
//! where `S_i` is one coordinate axis for most joints. Bodies are numbered depth-first, so a
//! subtree is a contiguous range of bodies (`Model::subtree_end`) and of columns of `M`,
//! which gives branch-induced sparsity (§6.3) for free: only ancestor–descendant pairs are
//! visited.
//!
//! The force set is stored two bodies to a [`ForcePair`], component by component, so that
//! moving it across a joint is one two-lane operation per component for two forces (SSE2
//! on any x86-64); a composite inertia is its ten numbers ([`Composite`]).

use nalgebra::Matrix3;

use super::model::{Data, JointAxis, Model, RootJoint};
use super::spatial::{Inertia, Vec3};

/// Two `f64` lanes, operated on lane by lane (one two-lane vector instruction each where
/// the target has them).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct Lanes(pub(crate) [f64; 2]);

impl Lanes {
    #[inline(always)]
    fn splat(x: f64) -> Lanes {
        Lanes([x, x])
    }
}

impl std::ops::Add for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn add(self, o: Lanes) -> Lanes {
        Lanes([self.0[0] + o.0[0], self.0[1] + o.0[1]])
    }
}

impl std::ops::Sub for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn sub(self, o: Lanes) -> Lanes {
        Lanes([self.0[0] - o.0[0], self.0[1] - o.0[1]])
    }
}

impl std::ops::Mul for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn mul(self, o: Lanes) -> Lanes {
        Lanes([self.0[0] * o.0[0], self.0[1] * o.0[1]])
    }
}

/// The forces of bodies `2b` and `2b + 1` (lanes 0 and 1), component by component:
/// `(f_x, f_y, f_z, n_x, n_y, n_z)`, in Pinocchio's linear-then-angular order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct ForcePair(pub(crate) [Lanes; 6]);

/// A 3-vector broadcast to both lanes.
type Lanes3 = [Lanes; 3];

#[inline(always)]
fn splat3(v: &[f64; 3]) -> Lanes3 {
    [Lanes::splat(v[0]), Lanes::splat(v[1]), Lanes::splat(v[2])]
}

/// `n + t × f`, lane by lane, in the order of `nalgebra`'s cross product.
#[inline(always)]
fn add_moment(n: &mut Lanes3, t: &Lanes3, f: &Lanes3) {
    n[0] = n[0] + (t[1] * f[2] - t[2] * f[1]);
    n[1] = n[1] + (t[2] * f[0] - t[0] * f[2]);
    n[2] = n[2] + (t[0] * f[1] - t[1] * f[0]);
}

impl ForcePair {
    #[inline(always)]
    fn split(&self) -> (Lanes3, Lanes3) {
        let c = &self.0;
        ([c[0], c[1], c[2]], [c[3], c[4], c[5]])
    }

    #[inline(always)]
    fn join(f: Lanes3, n: Lanes3) -> ForcePair {
        ForcePair([f[0], f[1], f[2], n[0], n[1], n[2]])
    }

    /// Across a joint whose placement is a turn of `(sin, cos)` about coordinate axis `A`
    /// and a translation `t`: the two components across the axis turn, then `n += t × f`.
    #[inline(always)]
    fn turned<const A: usize>(&self, sin: Lanes, cos: Lanes, t: &Lanes3) -> ForcePair {
        let (u, w) = ((A + 1) % 3, (A + 2) % 3);
        let (mut f, mut n) = self.split();
        let (fu, fw) = (f[u], f[w]);
        f[u] = cos * fu - sin * fw;
        f[w] = sin * fu + cos * fw;
        let (nu, nw) = (n[u], n[w]);
        n[u] = cos * nu - sin * nw;
        n[w] = sin * nu + cos * nw;
        add_moment(&mut n, t, &f);
        ForcePair::join(f, n)
    }

    /// Across a pure translation `t`: `n += t × f`.
    #[inline(always)]
    fn translated(&self, t: &Lanes3) -> ForcePair {
        let (f, mut n) = self.split();
        add_moment(&mut n, t, &f);
        ForcePair::join(f, n)
    }

    /// Across any placement `(R, t)` (`r` row-major, `r[3k + l] = R_kl`):
    /// `(R f, R n + t × R f)`.
    #[inline(always)]
    fn moved(&self, r: &[Lanes; 9], t: &Lanes3) -> ForcePair {
        let (f, n) = self.split();
        let rot = |v: &Lanes3| {
            [
                r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
                r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
                r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
            ]
        };
        let f = rot(&f);
        let mut n = rot(&n);
        add_moment(&mut n, t, &f);
        ForcePair::join(f, n)
    }

    /// One body's force `(linear, angular)` into lane `lane`, the other lane kept.
    #[inline(always)]
    fn set_lane(&mut self, lane: usize, force: &[f64; 6]) {
        // Constant lane indices: a lane index known only at run time sends the pair
        // through the stack.
        if lane == 0 {
            for (c, x) in self.0.iter_mut().zip(force) {
                *c = Lanes([*x, c.0[1]]);
            }
        } else {
            for (c, x) in self.0.iter_mut().zip(force) {
                *c = Lanes([c.0[0], *x]);
            }
        }
    }

    /// One body's force out of lane `lane`.
    #[inline(always)]
    fn lane(&self, lane: usize) -> [f64; 6] {
        std::array::from_fn(|k| self.0[k].0[lane])
    }

    /// `Sᵀ F` for both lanes.
    #[inline(always)]
    fn project(&self, row: &Row) -> Lanes {
        let c = &self.0;
        match *row {
            Row::Component { index, sign } => Lanes::splat(sign) * c[index],
            Row::Dot { offset, axis } => {
                let a = splat3(&axis);
                a[0] * c[offset] + a[1] * c[offset + 1] + a[2] * c[offset + 2]
            }
        }
    }
}

/// The index of `I_ab` in [`Composite::rotational`]: `(xx, yy, zz, xy, xz, yz)`.
const fn sym(a: usize, b: usize) -> usize {
    if a == b { a } else { 2 + a + b }
}

/// A composite inertia about its frame's origin, in its axes, in ten numbers (Featherstone
/// §2.13): mass `m`, first moment `h = m c`, and the rotational inertia about the origin
/// `I_O` as `(xx, yy, zz, xy, xz, yz)`. The spatial matrix is `[[m 1, −[h]×], [[h]×, I_O]]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Composite {
    mass: f64,
    first_moment: [f64; 3],
    rotational: [f64; 6],
}

impl std::ops::AddAssign for Composite {
    #[inline(always)]
    fn add_assign(&mut self, o: Composite) {
        self.mass += o.mass;
        for k in 0..3 {
            self.first_moment[k] += o.first_moment[k];
        }
        for k in 0..6 {
            self.rotational[k] += o.rotational[k];
        }
    }
}

impl Composite {
    /// A body's inertia about its frame's origin (eq. 2.63): `(m, m c, I_c + m (|c|² 1 −
    /// c cᵀ))`.
    pub(crate) fn about_origin(body: &Inertia) -> Composite {
        let w = body.about_origin();
        let i = &w.rotational;
        Composite {
            mass: w.mass,
            first_moment: w.first_moment.into(),
            rotational: [
                i[(0, 0)],
                i[(1, 1)],
                i[(2, 2)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 2)],
            ],
        }
    }

    #[inline(always)]
    fn i(&self, a: usize, b: usize) -> f64 {
        self.rotational[sym(a, b)]
    }

    /// `I a`.
    #[inline(always)]
    fn rotational_mul(&self, a: &Vec3) -> Vec3 {
        Vec3::new(
            self.i(0, 0) * a.x + self.i(0, 1) * a.y + self.i(0, 2) * a.z,
            self.i(0, 1) * a.x + self.i(1, 1) * a.y + self.i(1, 2) * a.z,
            self.i(0, 2) * a.x + self.i(1, 2) * a.y + self.i(2, 2) * a.z,
        )
    }

    /// `Ic S` for a joint's subspace in its own frame: `(a × h, I a)` for a hinge about `a`
    /// (through the frame's origin), `(m a, h × a)` for a slider along `a`; `(linear,
    /// angular)`.
    #[inline(always)]
    fn subspace_force(&self, axis: &JointAxis) -> [f64; 6] {
        let [hx, hy, hz] = self.first_moment;
        let m = self.mass;
        let col = |k: usize| [self.i(0, k), self.i(1, k), self.i(2, k)];
        let join = |l: [f64; 3], a: [f64; 3]| [l[0], l[1], l[2], a[0], a[1], a[2]];
        match *axis {
            JointAxis::RevoluteX => join([0.0, -hz, hy], col(0)),
            JointAxis::RevoluteY => join([hz, 0.0, -hx], col(1)),
            JointAxis::RevoluteZ => join([-hy, hx, 0.0], col(2)),
            JointAxis::Revolute(a) => {
                let h = Vec3::from(self.first_moment);
                join(a.cross(&h).into(), self.rotational_mul(&a).into())
            }
            JointAxis::PrismaticX => join([m, 0.0, 0.0], [0.0, hz, -hy]),
            JointAxis::PrismaticY => join([0.0, m, 0.0], [-hz, 0.0, hx]),
            JointAxis::PrismaticZ => join([0.0, 0.0, m], [hy, -hx, 0.0]),
            JointAxis::Prismatic(a) => {
                let h = Vec3::from(self.first_moment);
                join((a * m).into(), h.cross(&a).into())
            }
        }
    }

    /// The same inertia in the frame turned by `(sin, cos)` about coordinate axis `A`
    /// (the frame it is expressed in, seen from the parent): with `(u, w)` the axes after
    /// `A` cyclically, `I'_uu = c² I_uu − 2cs I_uw + s² I_ww`, `I'_uw = cs (I_uu − I_ww) +
    /// (c² − s²) I_uw`, `I'_uA = c I_uA − s I_wA`, …
    #[inline(always)]
    fn turned<const A: usize>(&self, s: f64, c: f64) -> Composite {
        let (u, w) = ((A + 1) % 3, (A + 2) % 3);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let (iuu, iww, iuw) = (self.i(u, u), self.i(w, w), self.i(u, w));
        let (iua, iwa) = (self.i(u, A), self.i(w, A));
        let mut r = [0.0; 6];
        let cross = 2.0 * cs * iuw;
        r[sym(u, u)] = cc * iuu - cross + ss * iww;
        r[sym(w, w)] = ss * iuu + cross + cc * iww;
        r[sym(u, w)] = cs * (iuu - iww) + (cc - ss) * iuw;
        r[sym(u, A)] = c * iua - s * iwa;
        r[sym(w, A)] = s * iua + c * iwa;
        r[sym(A, A)] = self.i(A, A);
        let h = self.first_moment;
        let mut hr = h;
        hr[u] = c * h[u] - s * h[w];
        hr[w] = s * h[u] + c * h[w];
        Composite {
            mass: self.mass,
            first_moment: hr,
            rotational: r,
        }
    }

    /// The same inertia in the frame rotated by `R` (row-major): `(m, R h, R I Rᵀ)`.
    #[inline(always)]
    fn rotated(&self, r: &[f64; 9]) -> Composite {
        let h = self.first_moment;
        let row = |k: usize| [r[3 * k], r[3 * k + 1], r[3 * k + 2]];
        let rh = |k: usize| {
            let rk = row(k);
            rk[0] * h[0] + rk[1] * h[1] + rk[2] * h[2]
        };
        // A = R I (row k of A is row k of R times I), then (A Rᵀ)_kl = A_k · R_l.
        let a = |k: usize| {
            let rk = row(k);
            std::array::from_fn::<f64, 3, _>(|l| {
                rk[0] * self.i(0, l) + rk[1] * self.i(1, l) + rk[2] * self.i(2, l)
            })
        };
        let (a0, a1, a2) = (a(0), a(1), a(2));
        let dot = |x: &[f64; 3], l: usize| {
            let rl = row(l);
            x[0] * rl[0] + x[1] * rl[1] + x[2] * rl[2]
        };
        Composite {
            mass: self.mass,
            first_moment: [rh(0), rh(1), rh(2)],
            rotational: [
                dot(&a0, 0),
                dot(&a1, 1),
                dot(&a2, 2),
                dot(&a0, 1),
                dot(&a0, 2),
                dot(&a1, 2),
            ],
        }
    }

    /// The same inertia about the origin of a frame translated by `−t` (the frame it is
    /// expressed in sits at `t`, same axes): `h_P = h + m t`, `I_P = I + 2 (t·h) 1 − (t hᵀ +
    /// h tᵀ) + m (|t|² 1 − t tᵀ)` (the parallel-axis theorem, Featherstone eq. 2.63).
    #[inline(always)]
    fn translated(&self, t: &[f64; 3]) -> Composite {
        let m = self.mass;
        let h = self.first_moment;
        let hp = [h[0] + t[0] * m, h[1] + t[1] * m, h[2] + t[2] * m];
        // Diagonal: t_y (2 h_y + m t_y) + t_z (2 h_z + m t_z) for xx, and so on; off the
        // diagonal: −t_x (h_y + m t_y) − t_y h_x for xy, and so on.
        let g = [h[0] + hp[0], h[1] + hp[1], h[2] + hp[2]];
        let i = &self.rotational;
        Composite {
            mass: m,
            first_moment: hp,
            rotational: [
                i[0] + t[1] * g[1] + t[2] * g[2],
                i[1] + t[0] * g[0] + t[2] * g[2],
                i[2] + t[0] * g[0] + t[1] * g[1],
                i[3] - t[0] * hp[1] - t[1] * h[0],
                i[4] - t[0] * hp[2] - t[2] * h[0],
                i[5] - t[1] * hp[2] - t[2] * h[1],
            ],
        }
    }

    /// `Ic m` for a motion `(v, ω)`: `(m v − h × ω, h × v + I ω)`.
    fn mul(&self, v: &Vec3, w: &Vec3) -> (Vec3, Vec3) {
        let h = Vec3::from(self.first_moment);
        (
            v * self.mass - h.cross(w),
            h.cross(v) + self.rotational_mul(w),
        )
    }
}

/// How CRBA treats one tree joint in its body's frame (fixed at model build): the tree
/// around it, how forces and inertias cross it to the parent's frame, and how `Sᵀ F` is
/// read off a force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LocalJoint {
    /// The parent body.
    parent: usize,
    /// The end of the body's subtree (`Model::subtree_end`).
    end: usize,
    /// Whether forces and inertias cross the joint (not into a fixed base).
    crosses: bool,
    axis: JointAxis,
    crossing: Crossing,
    row: Row,
    /// The tree translation `X_tree`'s `p` `[m]`.
    translation: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Crossing {
    /// A turn about `±e_axis` (`sign`) and the tree translation: `X_tree` without rotation.
    Turn { axis: usize, sign: f64 },
    /// A slide along `axis` and the tree translation: `X_tree` without rotation.
    Slide { axis: [f64; 3] },
    /// Anything else: `X_tree · X_J(q)` as a rotation and a translation.
    General { tree_rotation: Matrix3<f64> },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Row {
    /// `Sᵀ F = sign · F[index]` (`S = ±` a coordinate axis, linear or angular).
    Component { index: usize, sign: f64 },
    /// `Sᵀ F = a · F[offset..offset + 3]` (`offset` 0 for a slider, 3 for a hinge).
    Dot { offset: usize, axis: [f64; 3] },
}

/// `±e_k` as `(k, ±1)`, if `a` is one.
fn coordinate_axis(a: &Vec3) -> Option<(usize, f64)> {
    (0..3).find_map(|k| {
        let e = Vec3::ith(k, 1.0);
        if *a == e {
            Some((k, 1.0))
        } else if *a == -e {
            Some((k, -1.0))
        } else {
            None
        }
    })
}

impl LocalJoint {
    /// The treatment of body `i`'s joint (`i ≥ 1`) in a model whose tree, axes and
    /// placements are built.
    pub(crate) fn new(model: &Model, i: usize) -> LocalJoint {
        let axis = model.axes[i];
        let tree = &model.tree_placement[i];
        let a = axis.axis();
        let revolute = axis.is_revolute();
        let offset = if revolute { 3 } else { 0 };
        let coordinate = coordinate_axis(&a);
        let row = match coordinate {
            Some((k, sign)) => Row::Component {
                index: offset + k,
                sign,
            },
            None => Row::Dot {
                offset,
                axis: a.into(),
            },
        };
        let crossing = match (model.tree_rotation_identity[i], revolute, coordinate) {
            (true, true, Some((axis, sign))) => Crossing::Turn { axis, sign },
            (true, false, _) => Crossing::Slide { axis: a.into() },
            _ => Crossing::General {
                tree_rotation: tree.rotation,
            },
        };
        let parent = model.parent[i];
        LocalJoint {
            parent,
            end: model.subtree_end[i],
            crosses: !(model.root == RootJoint::Fixed && parent == 0),
            axis,
            crossing,
            row,
            translation: tree.translation.into(),
        }
    }
}

/// The joint's rotation `X_tree · X_J(q)` (row-major) for a general crossing, from its
/// `(sin, cos)`.
#[inline(always)]
fn general_rotation(axis: &JointAxis, t: &Matrix3<f64>, (sn, cs): (f64, f64)) -> [f64; 9] {
    let (t0, t1, t2): (Vec3, Vec3, Vec3) =
        (t.column(0).into(), t.column(1).into(), t.column(2).into());
    // X_tree's rotation times a turn about a coordinate axis: two columns mix.
    let r = match *axis {
        JointAxis::RevoluteX => Matrix3::from_columns(&[t0, t1 * cs + t2 * sn, t2 * cs - t1 * sn]),
        JointAxis::RevoluteY => Matrix3::from_columns(&[t0 * cs - t2 * sn, t1, t0 * sn + t2 * cs]),
        JointAxis::RevoluteZ => Matrix3::from_columns(&[t0 * cs + t1 * sn, t1 * cs - t0 * sn, t2]),
        JointAxis::Revolute(a) => t * super::spatial::rotation_about(&a, sn, cs),
        _ => *t,
    };
    std::array::from_fn(|k| r[(k / 3, k % 3)])
}

/// Writes `Sᵢᵀ F` of the forces of bodies `first..end` (`v(pair)` for both lanes of a
/// pair) into column `col` of `M` (rows `col..`, the lower triangle) and row `col` (the
/// upper), `m` column-major; body `k` is column `nvr + k − 1`. The column takes both
/// lanes of a pair at once.
#[inline(always)]
fn write_row(
    m: &mut [f64],
    nv: usize,
    nvr: usize,
    first: usize,
    end: usize,
    pairs: &[ForcePair],
    v: impl Fn(&ForcePair) -> Lanes,
) {
    let col = nvr + first - 1;
    let (head, tail) = m.split_at_mut((col + 1) * nv);
    // Column `col` from row `col` on: body k at k − first.
    let column = &mut head[col * nv + col..col * nv + col + (end - first)];
    // Row `col` from column `col + 1` on: body k at (k − first − 1) nv.
    let row = tail.get_mut(col..).unwrap_or(&mut []);
    let d = v(&pairs[first / 2]).0;
    // The diagonal, and the other lane of its pair if that is in the subtree.
    column[0] = d[first % 2];
    let mut k = first + 1;
    if first.is_multiple_of(2) && k < end {
        column[1] = d[1];
        row[0] = d[1];
        k += 1;
    }
    // Whole pairs: bodies k (even) and k + 1.
    while k + 1 < end {
        let x = v(&pairs[k / 2]).0;
        let j = k - first;
        column[j..j + 2].copy_from_slice(&x);
        row[(j - 1) * nv] = x[0];
        row[j * nv] = x[1];
        k += 2;
    }
    if k < end {
        let x = v(&pairs[k / 2]).0[0];
        let j = k - first;
        column[j] = x;
        row[(j - 1) * nv] = x;
    }
}

/// [`ForcePair::moved`] as a call: inlined into [`cross_set`]'s loop, it is vectorised
/// across loop iterations (lane by lane, gathering them), which costs more than it saves.
#[inline(never)]
fn moved(f: &ForcePair, r: &[Lanes; 9], t: &Lanes3) -> ForcePair {
    f.moved(r, t)
}

/// Moves the forces of bodies `first..end` across a joint by `act`. A pair that holds
/// body `first − 1` moves it too (it has not been formed yet: it is overwritten later);
/// a pair that holds body `end` keeps it.
#[inline(always)]
fn cross_set(
    first: usize,
    end: usize,
    pairs: &mut [ForcePair],
    act: impl Fn(&ForcePair) -> ForcePair,
) {
    // Pairs first / 2 .. end / 2 hold bodies of the subtree (or body first − 1) only.
    let full = end / 2;
    for pair in &mut pairs[first / 2..full] {
        *pair = act(pair);
    }
    if end % 2 == 1 {
        // Lane 1 is body `end`, outside the subtree.
        let pair = &mut pairs[full];
        let mut moved = act(pair);
        for k in 0..6 {
            moved.0[k].0[1] = pair.0[k].0[1];
        }
        *pair = moved;
    }
}

/// CRBA in local coordinates after the joints' sines and cosines are in [`Data`] (see
/// [`super::crba`]): `M` in [`Data::M`], both triangles.
#[allow(non_snake_case)] // M is the standard name.
pub(super) fn crba_local(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.parent.len();
    let nv = model.nv;
    let nvr = model.root.nv();
    let angles = &q[model.root.nq()..];
    let ycrb = &mut data.ycrb[..n];
    ycrb.copy_from_slice(&model.origin_inertias);
    let m = data.M.as_mut_slice();
    let pairs = &mut data.crba_f[..];
    for i in (1..n).rev() {
        let joint = &model.local_joints[i - 1];
        let yi = ycrb[i];
        let end = joint.end;
        pairs[i / 2].set_lane(i % 2, &yi.subspace_force(&joint.axis));
        write_row(m, nv, nvr, i, end, pairs, |p| p.project(&joint.row));
        if !joint.crosses {
            continue;
        }
        // Across joint i: the subtree's forces and its composite inertia into the parent.
        let (sn, cs) = data.sin_cos[i - 1];
        let t = joint.translation;
        let y = match joint.crossing {
            Crossing::Turn { axis, sign } => {
                let sn = sign * sn;
                let (s, c) = (Lanes::splat(sn), Lanes::splat(cs));
                let tl = splat3(&t);
                match axis {
                    0 => {
                        cross_set(i, end, pairs, |f| f.turned::<0>(s, c, &tl));
                        yi.turned::<0>(sn, cs)
                    }
                    1 => {
                        cross_set(i, end, pairs, |f| f.turned::<1>(s, c, &tl));
                        yi.turned::<1>(sn, cs)
                    }
                    _ => {
                        cross_set(i, end, pairs, |f| f.turned::<2>(s, c, &tl));
                        yi.turned::<2>(sn, cs)
                    }
                }
                .translated(&t)
            }
            Crossing::Slide { axis } => {
                let qi = angles[i - 1];
                let t = [
                    t[0] + axis[0] * qi,
                    t[1] + axis[1] * qi,
                    t[2] + axis[2] * qi,
                ];
                let tl = splat3(&t);
                cross_set(i, end, pairs, |f| f.translated(&tl));
                yi.translated(&t)
            }
            Crossing::General { tree_rotation } => {
                let r = general_rotation(&joint.axis, &tree_rotation, (sn, cs));
                let t = if joint.axis.is_revolute() {
                    t
                } else {
                    // A slider in a rotated joint frame: X_tree's p + R_tree a q.
                    let d = tree_rotation * (joint.axis.axis() * angles[i - 1]);
                    [t[0] + d.x, t[1] + d.y, t[2] + d.z]
                };
                let rl: [Lanes; 9] = std::array::from_fn(|k| Lanes::splat(r[k]));
                let tl = splat3(&t);
                cross_set(i, end, pairs, |f| moved(f, &rl, &tl));
                yi.rotated(&r).translated(&t)
            }
        };
        ycrb[joint.parent] += y;
    }
    // The root's rows: the forces are in the base frame now.
    let y0 = &data.ycrb[0];
    let force = |k: usize| pairs[k / 2].lane(k % 2);
    match model.root {
        RootJoint::FreeFlyer => {
            // Body k's force is column nvr + k − 1 of rows 0..6 and, transposed, row
            // nvr + k − 1 of columns 0..6, where the two bodies of a pair are adjacent.
            let (base, rest) = m.split_at_mut(nvr * nv);
            for (k, column) in (1..n).zip(rest.chunks_exact_mut(nv)) {
                let f = &pairs[k / 2].0;
                let lane = k % 2;
                for (x, c) in column[..6].iter_mut().zip(f) {
                    *x = c.0[lane];
                }
            }
            for (r, column) in base.chunks_exact_mut(nv).enumerate() {
                // Column r (a base dof) below the base block: component r of bodies 1...
                let Some((first, others)) = column[nvr..].split_first_mut() else {
                    break;
                };
                *first = pairs[0].0[r].0[1];
                let mut chunks = others.chunks_exact_mut(2);
                for (x, pair) in (&mut chunks).zip(&pairs[1..]) {
                    x.copy_from_slice(&pair.0[r].0);
                }
                if let [x] = chunks.into_remainder() {
                    *x = pairs[n / 2].0[r].0[0];
                }
            }
            // The whole robot's inertia in the base frame: [[m 1, −[h]×], [[h]×, I]].
            let [hx, hy, hz] = y0.first_moment;
            let mass = y0.mass;
            let i = |a, b| y0.i(a, b);
            let block = [
                [mass, 0.0, 0.0, 0.0, hz, -hy],
                [0.0, mass, 0.0, -hz, 0.0, hx],
                [0.0, 0.0, mass, hy, -hx, 0.0],
                [0.0, -hz, hy, i(0, 0), i(0, 1), i(0, 2)],
                [hz, 0.0, -hx, i(1, 0), i(1, 1), i(1, 2)],
                [-hy, hx, 0.0, i(2, 0), i(2, 1), i(2, 2)],
            ];
            for (c, column) in block.iter().enumerate() {
                m[c * nv..c * nv + 6].copy_from_slice(column);
            }
        }
        RootJoint::Planar => {
            // The planar root's subspace in the base frame: the world's x and y
            // translations seen from the base axes, and the rotation about the base's z.
            let (s, c) = q[2].sin_cos();
            let sub = [
                [c, -s, 0.0, 0.0, 0.0, 0.0],
                [s, c, 0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            ];
            let dot = |a: &[f64; 6], b: &[f64; 6]| {
                (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
                    + (a[3] * b[3] + a[4] * b[4] + a[5] * b[5])
            };
            for (col, k) in (nvr..nv).zip(1..n) {
                let f = force(k);
                for (r, s) in sub.iter().enumerate() {
                    let x = dot(s, &f);
                    m[col * nv + r] = x;
                    m[r * nv + col] = x;
                }
            }
            for (l, sl) in sub.iter().enumerate() {
                let (fl, fa) = y0.mul(
                    &Vec3::new(sl[0], sl[1], sl[2]),
                    &Vec3::new(sl[3], sl[4], sl[5]),
                );
                let f = [fl.x, fl.y, fl.z, fa.x, fa.y, fa.z];
                for (r, s) in sub.iter().enumerate() {
                    m[l * nv + r] = dot(s, &f);
                }
            }
        }
        RootJoint::Fixed => {}
    }
}

impl Composite {
    /// The spatial matrix `[[m 1, −[h]×], [[h]×, I_O]]` (for the tests).
    #[cfg(test)]
    fn matrix(&self) -> super::spatial::SpatialMatrix {
        let w = super::spatial::WorldInertia {
            mass: self.mass,
            first_moment: Vec3::from(self.first_moment),
            rotational: Matrix3::from_fn(|a, b| self.i(a, b)),
        };
        w.matrix()
    }
}

#[cfg(test)]
mod tests {
    use super::super::spatial::Placement;
    use super::*;

    #[test]
    fn composite_crossings_equal_the_spatial_transform() {
        let body = Inertia {
            mass: 2.5,
            com: Vec3::new(0.1, -0.05, 0.2),
            rotational: Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2),
        };
        let y = Composite::about_origin(&body);
        let x = Placement::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.7, 1.1]);
        let r: [f64; 9] = std::array::from_fn(|k| x.rotation[(k / 3, k % 3)]);
        let got = y.rotated(&r).translated(&x.translation.into()).matrix();
        let want = body.to_world(&x).matrix();
        assert!((got - want).amax() < 1e-14);
        let (s, c) = 0.7f64.sin_cos();
        for (a, turned) in [
            (Vec3::x(), y.turned::<0>(s, c)),
            (Vec3::y(), y.turned::<1>(s, c)),
            (Vec3::z(), y.turned::<2>(s, c)),
        ] {
            let p = Placement::new(
                super::super::spatial::rotation_about(&a, s, c),
                Vec3::zeros(),
            );
            assert!((turned.matrix() - body.to_world(&p).matrix()).amax() < 1e-14);
        }
    }
}

#[cfg(test)]
mod joint_frame_tests {
    use super::super::{RootJoint, crba, rnea};
    use super::*;

    /// A robot with every kind of joint frame `LocalJoint` treats: quarter turns of the
    /// joint frame (an `rpy` of `±π/2`, which leaves `6e-17` where `0` is meant), hinges
    /// about a negative axis in a plain and in a turned joint frame, an oblique slider and an oblique hinge
    /// in rotated joint frames, a quarter-turn hinge under the oblique one, and a second
    /// branch from the base.
    const URDF: &str = r#"<robot name="crba_frames">
      <link name="base"><inertial><origin xyz="0.02 -0.01 0.03" rpy="0.1 -0.2 0.3"/>
        <mass value="20"/>
        <inertia ixx="2.1" ixy="0.1" ixz="-0.05" iyy="1.9" iyz="0.07" izz="2.4"/></inertial></link>
      <joint name="quarter_y" type="revolute"><parent link="base"/><child link="l1"/>
        <origin xyz="0.4 0.1 0.2" rpy="0 1.5707963267948966 0"/><axis xyz="0 0 1"/></joint>
      <link name="l1"><inertial><origin xyz="0.01 0.03 0.1" rpy="0.2 0 0.1"/><mass value="2"/>
        <inertia ixx="0.03" ixy="0.002" ixz="0.001" iyy="0.025" iyz="-0.003" izz="0.02"/></inertial></link>
      <joint name="plain_negative" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0 0 0.15"/><axis xyz="0 -1 0"/></joint>
      <link name="l2"><inertial><origin xyz="0.02 -0.01 0.12"/><mass value="1.5"/>
        <inertia ixx="0.02" ixy="-0.001" ixz="0.002" iyy="0.018" iyz="0.001" izz="0.01"/></inertial></link>
      <joint name="quarter_x_negative" type="revolute"><parent link="l2"/><child link="l3"/>
        <origin xyz="0 0.02 0.2" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 -1"/></joint>
      <link name="l3"><inertial><origin xyz="0.03 0.05 0.01"/><mass value="1.2"/>
        <inertia ixx="0.012" ixy="0.001" ixz="0" iyy="0.01" iyz="0.002" izz="0.008"/></inertial></link>
      <joint name="oblique_slide" type="prismatic"><parent link="l3"/><child link="l4"/>
        <origin xyz="0.1 0 0.05" rpy="0.3 -0.4 0.5"/><axis xyz="0.6 0.8 0"/>
        <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
      <link name="l4"><inertial><origin xyz="0.04 0 -0.02" rpy="0 0.3 0"/><mass value="0.8"/>
        <inertia ixx="0.006" ixy="0.0005" ixz="-0.0004" iyy="0.005" iyz="0.0003" izz="0.004"/></inertial></link>
      <joint name="oblique_hinge" type="revolute"><parent link="l4"/><child link="l5"/>
        <origin xyz="0.08 0.01 0" rpy="0.2 0.1 0"/><axis xyz="1 1 0"/></joint>
      <link name="l5"><inertial><origin xyz="0.05 0.01 0.02"/><mass value="0.6"/>
        <inertia ixx="0.004" ixy="0.0002" ixz="0.0001" iyy="0.003" iyz="-0.0002" izz="0.002"/></inertial></link>
      <joint name="quarter_z" type="revolute"><parent link="l5"/><child link="l6"/>
        <origin xyz="0.06 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 1"/></joint>
      <link name="l6"><inertial><origin xyz="0.02 0.02 0.01"/><mass value="0.4"/>
        <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.002" iyz="0.0001" izz="0.001"/></inertial></link>
      <joint name="branch_quarter" type="revolute"><parent link="base"/><child link="r1"/>
        <origin xyz="-0.3 -0.4 0.1" rpy="0 0 -1.5707963267948966"/><axis xyz="1 0 0"/></joint>
      <link name="r1"><inertial><origin xyz="0.1 0.01 0"/><mass value="1.8"/>
        <inertia ixx="0.01" ixy="0.001" ixz="0.002" iyy="0.03" iyz="0" izz="0.03"/></inertial></link>
      <joint name="branch_slide" type="prismatic"><parent link="r1"/><child link="r2"/>
        <origin xyz="0.3 0 0" rpy="0 -1.5707963267948966 0"/><axis xyz="0 -1 0"/>
        <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
      <link name="r2"><inertial><origin xyz="0.05 0 0.01"/><mass value="0.7"/>
        <inertia ixx="0.003" ixy="0" ixz="0.0002" iyy="0.004" iyz="0" izz="0.004"/></inertial></link>
    </robot>"#;

    /// `M` from the local CRBA equals `M` column by column from the world-frame RNEA
    /// (`M e_k = τ(q, 0, e_k)` with zero gravity, Featherstone §5.3), for every root.
    #[test]
    fn local_crba_gives_the_mass_matrix_of_rnea_on_every_joint_frame() {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
            let model = Model::from_urdf_str(URDF, root).unwrap();
            let mut data = Data::new(&model);
            let nv = model.nv();
            for state in 0..5 {
                let mut q = model.neutral();
                let nqr = model.root.nq();
                for (k, x) in q.iter_mut().enumerate().skip(nqr) {
                    *x = 0.3 + 0.7 * ((state * 7 + k * 3) as f64).sin();
                }
                if root == RootJoint::FreeFlyer {
                    let rot = [0.3, -0.2, 0.5 + 0.1 * state as f64, 0.8];
                    let norm = rot.iter().map(|x| x * x).sum::<f64>().sqrt();
                    for (x, r) in q.as_mut_slice()[3..7].iter_mut().zip(rot) {
                        *x = r / norm;
                    }
                } else if root == RootJoint::Planar {
                    q[2] = 0.7 + state as f64;
                }
                let m = crba(&model, &mut data, q.as_slice()).clone();
                let zero = vec![0.0; nv];
                let mut worst = 0.0f64;
                for k in 0..nv {
                    let mut a = zero.clone();
                    a[k] = 1.0;
                    let tau = rnea(&model, &mut data, q.as_slice(), &zero, &a);
                    for r in 0..nv {
                        worst = worst.max((m[(r, k)] - tau[r]).abs());
                    }
                }
                assert!(worst < 1e-12, "{root:?} state {state}: {worst:e}");
            }
        }
    }
}

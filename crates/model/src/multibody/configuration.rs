//! The configuration space: `q ⊕ v` (integrate) and `q1 ⊖ q0` (difference), exactly as
//! Pinocchio's `integrate` and `difference` — the free-flyer on SE(3), the planar base and
//! the joints on vector spaces.

use nalgebra::{UnitQuaternion, Vector3};

use super::model::{Model, RootJoint};
use super::spatial::{Vec3, skew};

/// `exp` on SO(3)×ℝ³ as used by SE(3): the rotation `exp([ω]×)` and `V(ω) v`, the
/// translation of `exp6((v, ω))` (Pinocchio `exp6`), with series near `ω = 0`.
fn se3_exp(v: &Vec3, w: &Vec3) -> (UnitQuaternion<f64>, Vec3) {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let rot = UnitQuaternion::from_scaled_axis(*w);
    // V = 1 + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×².
    // `1 − cos θ = 2 sin²(θ/2)`: no cancellation in `a` just above the series' range; one
    // `sin_cos` of `θ/2` gives `sin θ = 2 sin(θ/2) cos(θ/2)` as well.
    let (a, b) = if t < 1e-4 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let (sh, ch) = (0.5 * t).sin_cos();
        (2.0 * sh * sh / t2, (t - 2.0 * sh * ch) / (t2 * t))
    };
    let k = skew(w);
    let trans = v + k * v * a + k * (k * v) * b;
    (rot, trans)
}

/// `log` on SE(3): the twist `(v, ω)` with `exp6((v, ω)) = (R, p)`, for `R` given as a unit
/// quaternion (Pinocchio `log6`).
fn se3_log(rot: &UnitQuaternion<f64>, p: &Vec3) -> (Vec3, Vec3) {
    // Shortest rotation: w ≥ 0.
    let q = rot.quaternion();
    let (qv, qw) = if q.w < 0.0 {
        (-q.imag(), -q.w)
    } else {
        (q.imag(), q.w)
    };
    let s = qv.norm();
    let t = 2.0 * s.atan2(qw);
    let w: Vec3 = if s < 1e-12 { qv * 2.0 } else { qv * (t / s) };
    // V⁻¹ = 1 − ½ [ω]× + (1/θ²)(1 − θ sin θ / (2 (1 − cos θ))) [ω]×², the fraction written
    // as (θ/2) cot(θ/2): the quotient of `sin θ` by `1 − cos θ` loses ~1e-9 of `v` near
    // θ = 2e-4, this form only rounding.
    let t2 = t * t;
    let c2 = if t < 1e-4 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let (sh, ch) = (0.5 * t).sin_cos();
        (1.0 - 0.5 * t * ch / sh) / t2
    };
    let k = skew(&w);
    let v = p - k * p * 0.5 + k * (k * p) * c2;
    (v, w)
}

/// `q_out = q ⊕ v dt` (Pinocchio `integrate(model, q, v·dt)`): the free-flyer moves by the
/// SE(3) exponential of its base-frame twist, `M1 = M0 · exp6(v dt)`, its quaternion kept
/// on the side of `q`'s (`q_out · q ≥ 0`) and renormalised to first order as Pinocchio
/// does; the planar base and the joints add `v dt`.
///
/// `q`, `q_out` (dim nq), `v` (dim nv).
///
/// # Panics
/// On wrong lengths.
pub fn integrate(model: &Model, q: &[f64], v: &[f64], dt: f64, q_out: &mut [f64]) {
    assert_eq!(
        q.len(),
        model.nq(),
        "q has {} entries, expected nq",
        q.len()
    );
    assert_eq!(
        v.len(),
        model.nv(),
        "v has {} entries, expected nv",
        v.len()
    );
    assert_eq!(q_out.len(), model.nq(), "q_out has {} entries", q_out.len());
    let (nqr, nvr) = (model.root().nq(), model.root().nv());
    match model.root() {
        RootJoint::FreeFlyer => {
            let q0 = nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]);
            let r0 = super::algorithms::quaternion_rotation(q[3], q[4], q[5], q[6]);
            let lin = Vec3::new(v[0], v[1], v[2]) * dt;
            let ang = Vec3::new(v[3], v[4], v[5]) * dt;
            let (dr, dp) = se3_exp(&lin, &ang);
            let p1 = Vec3::new(q[0], q[1], q[2]) + r0 * dp;
            let mut q1 = q0 * dr.quaternion();
            if q1.dot(&q0) < 0.0 {
                q1 = -q1;
            }
            // Pinocchio's firstOrderNormalize: q (3 − |q|²) / 2.
            let k = (3.0 - q1.norm_squared()) * 0.5;
            q_out[0] = p1.x;
            q_out[1] = p1.y;
            q_out[2] = p1.z;
            q_out[3] = q1.i * k;
            q_out[4] = q1.j * k;
            q_out[5] = q1.k * k;
            q_out[6] = q1.w * k;
        }
        RootJoint::Planar | RootJoint::Fixed => {
            for k in 0..nqr {
                q_out[k] = q[k] + v[k] * dt;
            }
        }
    }
    for k in 0..model.joints().len() {
        q_out[nqr + k] = q[nqr + k] + v[nvr + k] * dt;
    }
}

/// `v_out = q1 ⊖ q0` (Pinocchio `difference(model, q0, q1)`): the velocity that takes `q0`
/// to `q1` in unit time, `q0 ⊕ v_out = q1` — for the free-flyer `log6(M0⁻¹ M1)`, for a
/// continuous joint the shortest turn in `(−π, π]`.
///
/// # Panics
/// On wrong lengths.
pub fn difference(model: &Model, q0: &[f64], q1: &[f64], v_out: &mut [f64]) {
    assert_eq!(
        q0.len(),
        model.nq(),
        "q0 has {} entries, expected nq",
        q0.len()
    );
    assert_eq!(
        q1.len(),
        model.nq(),
        "q1 has {} entries, expected nq",
        q1.len()
    );
    assert_eq!(v_out.len(), model.nv(), "v_out has {} entries", v_out.len());
    let (nqr, nvr) = (model.root().nq(), model.root().nv());
    match model.root() {
        RootJoint::FreeFlyer => {
            let quat = |q: &[f64]| {
                UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]))
            };
            let (a, b) = (quat(q0), quat(q1));
            let rel = a.inverse() * b;
            let dp =
                a.inverse() * (Vec3::new(q1[0], q1[1], q1[2]) - Vec3::new(q0[0], q0[1], q0[2]));
            let (lin, ang) = se3_log(&rel, &dp);
            for k in 0..3 {
                v_out[k] = lin[k];
                v_out[3 + k] = ang[k];
            }
        }
        RootJoint::Planar | RootJoint::Fixed => {
            for k in 0..nvr {
                v_out[k] = q1[k] - q0[k];
            }
        }
    }
    for (k, joint) in model.joints().iter().enumerate() {
        let d = q1[nqr + k] - q0[nqr + k];
        v_out[nvr + k] = if joint.kind == super::urdf::UrdfJointType::Continuous {
            // The shortest turn, in (−π, π], as Pinocchio's (cos, sin) joint gives.
            let w = d.rem_euclid(std::f64::consts::TAU);
            if w > std::f64::consts::PI {
                w - std::f64::consts::TAU
            } else {
                w
            }
        } else {
            d
        };
    }
}

/// Renormalises the free-flyer's quaternion of `q` (a no-op for other roots).
pub fn normalize(model: &Model, q: &mut [f64]) {
    if model.root() == RootJoint::FreeFlyer {
        let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        for x in &mut q[3..7] {
            *x /= n;
        }
    }
}

/// The left-trivialised inverse differential of the exponential on the free-flyer's
/// SE(3), applied to `x`: `dexp⁻¹_{−Θ}(x) = x + ½ [Θ, x] + 1/12 [Θ, [Θ, x]]` (exact through
/// third order in `Θ`, which a fourth-order Runge–Kutta–Munthe-Kaas method needs), with
/// the bracket of se(3) `[(v1, ω1), (v2, ω2)] = (ω1 × v2 − ω2 × v1, ω1 × ω2)`.
pub(crate) fn dexp_inv_left(theta: &[f64], x: &mut [f64]) {
    let bracket = |a: &[f64; 6], b: &[f64; 6]| -> [f64; 6] {
        let (va, wa) = (
            Vector3::new(a[0], a[1], a[2]),
            Vector3::new(a[3], a[4], a[5]),
        );
        let (vb, wb) = (
            Vector3::new(b[0], b[1], b[2]),
            Vector3::new(b[3], b[4], b[5]),
        );
        let lin = wa.cross(&vb) - wb.cross(&va);
        let ang = wa.cross(&wb);
        [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    };
    let t: [f64; 6] = std::array::from_fn(|k| theta[k]);
    let x0: [f64; 6] = std::array::from_fn(|k| x[k]);
    let b1 = bracket(&t, &x0);
    let b2 = bracket(&t, &b1);
    for k in 0..6 {
        x[k] = x0[k] + 0.5 * b1[k] + b2[k] / 12.0;
    }
}

//! The analytic derivatives of RNEA and ABA against central differences of our own RNEA
//! and ABA, the configuration moved through `integrate` (`q ⊕ δq`, a free-flyer's base
//! twist in the base frame): every robot of `tests/data/robots`, every root, random states,
//! with and without gravity. A wrong sign, frame or tangent convention is an O(1) error;
//! fourth-order differences agree to ~1e-10 of the matrices' scale.

use nalgebra::{DMatrix, Vector3};
use rand::{RngExt, SeedableRng};
use spacemanip_model::multibody::{self, Data, Model, RootJoint};

use crate::multibody_physics::{random_state, robot};

const ROBOTS: [&str; 5] = [
    "freeflyer_arm3.urdf",
    "paper_planar.urdf",
    "tree_mixed.urdf",
    "two_arm_hub.urdf",
    "arm7_spacecraft.urdf",
];

/// `max |a − b| / max(1, max |b|)`.
fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax() / b.amax().max(1.0)
}

/// Fourth-order central differences (`(8 (f₁ − f₋₁) − (f₂ − f₋₂)) / 12h`) of
/// `f(q ⊕ h e_k, v)` and `f(q, v + h e_k)`, column by column: `(∂f/∂q, ∂f/∂v)`.
fn central_differences(
    model: &Model,
    q: &[f64],
    v: &[f64],
    mut f: impl FnMut(&[f64], &[f64]) -> Vec<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let nv = model.nv();
    let h = 3e-4;
    let mut dq = DMatrix::zeros(nv, nv);
    let mut dv = DMatrix::zeros(nv, nv);
    let mut qs = vec![0.0; model.nq()];
    for k in 0..nv {
        let mut e = vec![0.0; nv];
        e[k] = 1.0;
        for (s, w) in [(1.0, 8.0), (-1.0, -8.0), (2.0, -1.0), (-2.0, 1.0)] {
            multibody::integrate(model, q, &e, s * h, &mut qs);
            let fq = f(&qs, v);
            let mut vs = v.to_vec();
            vs[k] += s * h;
            let fv = f(q, &vs);
            for r in 0..nv {
                dq[(r, k)] += w * fq[r] / (12.0 * h);
                dv[(r, k)] += w * fv[r] / (12.0 * h);
            }
        }
    }
    (dq, dv)
}

#[test]
#[allow(non_snake_case)] // M is the standard name.
fn rnea_and_aba_derivatives_equal_central_differences_on_every_robot_and_root() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(26);
    let mut worst = [0.0f64; 7];
    let mut cases = 0;
    for name in ROBOTS {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
            for gravity in [Vector3::zeros(), Vector3::new(0.4, -0.7, -9.81)] {
                let mut model = robot(name, root);
                model.set_gravity(gravity);
                let mut data = Data::new(&model);
                let nv = model.nv();
                for _ in 0..2 {
                    let (q, v) = random_state(&model, &mut rng, 1.0);
                    let a: Vec<f64> = (0..nv).map(|_| rng.random_range(-2.0..2.0)).collect();
                    let tau: Vec<f64> = (0..nv).map(|_| rng.random_range(-2.0..2.0)).collect();
                    let (dtau_dq, dtau_dv, M) = {
                        let (x, y, z) = multibody::rnea_derivatives(&model, &mut data, &q, &v, &a);
                        (x.clone(), y.clone(), z.clone())
                    };
                    let mut d2 = Data::new(&model);
                    let (fd_q, fd_v) = central_differences(&model, &q, &v, |q, v| {
                        multibody::rnea(&model, &mut d2, q, v, &a)
                            .as_slice()
                            .to_vec()
                    });
                    let crba = multibody::crba(&model, &mut d2, &q).clone();
                    let (ddq_dq, ddq_dv, minv) = {
                        let (x, y, z) = multibody::aba_derivatives(&model, &mut data, &q, &v, &tau);
                        (x.clone(), y.clone(), z.clone())
                    };
                    let ddq = data.ddq().clone();
                    let (fa_q, fa_v) = central_differences(&model, &q, &v, |q, v| {
                        multibody::aba(&model, &mut d2, q, v, &tau)
                            .as_slice()
                            .to_vec()
                    });
                    let aba = multibody::aba(&model, &mut d2, &q, &v, &tau).clone();
                    let errs = [
                        rel_err(&dtau_dq, &fd_q),
                        rel_err(&dtau_dv, &fd_v),
                        rel_err(&M, &crba),
                        rel_err(&ddq_dq, &fa_q),
                        rel_err(&ddq_dv, &fa_v),
                        rel_err(&(&minv * &crba), &DMatrix::identity(nv, nv)),
                        (ddq - aba).amax(),
                    ];
                    let what = [
                        "dtau_dq", "dtau_dv", "M", "ddq_dq", "ddq_dv", "Minv M", "ddq",
                    ];
                    // ABA's differences lose more to rounding than RNEA's (q̈ = M⁻¹ (…));
                    // their worst figure moves with the step (6e-8 at h = 1e-3, 1e-8 at
                    // 3e-4, 6e-8 at 3e-5 on different robots): it is the differences'
                    // error. A wrong sign, frame or convention is O(1).
                    let tols = [1e-8, 1e-8, 1e-12, 1e-6, 1e-6, 1e-10, 1e-12];
                    for (k, e) in errs.iter().enumerate() {
                        worst[k] = worst[k].max(*e);
                        assert!(
                            *e < tols[k],
                            "{name} {root:?} g = {gravity:?}: {} off by {e:.3e}\nours {}\nfd {}",
                            what[k],
                            [&dtau_dq, &dtau_dv, &M, &ddq_dq, &ddq_dv, &minv, &minv][k],
                            [&fd_q, &fd_v, &crba, &fa_q, &fa_v, &crba, &crba][k]
                        );
                    }
                    cases += 1;
                }
            }
        }
    }
    eprintln!(
        "{cases} states: worst relative error dtau_dq {:.1e}, dtau_dv {:.1e}, M {:.1e}, \
         ddq_dq {:.1e}, ddq_dv {:.1e}, Minv M − 1 {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
    );
}

/// `τ` of `rnea_derivatives` is RNEA's, and the ABA derivatives leave `q̈` and `∂τ/∂x` at
/// `a = q̈` (what `aba_derivatives` says it keeps).
#[test]
fn derivatives_keep_tau_and_ddq() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let model = robot("tree_mixed.urdf", RootJoint::FreeFlyer);
    let mut data = Data::new(&model);
    let (q, v) = random_state(&model, &mut rng, 1.0);
    let tau: Vec<f64> = (0..model.nv()).map(|k| 0.1 * k as f64 - 0.3).collect();
    let ddq = multibody::aba(&model, &mut data, &q, &v, &tau).clone();
    let want_tau = multibody::rnea(&model, &mut data, &q, &v, ddq.as_slice()).clone();
    let (want_dq, _) = {
        let (x, y, z) = multibody::rnea_derivatives(&model, &mut data, &q, &v, ddq.as_slice());
        let _ = (y, z);
        (x.clone(), ())
    };
    assert!((data.tau() - &want_tau).amax() < 1e-12);
    assert!((want_tau - nalgebra::DVector::from_column_slice(&tau)).amax() < 1e-10);
    multibody::aba_derivatives(&model, &mut data, &q, &v, &tau);
    assert!((data.ddq() - &ddq).amax() < 1e-14);
    let (ddq_dq, _, minv) = multibody::aba_derivatives(&model, &mut data, &q, &v, &tau);
    let back = -(minv * &want_dq);
    assert!((ddq_dq - back).amax() < 1e-10);
}

/// A frame's velocity `(v_o, ω)` and spatial acceleration at its origin
/// `(a_o − ω × v_o, α)` (from the classical `J a + J̇ v`), world axes, 12 numbers.
fn frame_motion(
    model: &Model,
    data: &mut Data,
    f: usize,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Vec<f64> {
    multibody::forward_kinematics_velocity(model, data, q, v);
    let vel = multibody::frame_velocity(model, data, f);
    let jdv = multibody::frame_jdot_v(model, data, f);
    let ja = multibody::frame_jacobian(model, data, f) * nalgebra::DVector::from_column_slice(a);
    let mut out = Vec::with_capacity(12);
    out.extend(vel.linear.iter());
    out.extend(vel.angular.iter());
    let lin = Vector3::new(ja[0], ja[1], ja[2]) + jdv.linear - vel.angular.cross(&vel.linear);
    out.extend(lin.iter());
    for k in 0..3 {
        out.push(ja[3 + k] + jdv.angular[k]);
    }
    out
}

#[test]
fn frame_acceleration_derivatives_equal_central_differences() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let mut worst = 0.0f64;
    for (name, frames) in [
        (
            "tree_mixed.urdf",
            &["left_ee", "probe", "right_ee", "flap"][..],
        ),
        ("arm7_spacecraft.urdf", &["tool0"][..]),
        ("paper_planar.urdf", &["ee"][..]),
    ] {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
            let mut model = robot(name, root);
            model.set_gravity(Vector3::new(0.0, 0.0, -9.81));
            let mut data = Data::new(&model);
            let mut d2 = Data::new(&model);
            let nv = model.nv();
            for frame in frames {
                let f = model.frame_id(frame).unwrap();
                let (q, v) = random_state(&model, &mut rng, 1.0);
                let a: Vec<f64> = (0..nv).map(|_| rng.random_range(-2.0..2.0)).collect();
                multibody::rnea(&model, &mut data, &q, &v, &a);
                let (v_dq, a_dq, a_dv, a_da) = {
                    let (w, x, y, z) =
                        multibody::frame_acceleration_derivatives(&model, &mut data, f);
                    (w.clone(), x.clone(), y.clone(), z.clone())
                };
                // Rows 0..6: velocity, 6..12: acceleration; as nv-long "outputs" padded.
                let h = 1e-5;
                let mut qp = vec![0.0; model.nq()];
                let mut qm = vec![0.0; model.nq()];
                let mut fd_q = DMatrix::zeros(12, nv);
                let mut fd_v = DMatrix::zeros(12, nv);
                let mut fd_a = DMatrix::zeros(12, nv);
                for k in 0..nv {
                    let mut e = vec![0.0; nv];
                    e[k] = 1.0;
                    multibody::integrate(&model, &q, &e, h, &mut qp);
                    multibody::integrate(&model, &q, &e, -h, &mut qm);
                    let p = frame_motion(&model, &mut d2, f, &qp, &v, &a);
                    let m = frame_motion(&model, &mut d2, f, &qm, &v, &a);
                    let step = |x: &[f64], k: usize, s: f64| {
                        let mut y = x.to_vec();
                        y[k] += s;
                        y
                    };
                    let pv = frame_motion(&model, &mut d2, f, &q, &step(&v, k, h), &a);
                    let mv = frame_motion(&model, &mut d2, f, &q, &step(&v, k, -h), &a);
                    let pa = frame_motion(&model, &mut d2, f, &q, &v, &step(&a, k, h));
                    let ma = frame_motion(&model, &mut d2, f, &q, &v, &step(&a, k, -h));
                    for r in 0..12 {
                        fd_q[(r, k)] = (p[r] - m[r]) / (2.0 * h);
                        fd_v[(r, k)] = (pv[r] - mv[r]) / (2.0 * h);
                        fd_a[(r, k)] = (pa[r] - ma[r]) / (2.0 * h);
                    }
                }
                let top = |m: &DMatrix<f64>| m.rows(0, 6).into_owned();
                let bottom = |m: &DMatrix<f64>| m.rows(6, 6).into_owned();
                let errs = [
                    ("v_dq", rel_err(&v_dq, &top(&fd_q))),
                    ("v_dv", rel_err(&a_da, &top(&fd_v))),
                    ("a_dq", rel_err(&a_dq, &bottom(&fd_q))),
                    ("a_dv", rel_err(&a_dv, &bottom(&fd_v))),
                    ("a_da", rel_err(&a_da, &bottom(&fd_a))),
                ];
                for (what, e) in errs {
                    worst = worst.max(e);
                    assert!(e < 1e-7, "{name} {root:?} {frame}: {what} off by {e:.3e}");
                }
            }
        }
    }
    eprintln!("frame velocity and acceleration derivatives: worst relative error {worst:.1e}");
}

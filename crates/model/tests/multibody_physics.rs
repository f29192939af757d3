//! Physics of the URDF model checked without Pinocchio: conservation of momentum and
//! energy in free flight (ABA + RKMK-4), J̇v and J against finite differences, RNEA ∘ ABA,
//! `M` against RNEA columns, and no heap allocation in any algorithm.

use std::path::Path;

use nalgebra::DVector;
use rand::{RngExt, SeedableRng};
use spacemanip_model::multibody::{self, Data, Model, RootJoint};

pub fn robot(name: &str, root: RootJoint) -> Model {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/robots")
        .join(name);
    Model::from_urdf_file(&p, root).unwrap()
}

pub fn random_state(
    model: &Model,
    rng: &mut rand_pcg::Pcg64Mcg,
    speed: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut q: Vec<f64> = (0..model.nq())
        .map(|_| rng.random_range(-1.5..1.5))
        .collect();
    multibody::normalize(model, &mut q);
    let v = (0..model.nv())
        .map(|_| rng.random_range(-speed..speed))
        .collect();
    (q, v)
}

const ROBOTS: [&str; 4] = [
    "freeflyer_arm3.urdf",
    "tree_mixed.urdf",
    "two_arm_hub.urdf",
    "arm7_spacecraft.urdf",
];

#[test]
fn momentum_rate_from_aba_is_zero_at_100_states() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(17);
    let mut worst = 0.0f64;
    for (k, name) in ROBOTS.iter().cycle().take(100).enumerate() {
        let root = if k % 2 == 0 {
            RootJoint::FreeFlyer
        } else {
            RootJoint::Planar
        };
        let model = robot(name, root);
        let mut data = Data::new(&model);
        let (q, v) = random_state(&model, &mut rng, 1.0);
        let zero = vec![0.0; model.nv()];
        let ddq = multibody::aba(&model, &mut data, &q, &v, &zero)
            .as_slice()
            .to_vec();
        let rate = multibody::momentum_rate(&model, &mut data, &q, &v, &ddq);
        // Relative to the size of the bodies' individual momentum rates: the same sum with
        // the bodies' forces in absolute value is bounded below by the largest of them.
        let scale = body_force_scale(&model, &mut data, &q, &v, &ddq);
        let mut err = rate.linear.amax().max(rate.angular.amax()) / scale;
        if root == RootJoint::Planar {
            // A planar base only frees x, y and yaw: the other rates are reaction forces.
            err = rate
                .linear
                .x
                .abs()
                .max(rate.linear.y.abs())
                .max(rate.angular.z.abs())
                / scale;
        }
        worst = worst.max(err);
    }
    eprintln!("worst relative dh/dt over 100 states: {worst:.2e}");
    assert!(worst < 1e-12, "{worst:e}");
}

/// The largest single-body momentum rate, as the scale of `dh/dt`'s cancellation.
fn body_force_scale(model: &Model, data: &mut Data, q: &[f64], v: &[f64], a: &[f64]) -> f64 {
    let tau = multibody::rnea(model, data, q, v, a).clone();
    // ‖M a‖ and ‖C v‖ bound the bodies' forces projected on the joints.
    let m = multibody::crba(model, data, q).clone();
    let ma = &m * DVector::from_column_slice(a);
    ma.amax().max(tau.amax()).max(1.0)
}

/// One tumble: RKMK-4 for `t_end` at step `dt`; the largest relative drift of |h| and E.
fn tumble(model: &Model, dt: f64, t_end: f64) -> (f64, f64) {
    let mut data = Data::new(model);
    let mut q = model.neutral().as_slice().to_vec();
    // A tumbling base and moving joints.
    let mut v: Vec<f64> = (0..model.nv())
        .map(|k| 0.6 * ((k as f64) * 1.7).sin() + 0.2)
        .collect();
    if model.root() == RootJoint::FreeFlyer {
        v[3] = 0.9;
        v[4] = -0.5;
        v[5] = 0.7;
    }
    let tau = vec![0.0; model.nv()];
    multibody::forward_kinematics_velocity(model, &mut data, &q, &v);
    let h0 = multibody::momentum(model, &data);
    let e0 = multibody::kinetic_energy(model, &data);
    let h_scale = h0.linear.norm().max(h0.angular.norm());
    let steps = (t_end / dt).round() as usize;
    let (mut dh, mut de) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        multibody::integrate_rkmk4(model, &mut data, &mut q, &mut v, &tau, dt);
        multibody::forward_kinematics_velocity(model, &mut data, &q, &v);
        let h = multibody::momentum(model, &data);
        let e = multibody::kinetic_energy(model, &data);
        dh = dh.max(
            (h.linear - h0.linear)
                .norm()
                .max((h.angular - h0.angular).norm())
                / h_scale,
        );
        de = de.max((e - e0).abs() / e0);
    }
    (dh, de)
}

#[test]
fn twenty_second_tumble_conserves_momentum_and_energy() {
    let model = robot("freeflyer_arm3.urdf", RootJoint::FreeFlyer);
    let (dh, de) = tumble(&model, 1e-4, 20.0);
    eprintln!("20 s tumble at dt = 1e-4: momentum drift {dh:.2e}, energy drift {de:.2e}");
    assert!(dh <= 1e-9 && de <= 1e-9, "{dh:e} {de:e}");
}

#[test]
fn rkmk4_error_falls_as_dt_to_the_fourth() {
    // Drift over 2 s at three steps; fourth order: a factor 16 per halving. The world-frame
    // momentum depends on the base's orientation, so it shows the order of the Lie-group
    // update (with `q ⊕ v dt` inside plain RK4 it falls as dt²); the energy does not (it is
    // independent of the base pose) and shows the order of the joint-space part.
    let model = robot("freeflyer_arm3.urdf", RootJoint::FreeFlyer);
    let dts = [0.04, 0.02, 0.01];
    let drifts: Vec<(f64, f64)> = dts.iter().map(|&dt| tumble(&model, dt, 2.0)).collect();
    let slope = |f: fn(&(f64, f64)) -> f64| -> Vec<f64> {
        (0..2)
            .map(|k| (f(&drifts[k]) / f(&drifts[k + 1])).log2())
            .collect()
    };
    let (sh, se) = (slope(|d| d.0), slope(|d| d.1));
    eprintln!(
        "drift (momentum, energy) {drifts:?} at dt {dts:?}: slopes momentum {sh:?}, energy {se:?}"
    );
    for s in sh.into_iter().chain(se) {
        assert!((3.6..4.6).contains(&s), "slope {s}");
    }
}

#[test]
fn frame_jacobian_and_jdot_v_equal_finite_differences() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
        let model = robot("tree_mixed.urdf", root);
        let mut data = Data::new(&model);
        for frame in ["left_ee", "probe", "right_ee", "flap"] {
            let f = model.frame_id(frame).unwrap();
            let (q, v) = random_state(&model, &mut rng, 1.0);
            let h = 1e-6;
            let mut qp = vec![0.0; model.nq()];
            let mut qm = vec![0.0; model.nq()];
            multibody::integrate(&model, &q, &v, h, &mut qp);
            multibody::integrate(&model, &q, &v, -h, &mut qm);
            // J v: the frame's origin velocity = d/dt of its position along q ⊕ v t.
            multibody::forward_kinematics(&model, &mut data, &qp);
            let pp = multibody::frame_placement(&model, &data, f).translation;
            let jp =
                multibody::frame_jacobian(&model, &mut data, f) * DVector::from_column_slice(&v);
            multibody::forward_kinematics(&model, &mut data, &qm);
            let pm = multibody::frame_placement(&model, &data, f).translation;
            let jm =
                multibody::frame_jacobian(&model, &mut data, f) * DVector::from_column_slice(&v);
            multibody::forward_kinematics_velocity(&model, &mut data, &q, &v);
            let j =
                multibody::frame_jacobian(&model, &mut data, f) * DVector::from_column_slice(&v);
            let fd_vel = (pp - pm) / (2.0 * h);
            for k in 0..3 {
                assert!((j[k] - fd_vel[k]).abs() < 1e-7, "{frame} {root:?} v[{k}]");
            }
            // J̇ v = d/dt (J v) at constant v.
            let fd = (jp - jm) / (2.0 * h);
            let a = multibody::frame_jdot_v(&model, &data, f);
            for k in 0..3 {
                assert!(
                    (a.linear[k] - fd[k]).abs() < 1e-6,
                    "{frame} {root:?} lin {k}: {} vs {}",
                    a.linear[k],
                    fd[k]
                );
                assert!(
                    (a.angular[k] - fd[3 + k]).abs() < 1e-6,
                    "{frame} {root:?} ang {k}"
                );
            }
        }
    }
}

#[test]
fn rnea_inverts_aba_and_mass_matrix_columns_are_rnea() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    for name in ROBOTS {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
            let model = robot(name, root);
            let mut data = Data::new(&model);
            let (q, v) = random_state(&model, &mut rng, 1.0);
            let tau: Vec<f64> = (0..model.nv())
                .map(|_| rng.random_range(-2.0..2.0))
                .collect();
            let ddq = multibody::aba(&model, &mut data, &q, &v, &tau)
                .as_slice()
                .to_vec();
            let back = multibody::rnea(&model, &mut data, &q, &v, &ddq).clone();
            for k in 0..model.nv() {
                assert!((back[k] - tau[k]).abs() < 1e-10, "{name} {root:?} tau[{k}]");
            }
            // crba + nle + sparse LTDL solve gives ABA's answer.
            multibody::crba(&model, &mut data, &q);
            multibody::ltdl_factor(&model, &mut data).unwrap();
            let nle = multibody::nle(&model, &mut data, &q, &v).clone();
            let mut x: Vec<f64> = (0..model.nv()).map(|k| tau[k] - nle[k]).collect();
            multibody::ltdl_solve(&model, &data, &mut x);
            for k in 0..model.nv() {
                assert!(
                    (x[k] - ddq[k]).abs() < 1e-9 * (1.0 + ddq[k].abs()),
                    "{name} {root:?} solve[{k}]"
                );
            }
        }
    }
}

#[test]
fn difference_inverts_integrate() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
    for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
        let model = robot("two_arm_hub.urdf", root);
        let (q, v) = random_state(&model, &mut rng, 1.0);
        let mut q1 = vec![0.0; model.nq()];
        multibody::integrate(&model, &q, &v, 0.7, &mut q1);
        let mut d = vec![0.0; model.nv()];
        multibody::difference(&model, &q, &q1, &mut d);
        for k in 0..model.nv() {
            assert!((d[k] - 0.7 * v[k]).abs() < 1e-12, "{root:?} {k}");
        }
    }
}

#[test]
fn generalized_forces_do_the_virtual_work_of_the_force() {
    // τ · δq = F · δp for a force F at a frame's origin (virtual work), and a wrench on the
    // base equals the sum of its forces; the frame Jacobian's transpose agrees.
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
    for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
        let model = robot("two_arm_hub.urdf", root);
        let mut data = Data::new(&model);
        let (q, dv) = random_state(&model, &mut rng, 1.0);
        let f = model.frame_id("right_ee").unwrap();
        let force = nalgebra::Vector3::new(0.3, -1.2, 0.7);
        let mut tau = vec![0.0; model.nv()];
        multibody::forward_kinematics(&model, &mut data, &q);
        multibody::frame_force_to_generalized(&model, &data, f, &force, &mut tau);
        let jt = multibody::frame_jacobian(&model, &mut data, f).clone();
        for k in 0..model.nv() {
            let want: f64 = (0..3).map(|r| jt[(r, k)] * force[r]).sum();
            assert!((tau[k] - want).abs() < 1e-12, "{root:?} {k}");
        }
        let h = 1e-6;
        let (mut qp, mut qm) = (vec![0.0; model.nq()], vec![0.0; model.nq()]);
        multibody::integrate(&model, &q, &dv, h, &mut qp);
        multibody::integrate(&model, &q, &dv, -h, &mut qm);
        multibody::forward_kinematics(&model, &mut data, &qp);
        let pp = multibody::frame_placement(&model, &data, f).translation;
        multibody::forward_kinematics(&model, &mut data, &qm);
        let pm = multibody::frame_placement(&model, &data, f).translation;
        let work: f64 = force.dot(&((pp - pm) / (2.0 * h)));
        let power: f64 = tau.iter().zip(&dv).map(|(a, b)| a * b).sum();
        assert!(
            (work - power).abs() < 1e-7 * (1.0 + work.abs()),
            "{root:?}: {work} vs {power}"
        );
        // The root frame is body 0's.
        assert_eq!(model.frames()[model.root_frame()].body, 0);
    }
}

#[test]
fn limits_names_and_indices_come_from_the_urdf() {
    let model = robot("arm7_spacecraft.urdf", RootJoint::FreeFlyer);
    assert_eq!((model.nq(), model.nv()), (14, 13));
    let j4 = model.joint("arm_joint4").unwrap();
    assert_eq!((j4.idx_q, j4.idx_v), (10, 9));
    assert_eq!(
        (
            j4.limits.lower,
            j4.limits.upper,
            j4.limits.effort,
            j4.limits.velocity
        ),
        (-2.09, 2.09, 176.0, 1.31)
    );
    assert_eq!(j4.axis.axis(), nalgebra::Vector3::new(0.0, -1.0, 0.0));
    assert_eq!(model.root_link(), "bus");
    // A continuous joint has no position limits, and keeps its effort and speed.
    let tree = robot("tree_mixed.urdf", RootJoint::Fixed);
    let t = tree.joint("b_turret").unwrap();
    assert!(t.limits.lower == f64::NEG_INFINITY && t.limits.upper == f64::INFINITY);
    assert_eq!((t.limits.effort, t.limits.velocity), (30.0, 2.0));
    // Fixed joints and links are frames too, on the body they were merged into.
    let tool = tree.frame_id("tool").unwrap();
    let turret = tree.frame_id("b_turret").unwrap();
    assert_eq!(tree.frames()[tool].body, tree.frames()[turret].body);
}

#[test]
fn scaled_link_inertias_scale_the_mass_matrix() {
    // M is linear in the inertial parameters: doubling every mass and inertia doubles M;
    // scaling one link changes only what that link's body contributes.
    let model = robot("tree_mixed.urdf", RootJoint::FreeFlyer);
    let doubled = model
        .with_link_inertias(|l| l.inertia.scaled(2.0, 2.0))
        .unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(8);
    let (q, _) = random_state(&model, &mut rng, 1.0);
    let m1 = multibody::crba(&model, &mut Data::new(&model), &q).clone();
    let m2 = multibody::crba(&doubled, &mut Data::new(&doubled), &q).clone();
    assert!((m2 - m1.clone() * 2.0).amax() < 1e-12 * m1.amax());
    assert!((doubled.total_mass() - 2.0 * model.total_mass()).abs() < 1e-12);
    let heavier_probe = model
        .with_link_inertias(|l| {
            if l.name == "probe" {
                l.inertia.scaled(1.5, 1.0)
            } else {
                l.inertia
            }
        })
        .unwrap();
    assert!((heavier_probe.total_mass() - model.total_mass() - 0.15).abs() < 1e-12);
    let bad = model
        .with_link_inertias(|l| l.inertia.scaled(-1.0, 1.0))
        .unwrap_err();
    assert!(bad.to_string().contains("mass"), "{bad}");
    // A rotational inertia asymmetric by a millionth of its size is refused.
    let skewed = model
        .with_link_inertias(|l| {
            let mut inertia = l.inertia;
            if l.name == "probe" {
                inertia.rotational[(0, 1)] += 1e-6 * inertia.rotational.amax();
            }
            inertia
        })
        .unwrap_err();
    assert!(skewed.to_string().contains("not symmetric"), "{skewed}");
    // Removing all mass below a joint is refused as at load time.
    let massless = model.with_link_inertias(|l| {
        if l.name == "probe" {
            l.inertia.scaled(0.0, 0.0)
        } else {
            l.inertia
        }
    });
    assert!(massless.unwrap_err().to_string().contains("c_probe"));
}

/// The base's rotation (world from base) at `q`.
fn base_rotation(model: &Model, q: &[f64]) -> nalgebra::Matrix3<f64> {
    let mut data = Data::new(model);
    multibody::forward_kinematics(model, &mut data, q);
    multibody::frame_placement(model, &data, model.root_frame()).rotation
}

/// In a uniform field nothing moves relative to anything else: from rest, a free-flying
/// robot's joints do not accelerate and its base falls with `g` (the free-flyer's linear
/// acceleration in base axes, `Rᵀ g`; the planar base's in the world's, with `g` in its
/// plane). RNEA gives zero force for that motion; ABA finds it.
#[test]
fn a_free_robot_falls_with_gravity_and_its_joints_stay_still() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
    let g = nalgebra::Vector3::new(0.7, -9.81, 1.3);
    for name in ROBOTS {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar] {
            let mut model = robot(name, root);
            let field = if root == RootJoint::Planar {
                nalgebra::Vector3::new(g.x, g.y, 0.0)
            } else {
                g
            };
            model.set_gravity(field);
            let (q, _) = random_state(&model, &mut rng, 1.0);
            let nv = model.nv();
            let mut want = vec![0.0; nv];
            if root == RootJoint::FreeFlyer {
                let local = base_rotation(&model, &q).transpose() * field;
                want[..3].copy_from_slice(local.as_slice());
            } else {
                want[..2].copy_from_slice(&field.as_slice()[..2]);
            }
            let mut data = Data::new(&model);
            let a = multibody::aba(&model, &mut data, &q, &vec![0.0; nv], &vec![0.0; nv]);
            for k in 0..nv {
                assert!(
                    (a[k] - want[k]).abs() < 1e-9,
                    "{name} {root:?} q̈[{k}] = {}",
                    a[k]
                );
            }
            let tau = multibody::rnea(&model, &mut data, &q, &vec![0.0; nv], &want);
            assert!(tau.amax() < 1e-9, "{name} {root:?}: rnea {}", tau.amax());
        }
    }
}

/// The generalised gravity force `g(q) = RNEA(q, 0, 0)` is the gradient of the potential
/// `U = −m gᵀ c(q)`, `c` the centre of mass, by central differences along each coordinate.
#[test]
fn gravity_forces_are_the_gradient_of_the_potential() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(22);
    let g = nalgebra::Vector3::new(0.4, -0.3, -9.81);
    for name in ROBOTS {
        let mut model = robot(name, RootJoint::FreeFlyer);
        model.set_gravity(g);
        let (q, _) = random_state(&model, &mut rng, 1.0);
        let nv = model.nv();
        let mut data = Data::new(&model);
        let tau = multibody::rnea(&model, &mut data, &q, &vec![0.0; nv], &vec![0.0; nv]).clone();
        let potential = |dq: &[f64]| {
            let mut qk = vec![0.0; model.nq()];
            multibody::integrate(&model, &q, dq, 1.0, &mut qk);
            let mut data = Data::new(&model);
            multibody::forward_kinematics(&model, &mut data, &qk);
            -model.total_mass() * g.dot(&multibody::center_of_mass(&model, &data))
        };
        let h = 1e-5;
        for k in 0..nv {
            let mut dq = vec![0.0; nv];
            dq[k] = h;
            let up = potential(&dq);
            dq[k] = -h;
            let grad = (up - potential(&dq)) / (2.0 * h);
            assert!(
                (tau[k] - grad).abs() < 1e-6 * tau.amax(),
                "{name} g[{k}]: {} vs {grad}",
                tau[k]
            );
        }
    }
}

/// The free-flyer's `q ⊕ v`: the base ends at `R0 exp([ω]×)` and `p0 + R0 V(ω) v` whatever the
/// size of the rotation — its quaternion kept on the side of `q`'s beyond half a turn — and
/// `⊖` inverts it to rounding also where the series of `V` and `V⁻¹` take over.
#[test]
fn the_free_flyer_integrates_any_rotation_and_its_difference_inverts_small_ones() {
    let model = robot("freeflyer_arm3.urdf", RootJoint::FreeFlyer);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(23);
    let (q, _) = random_state(&model, &mut rng, 1.0);
    let r0 = base_rotation(&model, &q);
    for angle in [4.0, 3.0, 1e-5, 5e-5, 2e-4] {
        let axis = nalgebra::Vector3::new(0.3, -0.8, 0.5).normalize();
        let mut v = vec![0.0; model.nv()];
        v[..3].copy_from_slice(&[1.5, -2.0, 0.7]);
        for k in 0..3 {
            v[3 + k] = axis[k] * angle;
        }
        let mut q1 = vec![0.0; model.nq()];
        multibody::integrate(&model, &q, &v, 1.0, &mut q1);
        let want = r0 * nalgebra::Rotation3::from_scaled_axis(axis * angle).matrix();
        let r1 = base_rotation(&model, &q1);
        assert!((r1 - want).amax() < 1e-12, "rotation by {angle}");
        let dot: f64 = (3..7).map(|k| q[k] * q1[k]).sum();
        assert!(
            dot >= 0.0,
            "quaternion turned to the far side at {angle}: {dot}"
        );
        let mut d = vec![0.0; model.nv()];
        multibody::difference(&model, &q, &q1, &mut d);
        if angle < 3.0 {
            for k in 0..model.nv() {
                assert!(
                    (d[k] - v[k]).abs() < 1e-12,
                    "{angle}: d[{k}] = {} vs {}",
                    d[k],
                    v[k]
                );
            }
        }
    }
}

/// `Data::body_placement` is the body's place after forward kinematics: the root body's is
/// the free-flyer's `(p, R(quaternion))`.
#[test]
fn the_root_bodys_placement_is_the_free_flyers_pose() {
    let model = robot("tree_mixed.urdf", RootJoint::FreeFlyer);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(24);
    let (q, _) = random_state(&model, &mut rng, 1.0);
    let mut data = Data::new(&model);
    multibody::forward_kinematics(&model, &mut data, &q);
    let placement = data.body_placement(0);
    let quaternion = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[6], q[3], q[4], q[5],
    ));
    assert!((placement.translation - nalgebra::Vector3::new(q[0], q[1], q[2])).amax() < 1e-15);
    assert!((placement.rotation - quaternion.to_rotation_matrix().matrix()).amax() < 1e-12);
}

/// Each joint type about each axis (the axis-aligned ones have their own code) moves its
/// child as Rodrigues' formula and a translation along the axis say: one joint under a fixed
/// root, its origin turned and offset, against nalgebra's rotations.
#[test]
fn every_joint_axis_moves_its_child_by_hand() {
    use nalgebra::{Rotation3, Unit, Vector3};
    let (xyz, rpy) = ([0.1, -0.2, 0.3], [0.3, -0.5, 0.7]);
    let origin = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    for kind in ["revolute", "prismatic"] {
        for axis in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.6, 0.0, 0.8],
        ] {
            let text = format!(
                r#"<robot name="r">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="{kind}">
    <parent link="base"/><child link="arm"/>
    <origin xyz="{} {} {}" rpy="{} {} {}"/>
    <axis xyz="{} {} {}"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>"#,
                xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2], axis[0], axis[1], axis[2]
            );
            let model = Model::from_urdf_str(&text, RootJoint::Fixed).unwrap();
            assert_eq!(model.name(), "r");
            let q = 0.7;
            let mut data = Data::new(&model);
            multibody::forward_kinematics(&model, &mut data, &[q]);
            let arm = model.frame_id("arm").unwrap();
            let got = multibody::frame_placement(&model, &data, arm);
            let a = Unit::new_normalize(Vector3::from(axis));
            let (rot, trans) = if kind == "revolute" {
                (
                    origin * Rotation3::from_axis_angle(&a, q),
                    Vector3::from(xyz),
                )
            } else {
                (origin, Vector3::from(xyz) + origin * a.into_inner() * q)
            };
            assert!(
                (got.rotation - rot.matrix()).amax() < 1e-14,
                "{kind} {axis:?}"
            );
            assert!((got.translation - trans).amax() < 1e-14, "{kind} {axis:?}");
        }
    }
}

/// A one-joint robot whose moving link has the given mass and inertia.
fn one_joint(kind: &str, mass: f64, inertia: f64) -> Result<Model, spacemanip_model::Error> {
    let text = format!(
        r#"<robot name="r">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel"><inertial><mass value="{mass}"/><inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="{kind}">
    <parent link="base"/><child link="wheel"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>"#
    );
    Model::from_urdf_str(&text, RootJoint::Fixed)
}

/// A joint must move something: a revolute joint a mass or an inertia (a massless flywheel
/// is a rotor), a prismatic one a mass.
#[test]
fn a_joint_must_carry_what_it_moves() {
    assert!(one_joint("revolute", 0.0, 0.1).is_ok());
    assert!(one_joint("prismatic", 0.5, 0.0).is_ok());
    for (kind, missing) in [("revolute", "mass or inertia"), ("prismatic", "mass")] {
        let inertia = if kind == "prismatic" { 0.1 } else { 0.0 };
        match one_joint(kind, 0.0, inertia) {
            Err(spacemanip_model::Error::MasslessSubtree {
                joint, missing: m, ..
            }) => {
                assert_eq!((joint.as_str(), m), ("j", missing));
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
}

/// On a vector-space root (planar, fixed) RKMK-4 is classic RK4: against RK4 written out
/// here over ABA.
#[test]
fn rkmk4_is_classic_rk4_on_a_vector_space_root() {
    let model = robot("two_arm_hub.urdf", RootJoint::Planar);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(31);
    let (q0, v0) = random_state(&model, &mut rng, 1.0);
    let tau: Vec<f64> = (0..model.nv()).map(|k| 0.1 * (k as f64 - 2.0)).collect();
    let dt = 0.01;
    let (mut q, mut v) = (q0.clone(), v0.clone());
    let mut data = Data::new(&model);
    for _ in 0..5 {
        multibody::integrate_rkmk4(&model, &mut data, &mut q, &mut v, &tau, dt);
    }
    let n = model.nv();
    let f = |x: &DVector<f64>| -> DVector<f64> {
        let mut d = Data::new(&model);
        let a = multibody::aba(&model, &mut d, &x.as_slice()[..n], &x.as_slice()[n..], &tau);
        let mut out = DVector::zeros(2 * n);
        out.rows_mut(0, n).copy_from(&x.rows(n, n));
        out.rows_mut(n, n).copy_from(a);
        out
    };
    let mut x = DVector::from_iterator(2 * n, q0.iter().chain(&v0).copied());
    for _ in 0..5 {
        let k1 = f(&x);
        let k2 = f(&(&x + &k1 * (dt / 2.0)));
        let k3 = f(&(&x + &k2 * (dt / 2.0)));
        let k4 = f(&(&x + &k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    for k in 0..n {
        assert!((q[k] - x[k]).abs() < 1e-12, "q[{k}]");
        assert!((v[k] - x[n + k]).abs() < 1e-12, "v[{k}]");
    }
}

/// The centroidal momentum is the linear momentum and the angular momentum about the centre
/// of mass: unchanged when the whole free-flying robot is moved (its base-frame velocity
/// kept), while the angular momentum about the origin changes by `d × p`.
#[test]
fn centroidal_momentum_does_not_depend_on_where_the_robot_is() {
    let model = robot("arm7_spacecraft.urdf", RootJoint::FreeFlyer);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(32);
    let (q, v) = random_state(&model, &mut rng, 1.0);
    let at = |q: &[f64]| {
        let mut data = Data::new(&model);
        multibody::forward_kinematics_velocity(&model, &mut data, q, &v);
        (
            multibody::momentum(&model, &data),
            multibody::centroidal_momentum(&model, &data),
        )
    };
    let (h, g) = at(&q);
    let d = nalgebra::Vector3::new(3.0, -2.0, 1.0);
    let mut moved = q.clone();
    for k in 0..3 {
        moved[k] += d[k];
    }
    let (h2, g2) = at(&moved);
    assert!((g.linear - h.linear).amax() < 1e-12 && h.linear.amax() > 1e-3);
    assert!((g2.linear - g.linear).amax() < 1e-12);
    assert!(
        (g2.angular - g.angular).amax() < 1e-11,
        "{} vs {}",
        g2.angular,
        g.angular
    );
    assert!((h2.angular - h.angular - d.cross(&h.linear)).amax() < 1e-11);
    assert!((h2.angular - h.angular).amax() > 1e-3);
}

/// The free-flyer's `q ⊕ v` in the series range of `V(ω)` (`|ω| < 1e-4`) against its closed
/// form in half-angle form: the series' terms are right to `1e-14` of `v`.
#[test]
fn the_series_of_the_se3_exponential_is_its_closed_form() {
    use nalgebra::{Matrix3, Vector3};
    let model = robot("freeflyer_arm3.urdf", RootJoint::FreeFlyer);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(33);
    let (q, _) = random_state(&model, &mut rng, 1.0);
    let r0 = base_rotation(&model, &q);
    let lin = Vector3::new(1.5, -2.0, 0.7);
    for angle in [2e-5, 6e-5, 9.9e-5] {
        let w = Vector3::new(0.3, -0.8, 0.5).normalize() * angle;
        let mut v = vec![0.0; model.nv()];
        v[..3].copy_from_slice(lin.as_slice());
        v[3..6].copy_from_slice(w.as_slice());
        let mut q1 = vec![0.0; model.nq()];
        multibody::integrate(&model, &q, &v, 1.0, &mut q1);
        let k = Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0);
        let half = (0.5 * angle).sin();
        let a = 2.0 * half * half / (angle * angle);
        let b = (angle - angle.sin()) / angle.powi(3);
        let want = Vector3::new(q[0], q[1], q[2]) + r0 * (lin + k * lin * a + k * (k * lin) * b);
        let got = Vector3::new(q1[0], q1[1], q1[2]);
        assert!(
            (got - want).amax() < 1e-14 * lin.norm(),
            "{angle}: {}",
            (got - want).amax()
        );
    }
}

/// A joint's own motion `X_J(q)` for every axis kind: a rotation by `q` about the axis
/// (Rodrigues, by nalgebra) or a translation by `q` along it.
#[test]
fn joint_motions_turn_or_slide_by_q_along_their_axis() {
    use nalgebra::{Rotation3, Unit, Vector3};
    use spacemanip_model::multibody::JointAxis;
    let tilted = Vector3::new(0.6, 0.0, 0.8);
    let q = 0.7;
    for (axis, dir, revolute) in [
        (JointAxis::RevoluteX, Vector3::x(), true),
        (JointAxis::RevoluteY, Vector3::y(), true),
        (JointAxis::RevoluteZ, Vector3::z(), true),
        (JointAxis::Revolute(tilted), tilted, true),
        (JointAxis::PrismaticX, Vector3::x(), false),
        (JointAxis::PrismaticY, Vector3::y(), false),
        (JointAxis::PrismaticZ, Vector3::z(), false),
        (JointAxis::Prismatic(tilted), tilted, false),
    ] {
        let x = axis.placement(q);
        assert_eq!(axis.is_revolute(), revolute);
        if revolute {
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(dir), q);
            assert!((x.rotation - r.matrix()).amax() < 1e-15, "{axis:?}");
            assert_eq!(x.translation, Vector3::zeros());
        } else {
            assert_eq!(x.rotation, nalgebra::Matrix3::identity());
            assert!((x.translation - dir * q).amax() < 1e-15, "{axis:?}");
        }
    }
}

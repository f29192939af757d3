//! Property tests: the analytic quantities against finite differences and structure.

use proptest::prelude::*;
use spacemanip_model::{Mat6, Model, Params, THRUSTER_PAIRS, Vec6};

fn model() -> Model {
    Model::new(Params::default()).unwrap()
}

fn vec6(range: f64) -> impl Strategy<Value = Vec6> {
    proptest::array::uniform6(-range..range).prop_map(Vec6::from)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(q in vec6(3.5)) {
        let m = model().evaluate(&q, &Vec6::zeros()).M;
        prop_assert!((m - m.transpose()).abs().max() < 1e-14);
        let eig = m.symmetric_eigen();
        prop_assert!(eig.eigenvalues.min() > 1e-4, "λ_min = {}", eig.eigenvalues.min());
    }

    #[test]
    fn jacobian_equals_central_differences(q in vec6(3.5)) {
        let model = model();
        let j = model.jacobian(&q);
        let h = 1e-6;
        for k in 0..6 {
            let mut dq = Vec6::zeros();
            dq[k] = h;
            let fd = (model.forward_kinematics(&(q + dq)) - model.forward_kinematics(&(q - dq))) / (2.0 * h);
            for r in 0..6 {
                prop_assert!((j[(r, k)] - fd[r]).abs() < 1e-8, "J[{r},{k}] = {} vs {}", j[(r, k)], fd[r]);
            }
        }
    }

    #[test]
    fn jdot_qd_equals_central_differences(q in vec6(3.5), qd in vec6(2.0)) {
        let model = model();
        let h = 1e-6;
        let fd = (model.jacobian(&(q + qd * h)) - model.jacobian(&(q - qd * h))) / (2.0 * h) * qd;
        let an = model.evaluate(&q, &qd).jdot_qd;
        prop_assert!((an - fd).amax() < 1e-7 * (1.0 + qd.norm_squared()), "{an} vs {fd}");
    }

    #[test]
    fn coriolis_equals_christoffel_form_of_mass_matrix(q in vec6(3.5), qd in vec6(2.0)) {
        // (C q̇)_i = Σ_jk (∂M_ij/∂q_k − ½ ∂M_jk/∂q_i) q̇_j q̇_k, with ∂M/∂q_k by central differences.
        let model = model();
        let h = 1e-6;
        let dm: Vec<Mat6> = (0..6)
            .map(|k| {
                let mut dq = Vec6::zeros();
                dq[k] = h;
                (model.evaluate(&(q + dq), &Vec6::zeros()).M - model.evaluate(&(q - dq), &Vec6::zeros()).M) / (2.0 * h)
            })
            .collect();
        let mut christoffel = Vec6::zeros();
        for i in 0..6 {
            for j in 0..6 {
                for k in 0..6 {
                    christoffel[i] += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * qd[j] * qd[k];
                }
            }
        }
        let an = model.evaluate(&q, &qd).c_qd;
        prop_assert!((an - christoffel).amax() < 1e-7 * (1.0 + qd.norm_squared()), "{an} vs {christoffel}");
    }

    #[test]
    fn kinetic_energy_is_half_qd_m_qd(q in vec6(3.5), qd in vec6(2.0)) {
        let model = model();
        let m = model.evaluate(&q, &qd).M;
        let ke = model.kinetic_energy(&q, &qd);
        prop_assert!((ke - 0.5 * qd.dot(&(m * qd))).abs() < 1e-12 * (1.0 + ke));
    }

    #[test]
    fn thruster_columns_form_four_opposite_pairs(theta in -3.5f64..3.5) {
        let b = model().control_matrix(&Vec6::new(0.0, 0.0, theta, 0.0, 0.0, 0.0));
        let mut seen = [false; 8];
        for (i, j) in THRUSTER_PAIRS {
            prop_assert!((b.column(i) + b.column(j)).amax() < 1e-15);
            prop_assert!(b.column(i).norm() > 0.5);
            seen[i] = true;
            seen[j] = true;
        }
        prop_assert!(seen.iter().all(|&s| s));
        // Joint torques act only on their own joint coordinate.
        for k in 0..3 {
            prop_assert_eq!(b.column(8 + k).iter().filter(|x| **x != 0.0).count(), 1);
            prop_assert_eq!(b[(3 + k, 8 + k)], 1.0);
        }
    }
}

#[test]
fn disturbance_is_end_effector_jacobian_transpose_times_force() {
    // Virtual work: dᵀ δq = Fᵀ δp_e for a small δq (independent of J's construction).
    let model = model();
    let q = Vec6::new(0.1, 0.2, 0.3, -0.4, 2.0, -0.2);
    let dy = model.evaluate(&q, &Vec6::zeros());
    let force = spacemanip_model::Vec2::new(0.3, 0.5);
    let d = dy.disturbance(&force);
    let dq = Vec6::new(1e-5, -2e-5, 3e-5, 1e-5, -1e-5, 2e-5);
    let dp = model.forward_kinematics(&(q + dq)) - model.forward_kinematics(&(q - dq));
    let work = force.x * dp[0] + force.y * dp[1];
    assert!(
        (d.dot(&(2.0 * dq)) - work).abs() < 1e-13 && work.abs() > 1e-6,
        "{} vs {work}",
        d.dot(&(2.0 * dq))
    );
}

//! The paper's robot through the URDF path (`paper_planar.urdf`, planar root) equals the
//! hand-written closed form of the crate's [`spacemanip_model::Model`]: `M`, `C q̇`, the
//! extended task vector `p = (x_e, y_e, φ_3, x_c, y_c, θ)` and its Jacobian `J`, to 1e-12.

use proptest::prelude::*;
use spacemanip_model::multibody::{self, Data, Model as Multibody, RootJoint};
use spacemanip_model::{Model, Params, Vec6};

fn urdf_model() -> Multibody {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/robots/paper_planar.urdf"
    );
    Multibody::from_urdf_file(std::path::Path::new(path), RootJoint::Planar).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn urdf_path_equals_the_closed_form(
        q in proptest::array::uniform6(-3.5f64..3.5),
        qd in proptest::array::uniform6(-2.0f64..2.0),
    ) {
        let closed = Model::new(Params::default()).unwrap();
        let mb = urdf_model();
        let mut data = Data::new(&mb);
        let (q6, qd6) = (Vec6::from(q), Vec6::from(qd));
        let dy = closed.evaluate(&q6, &qd6);
        let m = multibody::crba(&mb, &mut data, &q).clone();
        let nle = multibody::nle(&mb, &mut data, &q, &qd).clone();
        multibody::forward_kinematics(&mb, &mut data, &q);
        let ee = mb.frame_id("ee").unwrap();
        let base = mb.frame_id("spacecraft").unwrap();
        let pe = multibody::frame_placement(&mb, &data, ee);
        let je = multibody::frame_jacobian(&mb, &mut data, ee).clone();
        let jb = multibody::frame_jacobian(&mb, &mut data, base).clone();
        let tol = 1e-12;
        for r in 0..6 {
            for c in 0..6 {
                prop_assert!((m[(r, c)] - dy.M[(r, c)]).abs() < tol, "M[{r},{c}]");
            }
            prop_assert!((nle[r] - dy.c_qd[r]).abs() < tol, "C q̇[{r}]: {} vs {}", nle[r], dy.c_qd[r]);
        }
        // p = (x_e, y_e, φ_3, x_c, y_c, θ); angles compared modulo 2π.
        let phi3 = pe.rotation[(1, 0)].atan2(pe.rotation[(0, 0)]);
        let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        prop_assert!((pe.translation.x - dy.p[0]).abs() < tol);
        prop_assert!((pe.translation.y - dy.p[1]).abs() < tol);
        prop_assert!(wrap(phi3 - dy.p[2]).abs() < tol);
        prop_assert!((q[0] - dy.p[3]).abs() < tol && (q[1] - dy.p[4]).abs() < tol);
        // J's rows: the end-effector's x, y, ω_z and the base's x, y, ω_z.
        let rows = [(&je, 0), (&je, 1), (&je, 5), (&jb, 0), (&jb, 1), (&jb, 5)];
        for (r, (j, k)) in rows.iter().enumerate() {
            for c in 0..6 {
                prop_assert!((j[(*k, c)] - dy.J[(r, c)]).abs() < tol, "J[{r},{c}]");
            }
        }
        // The out-of-plane rows are zero: the URDF robot stays planar.
        for c in 0..6 {
            prop_assert!(je[(2, c)].abs() < tol && je[(3, c)].abs() < tol && je[(4, c)].abs() < tol);
        }
    }
}

//! Free floating (zero input, zero force): linear momentum, angular momentum and kinetic
//! energy are conserved. RK4, 20 s at dt = 1e-3, from the paper's `q(0)` with a non-zero
//! `q̇(0)`. The momenta are computed from body velocities, not from `M`.

use spacemanip_model::{Model, Params, Vec6, Vec11};

type X = nalgebra::SVector<f64, 12>;

fn rhs(model: &Model, x: &X) -> X {
    let q: Vec6 = x.fixed_rows::<6>(0).into();
    let qd: Vec6 = x.fixed_rows::<6>(6).into();
    let qdd = model
        .evaluate(&q, &qd)
        .acceleration(&Vec11::zeros(), &Vec6::zeros())
        .unwrap();
    let mut out = X::zeros();
    out.fixed_rows_mut::<6>(0).copy_from(&qd);
    out.fixed_rows_mut::<6>(6).copy_from(&qdd);
    out
}

#[test]
fn free_floating_conserves_momentum_and_energy() {
    let model = Model::new(Params::default()).unwrap();
    let q0 = Vec6::new(0.0, 0.0, 0.0, -0.458, 2.19, -0.161);
    let qd0 = Vec6::new(0.05, -0.03, 0.1, 0.4, -0.3, 0.5);
    let mut x = X::zeros();
    x.fixed_rows_mut::<6>(0).copy_from(&q0);
    x.fixed_rows_mut::<6>(6).copy_from(&qd0);
    let split =
        |x: &X| -> (Vec6, Vec6) { (x.fixed_rows::<6>(0).into(), x.fixed_rows::<6>(6).into()) };
    let (q, qd) = split(&x);
    let p0 = model.momentum(&q, &qd);
    let e0 = model.kinetic_energy(&q, &qd);
    let dt = 1e-3;
    let (mut dl, mut da, mut de) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..20_000 {
        let k1 = rhs(&model, &x);
        let k2 = rhs(&model, &(x + k1 * (dt / 2.0)));
        let k3 = rhs(&model, &(x + k2 * (dt / 2.0)));
        let k4 = rhs(&model, &(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        let (q, qd) = split(&x);
        let p = model.momentum(&q, &qd);
        // `max` passes over a NaN: a non-finite momentum must fail here, not hide.
        assert!(p.linear.iter().chain([&p.angular]).all(|x| x.is_finite()));
        dl = dl.max((p.linear - p0.linear).norm() / p0.linear.norm());
        da = da.max((p.angular - p0.angular).abs() / p0.angular.abs());
        de = de.max((model.kinetic_energy(&q, &qd) - e0).abs() / e0);
    }
    eprintln!("relative drift over 20 s: linear {dl:e}, angular {da:e}, energy {de:e}");
    assert!(dl <= 1e-9, "linear momentum drift {dl:e}");
    assert!(da <= 1e-9, "angular momentum drift {da:e}");
    assert!(de <= 1e-9, "kinetic energy drift {de:e}");
    // The motion is not trivial: the arm moved.
    assert!((split(&x).0 - q0).norm() > 0.5);
}

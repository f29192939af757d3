//! ROS34PW2's cache of factorisations of `I − γhW`: a step size within `1e-9 h` of a cached
//! one reuses its factorisation, one further off is factorised anew.

use nalgebra::{SMatrix, SVector, U2};
use spacemanip_sim::Ros34pw2;

type V2 = SVector<f64, 2>;

/// One step of `ẏ = A y`, `A = diag(−2, −50)`, from `y = (1, −0.5)` at `t = 0`.
fn step(stepper: &mut Ros34pw2<U2>, a: &SMatrix<f64, 2, 2>, h: f64) {
    let y = V2::new(1.0, -0.5);
    let f0 = a * y;
    stepper
        .step(
            |_t, yc: &V2, out: &mut V2| {
                *out = a * yc;
                Ok::<_, ()>(())
            },
            0.0,
            &y,
            &f0,
            h,
        )
        .unwrap()
        .expect("non-singular iteration matrix");
}

#[test]
fn a_step_size_is_matched_to_a_cached_factorisation_within_1e_9_of_itself() {
    let a = SMatrix::<f64, 2, 2>::new(-2.0, 0.0, 0.0, -50.0);
    let mut stepper = Ros34pw2::new(a, V2::zeros());
    let h = 0.01;
    step(&mut stepper, &a, h);
    assert_eq!(stepper.factorisations(), 1);
    // 1e-12 h away: the same step size, the cached factorisation.
    step(&mut stepper, &a, h * (1.0 + 1e-12));
    assert_eq!(stepper.factorisations(), 1);
    // 1e-6 h away (1e-8 s, beyond 1e-9 h = 1e-11 s): a step size of its own.
    step(&mut stepper, &a, h * (1.0 + 1e-6));
    assert_eq!(stepper.factorisations(), 2);
}

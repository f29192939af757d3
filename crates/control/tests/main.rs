//! Integration tests of the control crate: allocation properties on random full-rank
//! estimates, and the law's direction and magnitude.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use spacemanip_control::{Gains, Law, Tsm, allocate, pseudo_inverse};

type B = SMatrix<f64, 6, 11>;

fn matrix<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
    proptest::collection::vec(-1.0f64..1.0, R * C).prop_map(|v| SMatrix::from_row_slice(&v))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// (9) with a full-row-rank B̂: B̂ v = Ĵᵀ u exactly, and v is the minimum-norm solution
    /// (orthogonal to the null space of B̂, i.e. in the row space).
    #[test]
    fn allocation_is_the_minimum_norm_right_inverse(b in matrix::<6, 11>(), j in matrix::<6, 6>(), u in matrix::<6, 1>()) {
        let u: SVector<f64, 6> = u.column(0).into();
        let v = allocate(&b, &j, &u).unwrap();
        let want = j.tr_mul(&u);
        prop_assert!((b * v - want).amax() < 1e-9 * (1.0 + want.amax()));
        // Row-space check: v = B̂ᵀ y for the least-squares y.
        let y = (b * b.transpose()).lu().solve(&(b * v)).unwrap();
        prop_assert!((b.transpose() * y - v).amax() < 1e-8 * (1.0 + v.amax()));
        let pinv = pseudo_inverse(&b).unwrap();
        prop_assert!((pinv * want - v).amax() < 1e-8 * (1.0 + v.amax()));
    }

    /// Law (20): u is anti-parallel to s with magnitude (c/a)(W + c0) min(1, ‖s‖/ε).
    #[test]
    fn boundary_layer_law_magnitude(s in matrix::<6, 1>(), scale in -6.0f64..1.0, w in 0.0f64..10.0) {
        let law: Tsm<6> = Tsm::new(Gains::paper()).unwrap();
        let s: SVector<f64, 6> = s.column(0) * 10f64.powf(scale);
        prop_assume!(s.norm() > 0.0);
        let u = law.task_control(&s, w);
        let g = law.gains();
        let want = law.c() / g.a * (w + g.c0) * (s.norm() / g.eps).min(1.0);
        prop_assert!((u.norm() - want).abs() <= 1e-9 * want);
        prop_assert!((u.dot(&s) + u.norm() * s.norm()).abs() <= 1e-9 * u.norm() * s.norm());
    }
}

#[test]
fn rank_deficient_estimate_is_a_named_error() {
    let mut b = B::zeros();
    for k in 0..5 {
        b[(k, k)] = 1.0;
    }
    let err = allocate(&b, &SMatrix::identity(), &SVector::repeat(1.0)).unwrap_err();
    assert!(err.to_string().contains("rank deficient"), "{err}");
}

/// (20) is (15) outside the layer, at its edge included, and (15) scaled by `‖s‖/ε` inside;
/// as `ε → 0` it becomes (15) at every `s ≠ 0`.
#[test]
fn sign_law_is_the_limit_of_the_boundary_layer_law() {
    let with = |law: Law, eps: f64| -> Tsm<6> {
        Tsm::new(Gains {
            law,
            eps,
            ..Gains::paper()
        })
        .unwrap()
    };
    let dir = SVector::<f64, 6>::from([0.3, -0.1, 0.0, 0.2, 0.05, -0.4]).normalize();
    let w = 1.0;
    for s_norm in [0.5, 0.01, 0.004, 1e-5] {
        let s = dir * s_norm;
        let sign = with(Law::Sign, 0.01).task_control(&s, w);
        // (15): magnitude (c/a)(W + c0) = 240 · 1.77 whatever ‖s‖.
        assert!((sign.norm() - 240.0 * 1.77).abs() < 1e-9, "{s_norm}");
        let layer = with(Law::BoundaryLayer, 0.01).task_control(&s, w);
        let scale = (s_norm / 0.01).min(1.0);
        assert!(
            (layer - sign * scale).amax() <= 1e-12 * sign.amax(),
            "‖s‖ = {s_norm}: {layer} vs {scale} × {sign}"
        );
        // A layer thinner than ‖s‖: the two laws agree.
        let thin = with(Law::BoundaryLayer, 0.5 * s_norm).task_control(&s, w);
        assert!((thin - sign).amax() <= 1e-12 * sign.amax(), "{s_norm}");
    }
}

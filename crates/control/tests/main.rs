//! Integration tests of the control crate: allocation properties on random full-rank
//! estimates, and the law's direction and magnitude.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use spacemanip_control::{ControlInput, Gains, Law, Tsm, allocate, pseudo_inverse};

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
        let want = j.tr_mul(&u);
        let v = allocate(&b, &want).unwrap();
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
        let law = Tsm::new(Gains::paper()).unwrap();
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
    let err = allocate(&b, &SVector::<f64, 6>::repeat(1.0)).unwrap_err();
    assert!(err.to_string().contains("rank deficient"), "{err}");
}

/// (20) is (15) outside the layer, at its edge included, and (15) scaled by `‖s‖/ε` inside;
/// as `ε → 0` it becomes (15) at every `s ≠ 0`.
#[test]
fn sign_law_is_the_limit_of_the_boundary_layer_law() {
    let with = |law: Law, eps: f64| -> Tsm {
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

/// A control input from owned parts.
struct Parts<N: nalgebra::Dim>
where
    nalgebra::DefaultAllocator:
        nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<N, N>,
{
    e: nalgebra::OVector<f64, N>,
    e_dot: nalgebra::OVector<f64, N>,
    pdd: nalgebra::OVector<f64, N>,
    bias: nalgebra::OVector<f64, N>,
    j_hat: nalgebra::OMatrix<f64, N, N>,
    mass: nalgebra::OMatrix<f64, N, N>,
    nle: nalgebra::OVector<f64, N>,
}

impl<N: nalgebra::Dim> Parts<N>
where
    nalgebra::DefaultAllocator:
        nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<N, N>,
{
    fn input(&self) -> ControlInput<'_, N> {
        ControlInput {
            e: &self.e,
            e_dot: &self.e_dot,
            pdd_d: &self.pdd,
            bias: &self.bias,
            v_norm_sq: 0.3,
            disturbance_gain: 1.7,
            j_hat: &self.j_hat,
            mass: &self.mass,
            nle: &self.nle,
            bound_rate: None,
        }
    }
}

fn parts6() -> Parts<nalgebra::Const<6>> {
    let v = |k: f64| SVector::<f64, 6>::from_fn(|i, _| ((i as f64 + 1.0) * k).sin());
    Parts {
        e: v(0.7) * 1e-3,
        e_dot: v(1.3) * 1e-2,
        pdd: v(2.1),
        bias: v(0.4),
        j_hat: SMatrix::<f64, 6, 6>::from_fn(|r, c| ((r * 6 + c) as f64 * 0.29).cos())
            + SMatrix::identity() * 2.0,
        mass: SMatrix::<f64, 6, 6>::from_fn(|r, c| if r == c { 3.0 + r as f64 } else { 0.1 }),
        nle: v(3.3),
    }
}

/// The baselines by hand: PD `y = Ĵᵀ(−K_p e − K_d ė)`, computed torque
/// `y = M̂ Ĵ⁻¹(p̈_d − K_d ė − K_p e − J̇v) + Ĉv`; neither has a sliding vector or a state.
#[test]
fn baselines_by_hand() {
    use spacemanip_control::{ComputedTorque, Controller, PdGains, TransposePd};
    let p = parts6();
    let input = p.input();
    let gains = PdGains { kp: 4.0, kd: 1.5 };
    let z = SVector::<f64, 6>::repeat(7.0);
    let pd = TransposePd::new(gains).unwrap();
    let c = pd.control(&(), &z, &input).unwrap();
    let u = -p.e * 4.0 - p.e_dot * 1.5;
    assert_eq!(c.u, u);
    assert!((c.y - p.j_hat.transpose() * u).amax() < 1e-15);
    assert_eq!((c.scale, c.w_bound), (1.0, 0.0));
    assert_eq!((c.s.amax(), c.z_dot.amax()), (0.0, 0.0));
    let ct = ComputedTorque::new(gains).unwrap();
    let c = ct.control(&(), &z, &input).unwrap();
    let a = p.pdd - p.e_dot * 1.5 - p.e * 4.0 - p.bias;
    let tau = p.mass * p.j_hat.try_inverse().unwrap() * a + p.nle;
    assert!((c.y - tau).amax() < 1e-12 * tau.amax(), "{} vs {tau}", c.y);
    assert_eq!(c.u, c.y);
    // A singular Ĵ is named.
    let mut q = parts6();
    q.j_hat.set_row(3, &(q.j_hat.row(1) * 2.0));
    let err = ct.control(&(), &z, &q.input()).unwrap_err();
    assert!(err.to_string().contains("Ĵ is singular"), "{err}");
    assert!(TransposePd::new(PdGains { kp: -1.0, kd: 1.0 }).is_err());
    assert!(
        ComputedTorque::new(PdGains {
            kp: 1.0,
            kd: f64::NAN
        })
        .is_err()
    );
}

/// One law, two sizes: the TSM command at run-time size is the fixed-size one, bit for bit.
#[test]
fn the_law_at_run_time_size_is_the_fixed_size_law() {
    use nalgebra::{DMatrix, DVector};
    use spacemanip_control::Controller;
    let p = parts6();
    let law = Tsm::new(Gains::paper()).unwrap();
    let dv = |x: &SVector<f64, 6>| DVector::from_column_slice(x.as_slice());
    let dm = |x: &SMatrix<f64, 6, 6>| DMatrix::from_column_slice(6, 6, x.as_slice());
    let d = Parts {
        e: dv(&p.e),
        e_dot: dv(&p.e_dot),
        pdd: dv(&p.pdd),
        bias: dv(&p.bias),
        j_hat: dm(&p.j_hat),
        mass: dm(&p.mass),
        nle: dv(&p.nle),
    };
    let z = SVector::<f64, 6>::from_fn(|i, _| 1e-3 * i as f64);
    let fixed = law.control(&law.start(&p.input()), &z, &p.input()).unwrap();
    let start = law.start(&d.input());
    let dynamic = law.control(&start, &dv(&z), &d.input()).unwrap();
    assert_eq!(dynamic.y.as_slice(), fixed.y.as_slice());
    assert_eq!(dynamic.s.as_slice(), fixed.s.as_slice());
    assert_eq!(dynamic.z_dot.as_slice(), fixed.z_dot.as_slice());
    assert_eq!(
        (dynamic.scale, dynamic.w_bound),
        (fixed.scale, fixed.w_bound)
    );
    // s = ė − ė(0) + z = z here; W = w1 ‖v‖² + w2 α + ‖ż − p̈_d‖ with α = 1.7 · F_bound.
    assert!((fixed.s - z).amax() < 1e-18);
    let w = 0.3 + 0.02 * 1.7 + (fixed.z_dot - p.pdd).norm();
    assert!((fixed.w_bound - w).abs() < 1e-14);
    assert!((fixed.u - fixed.s * fixed.scale).amax() == 0.0);
}

use super::*;
use nalgebra::{DimName, U6, U11};
use spacemanip_control::{PdGains, TransposePd};
use spacemanip_model::Vec6;

type State = LoopState<U6>;
const F: Force = [0.3, 0.5, 0.0];

#[test]
fn cusp_jacobian_z_rows_match_finite_differences_at_rest() {
    use rand::SeedableRng;
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(3),
    );
    let (cl, mut x) = ClosedLoop::paper(unc, ForceSignal::constant(&[0.3, 0.5]));
    // Off the trajectory by centimetres (far from the cusps of sig(e)); q̇ = 0, so the
    // omitted D2 ∂(Jq̇)/∂q vanishes and the q columns are exact.
    for (i, dq) in [0.02, -0.03, 0.05, 0.04, -0.02, 0.03].iter().enumerate() {
        x[i] += dq;
    }
    let t = 0.7;
    let zdot = |t: f64, x: &State| -> Vec6 {
        cl.rhs_at(t, x, &F, None)
            .unwrap()
            .fixed_rows::<6>(12)
            .into()
    };
    let column = |x: &State, k: usize| {
        let h = 1e-6;
        let (mut p, mut m) = (*x, *x);
        p[k] += h;
        m[k] -= h;
        (zdot(t, &p) - zdot(t, &m)) / (2.0 * h)
    };
    let cusp = |x: &State| cl.evaluate_with_cusp(t, x, &F, None).unwrap().1;
    let cj = cusp(&x).unwrap();
    let (dq, dt) = (cj.z_q, cj.z_t);
    for k in 0..6 {
        let want = dq.column(k);
        assert!(
            (column(&x, k) - want).amax() < 1e-5 * want.amax().max(1.0),
            "q column {k}"
        );
    }
    let h = 1e-6;
    let ft = (zdot(t + h, &x) - zdot(t - h, &x)) / (2.0 * h);
    assert!((ft - dt).amax() < 1e-5 * dt.amax().max(1.0));
    // The q̇ columns, with every ė_i away from its cusp.
    for i in 6..12 {
        x[i] = 0.01 * (i as f64 - 8.5);
    }
    let dqd = cusp(&x).unwrap().z_qd;
    for k in 0..6 {
        let want = dqd.column(k);
        let got = column(&x, k + 6);
        assert!(
            (got - want).amax() < 1e-5 * want.amax().max(1.0),
            "q̇ column {k}"
        );
    }
    // A baseline has no z.
    let pd = TransposePd::new(PdGains { kp: 1.0, kd: 1.0 }).unwrap();
    let (pd, _) = cl.clone().with_controller(pd, &x);
    assert!(pd.evaluate_with_cusp(t, &x, &F, None).unwrap().1.is_none());
}

#[test]
fn cusp_jacobian_completes_the_fixed_bound_jacobian() {
    use rand::SeedableRng;
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(5),
    );
    let (cl, mut x) = ClosedLoop::paper(unc, ForceSignal::constant(&[0.3, 0.5]));
    let (t, f) = (0.4, F);
    for (i, dq) in [0.02, -0.03, 0.05, 0.04, -0.02, 0.03].iter().enumerate() {
        x[i] += dq;
    }
    // The q̈ rows: d/dx rhs = d/dx rhs_fixed_bound_rate + qdd_w (∂W/∂x)ᵀ, away from the
    // cusps; q columns at rest (the omitted O(‖q̇‖) term vanishes), q̇ columns in motion.
    let check = |x: &State, columns: std::ops::Range<usize>| {
        let (ev, c) = cl.evaluate_with_cusp(t, x, &f, None).unwrap();
        let (z_dot, c): (Vec6, _) = (ev.x_dot.fixed_rows::<6>(12).into(), c.unwrap());
        assert!(c.qdd_w.amax() > 0.0);
        for k in columns {
            let h = 1e-7;
            let (mut p, mut m) = (*x, *x);
            p[k] += h;
            m[k] -= h;
            let d =
                |a: State, b: State| -> Vec6 { ((a - b) / (2.0 * h)).fixed_rows::<6>(6).into() };
            let full = d(
                cl.rhs_at(t, &p, &f, None).unwrap(),
                cl.rhs_at(t, &m, &f, None).unwrap(),
            );
            let fixed = d(
                cl.rhs_frozen_at(t, &p, &f, None, &z_dot).unwrap(),
                cl.rhs_frozen_at(t, &m, &f, None, &z_dot).unwrap(),
            );
            let w = if k < 6 { c.w_q[k] } else { c.w_qd[k - 6] };
            let want = fixed + c.qdd_w * w;
            assert!(
                (full - want).amax() < 1e-5 * full.amax().max(1.0),
                "column {k}: {full} vs {want}"
            );
            assert!(
                (full - fixed).amax() > 1e-3 * full.amax(),
                "column {k}: no W path"
            );
        }
    };
    check(&x, 0..6);
    for i in 6..12 {
        x[i] = 0.01 * (i as f64 - 8.5);
    }
    check(&x, 6..12);
}

/// [`System::analytic_jacobian`] completes central differences of
/// [`System::rhs_smooth`] to those of [`System::rhs`] away from the cusps (every `ė_i`
/// well away from 0, so in motion): the `q̇` and `z` columns (the pieces leave out the
/// `O(‖q̇‖)` part of the `q` columns, which a W-method tolerates).
#[test]
fn the_analytic_pieces_complete_the_smooth_jacobian() {
    use rand::SeedableRng;
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(6),
    );
    let (cl, mut x) = ClosedLoop::paper(unc, ForceSignal::constant(&[0.3, 0.5]));
    let t = 0.4;
    let (reference, input) = (cl.reference(t), cl.input_at(t));
    let check = |x: &State, columns: std::ops::Range<usize>| {
        let mut ws = cl.workspace();
        let mut obs = cl.observation();
        cl.observe(&mut ws, t, &reference, x, &input, None, true, &mut obs)
            .unwrap();
        let h = 1e-7;
        let differences = |f: &mut dyn FnMut(&State) -> State| {
            let mut jac = nalgebra::SMatrix::<f64, 18, 18>::zeros();
            for k in 0..18 {
                let (mut p, mut m) = (*x, *x);
                p[k] += h;
                m[k] -= h;
                jac.set_column(k, &((f(&p) - f(&m)) / (2.0 * h)));
            }
            jac
        };
        let mut scratch = cl.workspace();
        let full = differences(&mut |y| {
            let mut out = *y;
            cl.rhs(&mut scratch, t, &reference, y, &input, None, &mut out)
                .unwrap();
            out
        });
        let mut jac = differences(&mut |y| {
            let mut out = *y;
            cl.rhs_smooth(&mut scratch, t, &reference, y, &input, None, &obs, &mut out)
                .unwrap();
            out
        });
        let smooth = jac;
        let mut f_t = State::zeros();
        cl.analytic_jacobian(&ws, &obs, &mut jac, &mut f_t);
        // The rows of ż are the cusp Jacobian's, its ∂ż/∂z block zero (ż does not read z).
        let c = ws.cusp().unwrap();
        assert_eq!(jac.fixed_view::<6, 6>(12, 0), c.z_q);
        assert_eq!(jac.fixed_view::<6, 6>(12, 6), c.z_qd);
        assert_eq!(
            jac.fixed_view::<6, 6>(12, 12),
            nalgebra::SMatrix::<f64, 6, 6>::zeros()
        );
        assert_eq!(f_t.fixed_rows::<6>(12), c.z_t);
        let scale = full.amax();
        for k in columns {
            let (got, want) = (jac.column(k), full.column(k));
            assert!(
                (got - want).amax() < 1e-5 * scale,
                "column {k}: {got} vs {want}"
            );
            // The pieces matter for `q̇` (through `ė` in `ż` and `W`; `z` enters through
            // `s` alone, which is smooth).
            assert!(
                k >= 12 || (smooth.column(k) - want).amax() > 1e-3 * want.amax(),
                "column {k}"
            );
        }
    };
    for i in 0..6 {
        x[i] += 0.01 * (i as f64 - 2.5);
    }
    for i in 12..18 {
        x[i] = 0.02 * (i as f64 - 14.5);
    }
    for i in 6..12 {
        x[i] = 0.01 * (i as f64 - 8.5);
    }
    check(&x, 6..18);
}

/// The loop's determinant check at a static size (the 6 × 6 straight-line kernel) and at a
/// run-time one (the per-size LU), each against nalgebra's determinant and the row norms.
#[test]
fn determinant_and_bound_at_static_and_run_time_sizes_match_nalgebra() {
    let a = spacemanip_model::Mat6::from_fn(|r, c| {
        (((r * 6 + c) * (r + 2 * c + 1)) as f64 * 0.37).sin()
    });
    let (det, bound) = determinant_and_bound(&a, &mut a.clone());
    assert!((det - a.determinant()).abs() < 1e-13 * det.abs());
    let rows: f64 = (0..6).map(|r| a.row(r).norm()).product();
    assert!((bound - rows).abs() < 1e-13 * rows);
    assert!(det.abs() <= bound);
    let d = nalgebra::DMatrix::from_fn(9, 9, |r, c| {
        (((r * 9 + c) * (r + 2 * c + 1)) as f64 * 0.37).sin()
    });
    let (det_d, bound_d) = determinant_and_bound(&d, &mut d.clone());
    assert!((det_d - d.determinant()).abs() < 1e-12 * det_d.abs());
    let rows_d: f64 = (0..9).map(|r| d.row(r).norm()).product();
    assert!((bound_d - rows_d).abs() < 1e-13 * rows_d);
    assert!(det_d.abs() <= bound_d);
    let mut s = d.clone();
    s.set_row(2, &(d.row(4) * 3.0));
    assert!(determinant_and_bound(&s, &mut s.clone()).0.abs() < 1e-14 * bound_d);
}

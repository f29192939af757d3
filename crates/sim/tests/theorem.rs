//! Theorem 1, sampled on the true plant.
//!
//! Claim (18): with `V = ½⟨s, s⟩` (16), the law (9), (15) and the gain
//! `c = c' / (1 − (b1 + b2)/a)`, `c' > 1`, every state satisfying (7), (8), (14) and (2) has
//! `V̇ = ⟨s, ṡ⟩ ≤ ‖s‖ (W + c0)(−c + c b1/a + c b2/a) + ‖s‖ W = −((c' − 1) W + c' c0) ‖s‖` for
//! `s ≠ 0` — the sharpest bound the proof gives; (19)'s `−(c' − 1) c0 ‖s‖` drops the `W`
//! terms, and with it a law whose gain is badly wrong passes wherever `W` is large. The
//! boundary-layer law (20) coincides with (15) for `‖s‖ ≥ ε`, so the same holds there. Here `ṡ` is not taken from (13) but from the
//! true plant (1) through the closed loop: `ṡ = J q̈ + J̇ q̇ − p̈_d + ż`, with `q̈` and `ż` from
//! [`ClosedLoop::evaluate`] (true `M`, `C`, `J`, `J̇`, `B`, `d`; the law sees `Ĵ`, `B̂`).
//!
//! Each case draws a time `t ∈ [0, 25)` s, a state `(q, q̇)` around the paper's trajectory
//! (26) — `q = q_d(t) + δq`, `q̇ = J⁻¹ṗ_d + δq̇`, offsets from 1e-6 to 1 —, a model error
//! `ΔJ, ΔB ~ σ N(0, 1)` with `σ ∈ [1e-6, 5e-4]`, in half of the cases with a structured part
//! of `ΔB` that weakens the actuators along the weakest task direction (see
//! [`structured_b_hat`]: random errors of this size barely move
//! `λ_min(sym J M⁻¹ B B̂⁺ Ĵᵀ)` below `λ_min(Ĵ M⁻¹ Ĵᵀ)`, so they alone cannot tell `c` from
//! `c'`), an end-effector force `‖F‖ ≤ F_bound` (so `‖d‖ = ‖J_{e,xy}ᵀ F‖ ≤ α`, (2)), and a
//! sliding vector `s` (through the integral `z` of (12)). The gains `a`, `b1`, `b2` are built
//! from the case itself — `a = κ λ_min`, `b_i = b_i-term / κ`, `κ ∈ [0.5, 1)` — and the case
//! is rejected unless (8) holds. `W = max(W_(14), ‖R‖)`, obtained by scaling the construction
//! parameter `w` of (14) where the paper's `w1 = 1`, `w2 = 0.02` fall short (see [`check`]).
//! The paper's `σ = 0.1` is far outside this range: see `examples/check_paper.rs`.
//!
//! A third of the cases aim `s` at the weakest direction of the closed-loop input matrix
//! `Q = J M⁻¹ B B̂⁺ Ĵᵀ` of (13), signed so that `R` pushes outward, and a third at the direction
//! that minimises the slack of (18) in the plane of that direction and `R` (the slack is
//! `(c/a)(W + c0) ŝᵀ sym(Q) ŝ − ŝ·R` plus a constant): there `V̇` is closest to its bound, and
//! that is where a wrong law shows. Five mutants — the law with the wrong sign, a gain
//! `c = c'` that ignores `b1 + b2`, the gain scaled by 0.6, a bound `W` without its
//! `w1 ‖q̇‖²` term, and `α = 0` in `W` — must be caught by the same property, each by the
//! decrease (18) itself (deterministically seeded searches below).

use nalgebra::{DimName, U6, U11};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestError, TestRng, TestRunner};
use rand::SeedableRng;
use spacemanip_control::{Gains, Law, Tsm, Uncertainty, pseudo_inverse};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{Mat6, Model, Params, ThrusterMode, Vec2, Vec6, Vec11};
use spacemanip_sim::hypotheses::solve_kinematics;
use spacemanip_sim::*;

use crate::paper_robot_loop;

/// Force bound `F_bound` of `α = ‖J_{e,xy}ᵀ‖ F_bound` (2) `[N]`.
const F_BOUND: f64 = 1.0;

fn q0() -> Vec6 {
    Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161])
}

/// The law under test or a deliberately broken one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Variant {
    /// Law (15)/(20) with `c` of Theorem 1.
    Paper,
    /// `u → −u`.
    WrongSign,
    /// `c = c'`: the gains claim `b1 = b2 = 0`.
    GainIgnoresB,
    /// `u → 0.6 u`: a gain 40 % short of Theorem 1's.
    GainScaled,
    /// `W` of (14) without its `w1 ‖q̇‖²` term.
    BoundWithoutRates,
    /// `α = 0` in `W` (14): the disturbance bound (2) left out.
    AlphaZero,
}

/// Where a case points the sliding vector `s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Aim {
    /// The case's random direction.
    Random,
    /// The weakest direction of the input matrix `Q` of (13), perturbed by `gamma`.
    Weakest,
    /// The direction of least slack in (18), in the plane of the weakest direction and `R`.
    Tightest,
}

/// One sampled instant.
#[derive(Debug, Clone)]
struct Case {
    law: Law,
    /// Time `[s]`.
    t: f64,
    /// `q − q_d(t)`.
    dq: Vec6,
    /// `q̇ − J(q)⁻¹ ṗ_d(t)`.
    dqd: Vec6,
    /// End-effector force `[N]`, `‖F‖ ≤ F_bound`.
    force: [f64; 2],
    /// Spread of the model error.
    sigma: f64,
    /// Seed of `ΔJ, ΔB`.
    seed: u64,
    /// Strength `τ ∈ [0, 1)` of the structured part of `ΔB` (0: none).
    tau: f64,
    /// Conservativeness of `a`, `b1`, `b2`.
    kappa: f64,
    /// Raw direction of `s`.
    dir: Vec6,
    /// Where `s` points.
    aim: Aim,
    /// Rates `q̇` chosen so that `R` lies along the weakest input direction (else random).
    align: bool,
    /// Perturbation of the aimed direction.
    gamma: f64,
    /// `‖s‖`.
    s_norm: f64,
}

fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.log10()..hi.log10()).prop_map(|e| 10f64.powf(e))
}

prop_compose! {
    /// Cases for `law`: `‖s‖ ∈ [ε, 10]` for (20) (the claim's region), `[1e-8, 10]` for (15).
    fn case(law: Law)(
        t in 0.0..25.0f64,
        dq in prop::array::uniform6(-1.0..1.0f64),
        dq_scale in log_uniform(1e-6, 1.0),
        dqd in prop::array::uniform6(-1.0..1.0f64),
        dqd_scale in log_uniform(1e-6, 1.0),
        force in prop::array::uniform2(-1.0..1.0f64),
        force_scale in log_uniform(1e-6, 1.0),
        sigma in log_uniform(1e-6, 5e-4),
        seed in any::<u64>(),
        structured in any::<bool>(),
        tau in 0.0..0.95f64,
        kappa in 0.5..0.999f64,
        dir in prop::array::uniform6(-1.0..1.0f64),
        aim in prop_oneof![Just(Aim::Random), Just(Aim::Weakest), Just(Aim::Tightest)],
        align in any::<bool>(),
        gamma in log_uniform(1e-4, 1.0),
        s_norm in log_uniform(if law == Law::Sign { 1e-8 } else { Gains::paper().eps }, 10.0),
    ) -> Case {
        let f = Vec2::from(force);
        // Into the disc ‖F‖ ≤ F_bound, then scaled.
        let f = f / f.norm().max(1.0) * (F_BOUND * force_scale);
        Case {
            law,
            t,
            dq: Vec6::from(dq) * dq_scale,
            dqd: Vec6::from(dqd) * dqd_scale,
            force: [f.x, f.y],
            sigma,
            seed,
            tau: if structured { tau } else { 0.0 },
            kappa,
            dir: Vec6::from(dir),
            aim,
            align,
            gamma,
            s_norm,
        }
    }
}

/// `(λ_min, unit eigenvector)` of the symmetric part of `a`.
fn min_eig_sym(a: &Mat6) -> (f64, Vec6) {
    let eig = ((a + a.transpose()) * 0.5).symmetric_eigen();
    let k = eig.eigenvalues.imin();
    (eig.eigenvalues[k], eig.eigenvectors.column(k).into_owned())
}

/// The structured part of the model error: `B̂ = L B̂₀` with `L⁻¹ = I − β y ẑᵀ`, chosen so
/// that the plant delivers only `1 − τ` of the commanded task effort along the weakest
/// direction `v` of `Q₀ = J M⁻¹ B B̂₀⁺ Ĵᵀ` (13): then `B̂⁺ = B̂₀⁺ L⁻¹` and
/// `Q = J M⁻¹ B B̂⁺ Ĵᵀ = Q₀ − β v vᵀ`, `β = τ vᵀQ₀v` — a `B̂` that overrates the actuators
/// along `v`. This is the error the `b2` term of (8) exists for: the proof's bound
/// `λ_min(sym Q) ≥ a − b1 − b2` is then nearly attained. `τ = 0` returns `B̂₀`.
#[allow(non_snake_case)] // M, J, B are the paper's names.
fn structured_b_hat(
    dy: &spacemanip_model::Dynamics,
    j_hat: &Mat6,
    b_hat0: &spacemanip_model::Mat6x11,
    tau: f64,
) -> spacemanip_model::Mat6x11 {
    if tau == 0.0 {
        return *b_hat0;
    }
    let Minv = dy.M.try_inverse().unwrap();
    let g = dy.J * Minv * dy.B.matrix() * pseudo_inverse(b_hat0).unwrap();
    let (_, v) = min_eig_sym(&(g * j_hat.transpose()));
    let beta = tau * v.dot(&(g * j_hat.transpose() * v));
    // g y = v and Ĵ z = v, so J M⁻¹ B B̂₀⁺ (β y zᵀ) Ĵᵀ = β v vᵀ.
    let y = g.lu().solve(&v).unwrap();
    let z = j_hat.lu().solve(&v).unwrap();
    let l_inv = Mat6::identity() - y * z.transpose() * beta;
    l_inv.try_inverse().unwrap() * b_hat0
}

/// Builds the case's closed loop and checks (18), `V̇ ≤ −((c' − 1) W + c' c0) ‖s‖`, with `ṡ`
/// from the plant and `W` the admissible bound computed here (not the law's own).
#[allow(non_snake_case)] // M, J, B are the paper's names.
fn check(case: &Case, variant: Variant) -> Result<(), TestCaseError> {
    let model = Model::new(Params::default()).unwrap();
    let tr = PaperTrajectory::default();
    let (p_d, pd_d, pdd_d) = tr.eval(case.t);
    let q_d = solve_kinematics(&model, &p_d, &q0(), case.t).unwrap();
    let q = q_d + case.dq;
    let Some(qd_d) = model.jacobian(&q).lu().solve(&pd_d) else {
        return Err(TestCaseError::reject("J(q) singular"));
    };
    let mut qd = qd_d + case.dqd;
    let mut dy = model.evaluate(&q, &qd);
    let random: Uncertainty<U6, U11> = Uncertainty::draw(
        case.sigma,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(case.seed),
    );
    let J = dy.J;
    let j_hat = J + random.dj;
    let b_hat = structured_b_hat(&dy, &j_hat, &(dy.B.matrix() + random.db), case.tau);
    let unc = Uncertainty {
        dj: random.dj,
        db: b_hat - dy.B.matrix(),
    };

    // Hypotheses (7)–(8) with the true M, computed here independently of the hypotheses
    // module (explicit inverse rather than its Cholesky solves).
    let Minv = dy.M.try_inverse().unwrap();
    let b_pinv = pseudo_inverse(&b_hat).unwrap();
    let (lambda_min, _) = min_eig_sym(&(j_hat * Minv * j_hat.transpose()));
    let b1_term = min_eig_sym(&((J - j_hat) * Minv * j_hat.transpose()))
        .0
        .abs();
    let b2_term = min_eig_sym(&(J * Minv * (dy.B.matrix() - b_hat) * b_pinv * j_hat.transpose()))
        .0
        .abs();
    let (a, b1, b2) = (
        case.kappa * lambda_min,
        b1_term / case.kappa,
        b2_term / case.kappa,
    );
    prop_assume!(a > 0.0 && b1 + b2 < a, "(7)–(8) fail");

    // The input matrix of (13) and its weakest direction depend on q only.
    let input_matrix = J * Minv * dy.B.matrix() * b_pinv * j_hat.transpose();
    let (_, weakest) = min_eig_sym(&input_matrix);
    if case.align {
        // Rates whose error ė makes ż ≈ ω1 sig(ė)^{3/4} — and with it R — point along the
        // weakest direction: ė ∝ sig(v)^{4/3}, of size ‖δq̇‖. Where R and the weakest
        // direction are far apart, no s is near the bound of (18) for every term of W.
        let e_dot = weakest.map(|x| x.signum() * x.abs().powf(4.0 / 3.0));
        let e_dot = e_dot.normalize() * case.dqd.norm();
        qd = qd_d + J.lu().solve(&e_dot).unwrap();
        dy = model.evaluate(&q, &qd);
    }

    // (2): ‖d‖ ≤ α = ‖J_{e,xy}ᵀ‖ F_bound, by construction of F.
    let d = dy.disturbance(&Vec2::from(case.force));
    let alpha = J
        .fixed_rows::<2>(0)
        .into_owned()
        .svd(false, false)
        .singular_values[0]
        * F_BOUND;
    prop_assert!(d.norm() <= alpha * (1.0 + 1e-12));

    // R of (13) from the plant with v = 0: R = J q̈(v = 0) + J̇q̇ − p̈_d + ż, with ż of (12)
    // written out here (not the control crate's).
    let p = Gains::paper();
    let e = dy.p - p_d;
    let e_dot = J * qd - pd_d;
    let sig = |x: &Vec6, a: f64| x.map(|v| v.signum() * v.abs().powf(a));
    let z_dot =
        sig(&e, p.alpha1) * p.omega0 + sig(&e_dot, 2.0 * p.alpha1 / (1.0 + p.alpha1)) * p.omega1;
    let qdd_free = dy.acceleration(&Vec11::zeros(), &d).unwrap();
    let r = J * qdd_free + dy.jdot_qd - pdd_d + z_dot;
    // W must bound ‖R‖ (14). W is formula (14) with the paper's w1 = 1, w2 = 0.02 where that
    // already bounds ‖R‖; elsewhere its construction parameter w is scaled up,
    // (w1, w2) → k (w1, w2), to the smallest k giving W = ‖R‖. So W = max(W_(14), ‖R‖):
    // the tightest admissible bound.
    let bound_14 = |k: f64| k * (p.w1 * qd.norm_squared() + p.w2 * alpha) + (z_dot - pdd_d).norm();
    let (w_paper, w_rest) = (bound_14(1.0), bound_14(0.0));
    let k = if w_paper >= r.norm() {
        1.0
    } else {
        (r.norm() - w_rest) / (w_paper - w_rest) * (1.0 + 1e-12)
    };
    // The admissible bound of (14), as the correct law must compute it.
    let w_true = bound_14(k);
    let (gb1, gb2) = match variant {
        Variant::GainIgnoresB => (0.0, 0.0),
        _ => (b1, b2),
    };
    let f_bound = if variant == Variant::AlphaZero {
        0.0
    } else {
        F_BOUND
    };
    let gains = Gains {
        a,
        b1: gb1,
        b2: gb2,
        f_bound,
        w1: if variant == Variant::BoundWithoutRates {
            0.0
        } else {
            p.w1 * k
        },
        w2: p.w2 * k,
        law: case.law,
        ..p
    };
    let law = Tsm::new(gains).unwrap();
    // The correct law's gain, whatever the variant.
    let c_true = p.c_prime / (1.0 - (b1 + b2) / a);

    // The direction of s.
    let raw = case.dir / case.dir.norm().max(1e-300);
    let s_hat = match case.aim {
        Aim::Random => raw,
        Aim::Weakest => {
            let s = (weakest + raw * case.gamma).normalize();
            if s.dot(&r) < 0.0 { -s } else { s }
        }
        Aim::Tightest => {
            // Least (c/a)(W + c0) ŝᵀ sym(Q) ŝ − ŝ·R over ŝ = cos θ v + sin θ r⊥.
            let r_perp = r - weakest * weakest.dot(&r);
            let r_perp = if r_perp.norm() > 1e-12 * r.norm().max(1e-300) {
                r_perp.normalize()
            } else {
                raw
            };
            let sym = (input_matrix + input_matrix.transpose()) * 0.5;
            let scale = c_true / a * (w_true + p.c0);
            let slack = |s: &Vec6| scale * s.dot(&(sym * s)) - s.dot(&r);
            (0..3600)
                .map(|i| {
                    let th = i as f64 * std::f64::consts::TAU / 3600.0;
                    (weakest * th.cos() + r_perp * th.sin()).normalize()
                })
                .min_by(|x, y| slack(x).total_cmp(&slack(y)))
                .unwrap()
        }
    };
    prop_assume!(s_hat.norm() > 0.5);
    let s = s_hat * case.s_norm;

    let (cl, mut x) = paper_robot_loop(
        ThrusterMode::Bidirectional,
        law,
        unc,
        ForceSignal::constant(&case.force),
        &q,
        &qd,
    );
    // z of (12) such that s = ė − ė(0) + z.
    let z = s - (e_dot - cl.start().e_dot0);
    x.fixed_rows_mut::<6>(12).copy_from(&z);
    let force = [case.force[0], case.force[1], 0.0];
    let mut ev = cl.evaluate(case.t, &x, &force, None).unwrap();
    prop_assert!(
        (ev.s - s).norm() <= 1e-9 * s.norm().max(1e-6),
        "s {:?} vs {s:?}",
        ev.s
    );
    prop_assert!(w_true >= r.norm(), "(14): W {w_true} < ‖R‖ {}", r.norm());
    if variant == Variant::Paper {
        prop_assert!(
            (ev.w_bound - w_true).abs() <= 1e-11 * w_true,
            "the law's W {} vs (14) {w_true}",
            ev.w_bound
        );
    }
    let scale_output = match variant {
        Variant::WrongSign => Some(-1.0),
        Variant::GainScaled => Some(0.6),
        _ => None,
    };
    if let Some(k) = scale_output {
        let held = Held {
            u: ev.u * k,
            v_cmd: ev.v_cmd * k,
            valves: None,
        };
        ev = cl.evaluate(case.t, &x, &force, Some(&held)).unwrap();
    }

    // ṡ from the true plant: s = J q̇ − ṗ_d − ė(0) + z, so ṡ = J q̈ + J̇q̇ − p̈_d + ż.
    let qdd: Vec6 = ev.x_dot.fixed_rows::<6>(6).into();
    let zd: Vec6 = ev.x_dot.fixed_rows::<6>(12).into();
    let s_dot = J * qdd + dy.jdot_qd - pdd_d + zd;
    // … and it is (13): ṡ = J M⁻¹ B B̂⁺ Ĵᵀ u + R.
    let controlled = input_matrix * ev.u;
    let scale = controlled.norm() + r.norm();
    prop_assert!(
        (s_dot - (controlled + r)).norm() <= 1e-8 * scale,
        "(13) off by {:e} of {scale:e}",
        (s_dot - (controlled + r)).norm()
    );

    let v_dot = s.dot(&s_dot);
    let bound = -((p.c_prime - 1.0) * w_true + p.c_prime * p.c0) * s.norm();
    let tol = 1e-9 * s.norm() * scale;
    prop_assert!(
        v_dot <= bound + tol,
        "V̇ = {v_dot:e} > −((c' − 1) W + c' c0) ‖s‖ = {bound:e} (‖s‖ {:e}, W {w_true:e}, \
         ‖R‖ {:e}, a {a:e}, b1 {b1:e}, b2 {b2:e}, c {})",
        s.norm(),
        r.norm(),
        law.c()
    );

    if variant == Variant::Paper {
        // The hypotheses module agrees with this construction.
        let h = HypothesisSample::evaluate(&cl, case.t, &x, &force).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-8 * y.abs().max(1e-12);
        prop_assert!(close(h.lambda_min, lambda_min), "{h:?}");
        prop_assert!(
            close(h.b1_term, b1_term) && close(h.b2_term, b2_term),
            "{h:?}"
        );
        prop_assert!(close(h.r_norm, r.norm()) && close(h.alpha, alpha), "{h:?}");
        prop_assert!(
            close(h.d_norm, d.norm()) && close(h.w_bound, ev.w_bound),
            "{h:?}"
        );
        prop_assert!(h.holds_all(), "{h:?}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(Config { cases: 256, ..Config::default() })]

    /// Law (20): (18) `V̇ ≤ −((c' − 1) W + c' c0) ‖s‖` for every `‖s‖ ≥ ε`.
    #[test]
    fn theorem_1_lyapunov_decrease_law_20_outside_layer(c in case(Law::BoundaryLayer)) {
        check(&c, Variant::Paper)?;
    }

    /// Law (15): (18) `V̇ ≤ −((c' − 1) W + c' c0) ‖s‖` for every `s ≠ 0`.
    #[test]
    fn theorem_1_lyapunov_decrease_law_15(c in case(Law::Sign)) {
        check(&c, Variant::Paper)?;
    }
}

/// Runs the property on a broken law with a fixed-seed runner; returns the counterexample.
/// The failure must be the decrease (18) itself, not another assertion of the property.
fn search_counterexample(variant: Variant, cases: u32) -> Case {
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 64,
        max_global_rejects: 16 * cases,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    match runner.run(&case(Law::BoundaryLayer), |c| check(&c, variant)) {
        Err(TestError::Fail(reason, c)) => {
            // The counterexample is the mutant's fault: the real law passes there.
            assert!(
                check(&c, Variant::Paper).is_ok(),
                "{:?}",
                check(&c, Variant::Paper)
            );
            assert!(
                reason.message().starts_with("V̇ = "),
                "{variant:?} caught by another assertion: {reason}"
            );
            eprintln!("{variant:?}: {reason}");
            c
        }
        Err(TestError::Abort(reason)) => panic!("search aborted: {reason}"),
        Ok(()) => panic!("{variant:?}: no counterexample in {cases} cases"),
    }
}

/// A test of the tests: the law with the wrong sign must violate (18).
#[test]
fn wrong_sign_law_violates_the_decrease() {
    search_counterexample(Variant::WrongSign, 64);
}

/// A test of the tests: `c = c'` (ignoring `b1 + b2`) must violate (18) for some state.
#[test]
fn gain_ignoring_b1_b2_violates_the_decrease() {
    let c = search_counterexample(Variant::GainIgnoresB, 1024);
    assert!(c.s_norm >= Gains::paper().eps);
}

/// A test of the tests: a gain 40 % short of Theorem 1's violates (18) (it passes (19),
/// `−(c' − 1) c0 ‖s‖`, wherever `W` is large).
#[test]
fn gain_scaled_by_0_6_violates_the_decrease() {
    search_counterexample(Variant::GainScaled, 256);
}

/// A test of the tests: `W` without the `w1 ‖q̇‖²` term of (14) violates (18).
#[test]
fn bound_without_the_rate_term_violates_the_decrease() {
    search_counterexample(Variant::BoundWithoutRates, 1024);
}

/// A test of the tests: `α = 0` — the disturbance bound (2) left out of `W` — violates (18).
#[test]
fn bound_without_the_disturbance_term_violates_the_decrease() {
    search_counterexample(Variant::AlphaZero, 1024);
}

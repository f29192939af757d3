//! Theorem 1 along closed-loop runs of the paper's scenario, started with `s` outside the
//! boundary layer (a perturbed integral `z(0)` of (12), so that `s(0) = z(0)`, `‖s(0)‖ = 10 ε`).
//!
//! - Under the hypotheses (checked along the run by [`HypothesisChecker`]): (19),
//!   `V̇ ≤ −(c' − 1) c0 ‖s‖`, is `d‖s‖/dt ≤ −(c' − 1) c0` while `‖s‖ ≥ ε`; so between accepted
//!   steps `‖s‖` falls at least that fast, and the layer is reached by
//!   `T ≤ (‖s(0)‖ − ε) / ((c' − 1) c0)`.
//! - The paper's own configuration violates the hypotheses (see `examples/check_paper.rs`);
//!   there the test records what still holds: `V` does not increase outside the layer and the
//!   layer is reached.

use nalgebra::{DimName, U6, U11};
use rand::SeedableRng;
use spacemanip_control::{Gains, Tsm, Uncertainty};
use spacemanip_disturbance::{ForceProcess, ForceSignal, Increment};
use spacemanip_model::{Model, Params, ThrusterMode, Vec6};
use spacemanip_sim::hypotheses::configurations_along;
use spacemanip_sim::*;

use crate::{PaperLoop, State, paper_robot_loop};

const T_END: f64 = 0.1;

fn q0() -> Vec6 {
    Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161])
}

/// The paper's force realisation (24), seeded as `examples/paper.rs`.
fn paper_force() -> ForceSignal {
    ForceProcess::brownian(&[0.3, 0.5], Increment::Paper, 1e-3)
        .unwrap()
        .realise(T_END, &mut rand_pcg::Pcg64Mcg::seed_from_u64(2))
}

/// `z(0)` with `‖z(0)‖ = 10 ε`: `s(0) = z(0)` since `ė(0)` is taken from the initial state.
fn perturbed_start(x0: &State, eps: f64) -> State {
    let dir = Vec6::new(1.0, -0.5, 0.3, 0.8, -0.2, 0.4).normalize();
    let mut x = *x0;
    x.fixed_rows_mut::<6>(12).copy_from(&(dir * (10.0 * eps)));
    x
}

/// `(t, ‖s‖)` at every accepted step.
fn run(
    cl: &PaperLoop,
    x0: &State,
    checker: &mut HypothesisChecker<'_, Model, Tsm, PaperTrajectory>,
) -> Vec<(f64, f64)> {
    let method = Method::Rosenbrock(Rosenbrock {
        rtol: 1e-8,
        atol: 1e-12,
        h_max: 1e-3,
        control_dt: None,
        jacobian_reuse: 4,
    });
    let options = Options {
        t_end: T_END,
        ..Options::default()
    };
    let mut trace = Vec::new();
    let mut obs = |ev: &Eval<Model>| {
        trace.push((ev.t, ev.s_norm()));
        checker.observe(ev)
    };
    simulate(cl, x0, &method, &options, &mut obs).unwrap();
    assert!(checker.error().is_none(), "{:?}", checker.error());
    trace
}

/// Largest `‖s_{k+1}‖ − ‖s_k‖ + rate (t_{k+1} − t_k)` over consecutive steps outside the
/// layer (≤ 0 if `‖s‖` falls at least at `rate`), and the first time `‖s‖ < ε`. Panics
/// unless at least 10 step pairs lie outside the layer (else the check says little).
fn decrease_and_reaching(trace: &[(f64, f64)], eps: f64, rate: f64) -> (f64, Option<f64>) {
    let mut worst = f64::NEG_INFINITY;
    let mut pairs = 0;
    for w in trace.windows(2) {
        let ((t0, s0), (t1, s1)) = (w[0], w[1]);
        if s0 >= eps && s1 >= eps {
            worst = worst.max(s1 - s0 + rate * (t1 - t0));
            pairs += 1;
        }
    }
    assert!(pairs >= 10, "only {pairs} steps outside the layer");
    let reach = trace.iter().find(|(_, s)| *s < eps).map(|(t, _)| *t);
    (worst, reach)
}

/// A model error small enough for (8), gains built from it, and a bound W that holds:
/// Theorem 1 applies along the run, and its rate and reaching time are met.
#[test]
fn lyapunov_rate_and_reaching_time_along_a_run_under_the_hypotheses() {
    let model = Model::new(Params::default()).unwrap();
    let unc = Uncertainty::draw(
        1e-5,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
    );
    // a, b1, b2 from the configurations solving f(q) = p_d(t) on the horizon (with margins,
    // since the run leaves the trajectory while s is outside the layer); w1, w2 generous
    // enough for (14) — the checker below verifies all of it on the states of the run.
    let probe = paper_robot_loop(
        ThrusterMode::Bidirectional,
        Tsm::new(Gains::paper()).unwrap(),
        unc.clone(),
        paper_force(),
        &q0(),
        &Vec6::zeros(),
    )
    .0;
    let times: Vec<f64> = (0..=10).map(|k| k as f64 * T_END / 10.0).collect();
    let mut stat = HypothesisChecker::new(&probe).unwrap();
    for (t, q) in configurations_along(&model, probe.trajectory(), &q0(), &times).unwrap() {
        let mut x = State::zeros();
        x.fixed_rows_mut::<6>(0).copy_from(&q);
        stat.add(&HypothesisSample::evaluate(&probe, t, &x, &[0.0; 3]).unwrap());
    }
    let st = stat.report();
    let gains = Gains {
        a: 0.5 * st.lambda_min_range.0,
        b1: 2.0 * st.b1_range.1,
        b2: 2.0 * st.b2_range.1,
        w1: 5.0,
        w2: 5.0,
        law: spacemanip_control::Law::BoundaryLayer,
        ..Gains::paper()
    };
    let (cl, x0) = paper_robot_loop(
        ThrusterMode::Bidirectional,
        Tsm::new(gains).unwrap(),
        unc,
        paper_force(),
        &q0(),
        &Vec6::zeros(),
    );
    let x = perturbed_start(&x0, gains.eps);
    let mut checker = HypothesisChecker::new(&cl).unwrap();
    let trace = run(&cl, &x, &mut checker);
    let rep = checker.report();
    eprintln!("{gains:?}\n{rep:?}");
    assert!(rep.hypotheses_hold, "{rep:?}");

    let rate = (gains.c_prime - 1.0) * gains.c0;
    let (worst, reach) = decrease_and_reaching(&trace, gains.eps, rate);
    let s0 = trace[0].1;
    eprintln!("worst {worst:e}, reach {reach:?}, s0 {s0}");
    assert!((s0 - 10.0 * gains.eps).abs() < 1e-12, "{s0}");
    // Integration error: rtol 1e-8 on a state of size ~1.
    assert!(
        worst <= 1e-7,
        "‖s‖ fell slower than (c' − 1) c0 by {worst:e}"
    );
    let bound = (s0 - gains.eps) / rate;
    let reach = reach.expect("s never reached the boundary layer");
    assert!(reach <= bound, "reached at {reach} s > bound {bound} s");
}

/// The paper's configuration (ΔJ, ΔB ~ 0.1 N(0, 1) from seed 1, its gains, clip-and-double),
/// where (7), (8) and (14) fail: V still does not increase outside the layer, and the layer
/// is reached within the horizon.
#[test]
fn paper_configuration_v_decreases_and_reaches_the_layer() {
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
    );
    let (cl, x0) = paper_robot_loop(
        ThrusterMode::ClipAndDouble,
        Tsm::new(Gains::paper()).unwrap(),
        unc,
        paper_force(),
        &q0(),
        &Vec6::zeros(),
    );
    let eps = Gains::paper().eps;
    let x = perturbed_start(&x0, eps);
    let mut checker = HypothesisChecker::new(&cl).unwrap();
    let trace = run(&cl, &x, &mut checker);
    let rep = checker.report();
    eprintln!("{rep:?}");
    assert!(!rep.hypotheses_hold, "{rep:?}");
    let (worst, reach) = decrease_and_reaching(&trace, eps, 0.0);
    eprintln!("largest ‖s‖ increase outside the layer {worst:e}, reached at {reach:?} s");
    assert!(
        worst <= 1e-9,
        "‖s‖ increased by {worst:e} outside the layer"
    );
    // Even the theorem's reaching-time bound is met here.
    let g = Gains::paper();
    let bound = (trace[0].1 - eps) / ((g.c_prime - 1.0) * g.c0);
    let reach = reach.expect("s never reached the boundary layer");
    assert!(reach <= bound, "reached at {reach} s > bound {bound} s");
}

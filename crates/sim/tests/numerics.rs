//! The adaptive integrator against exact solutions and its stepping contract.

use nalgebra::{DimName, SMatrix, SVector, U6, U11};
use spacemanip_control::{Gains, PdGains, TransposePd, Tsm, Uncertainty};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{Model, ThrusterMode, Vec6};
use spacemanip_sim::*;

use crate::{PaperLoop, State, paper_robot_loop};

type V2 = SVector<f64, 2>;
type M2 = SMatrix<f64, 2, 2>;

/// Linear test problem with a time-dependent forcing (Prothero–Robinson type, 2-D):
/// `ẏ = A (y − φ(t)) + φ̇(t)`, exact solution `y(t) = φ(t) + e^{At} (y0 − φ(0))`.
/// `A` is upper triangular with eigenvalues `l1`, `l2`, so `e^{At}` is in closed form.
struct Linear {
    l1: f64,
    l2: f64,
    c: f64,
}

impl Linear {
    fn a(&self) -> M2 {
        M2::new(self.l1, self.c, 0.0, self.l2)
    }
    fn phi(t: f64) -> V2 {
        V2::new(t.sin(), (2.0 * t).cos() + t * t)
    }
    fn phi_dot(t: f64) -> V2 {
        V2::new(t.cos(), -2.0 * (2.0 * t).sin() + 2.0 * t)
    }
    fn f(&self, t: f64, y: &V2) -> V2 {
        self.a() * (y - Self::phi(t)) + Self::phi_dot(t)
    }
    /// `∂f/∂t = −A φ̇ + φ̈`.
    fn f_t(&self, t: f64) -> V2 {
        let phi_dd = V2::new(-t.sin(), -4.0 * (2.0 * t).cos() + 2.0);
        -self.a() * Self::phi_dot(t) + phi_dd
    }
    fn exact(&self, t: f64, y0: &V2) -> V2 {
        let (e1, e2) = ((self.l1 * t).exp(), (self.l2 * t).exp());
        // e^{At} of [[l1, c], [0, l2]]: off-diagonal c (e1 − e2)/(l1 − l2).
        let off = self.c * (e1 - e2) / (self.l1 - self.l2);
        let exp_at = M2::new(e1, off, 0.0, e2);
        Self::phi(t) + exp_at * (y0 - Self::phi(0.0))
    }
}

/// Integrates `problem` over [0, 1] in `n` equal steps with `W = w_scale · A` (the
/// W-method's Jacobian approximation) and returns the max-norm error at t = 1.
fn global_error(problem: &Linear, n: usize, w_scale: f64) -> f64 {
    let y0 = V2::new(1.0, -0.5);
    let h = 1.0 / n as f64;
    let mut y = y0;
    let mut stepper = Ros34pw2::new(problem.a() * w_scale, V2::zeros());
    for k in 0..n {
        let t = k as f64 * h;
        stepper.set_jacobian(problem.a() * w_scale, problem.f_t(t) * w_scale.min(1.0));
        let f0 = problem.f(t, &y);
        let step = stepper
            .step(
                |tc, yc: &V2, out: &mut V2| {
                    *out = problem.f(tc, yc);
                    Ok::<_, ()>(())
                },
                t,
                &y,
                &f0,
                h,
            )
            .unwrap()
            .expect("non-singular iteration matrix");
        y = step.x;
    }
    (y - problem.exact(1.0, &y0)).amax()
}

/// `I − γhW` is factorised once per step size and Jacobian: steps of a size met before
/// reuse its factorisation (a cache of the last few), a new Jacobian drops them.
#[test]
fn ros34pw2_factorises_once_per_step_size() {
    let problem = Linear {
        l1: -2.0,
        l2: -50.0,
        c: 1.0,
    };
    let mut stepper = Ros34pw2::new(problem.a(), problem.f_t(0.0));
    let mut y = V2::new(1.0, -0.5);
    let mut step = |stepper: &mut Ros34pw2<nalgebra::U2>, t: f64, h: f64| {
        let f0 = problem.f(t, &y);
        y = stepper
            .step(
                |tc, yc: &V2, out: &mut V2| {
                    *out = problem.f(tc, yc);
                    Ok::<_, ()>(())
                },
                t,
                &y,
                &f0,
                h,
            )
            .unwrap()
            .expect("non-singular iteration matrix")
            .x;
    };
    for k in 0..5 {
        step(&mut stepper, 0.01 * k as f64, 0.01);
    }
    assert_eq!(stepper.factorisations(), 1);
    step(&mut stepper, 0.05, 0.005);
    step(&mut stepper, 0.055, 0.01);
    assert_eq!(stepper.factorisations(), 2);
    stepper.set_jacobian(problem.a(), problem.f_t(0.065));
    step(&mut stepper, 0.065, 0.01);
    assert_eq!(stepper.factorisations(), 3);
}

fn observed_order(problem: &Linear, w_scale: f64) -> f64 {
    let e1 = global_error(problem, 40, w_scale);
    let e2 = global_error(problem, 80, w_scale);
    (e1 / e2).log2()
}

/// ROS34PW2 is of order 3: halving h divides the global error by about 8.
#[test]
fn ros34pw2_converges_with_order_three() {
    let p = Linear {
        l1: -1.0,
        l2: -3.0,
        c: 2.0,
    };
    let order = observed_order(&p, 1.0);
    assert!((2.8..3.3).contains(&order), "observed order {order}");
}

/// A W-method keeps its order with an inexact Jacobian (here `W = 0.6 A`, no `f_t`): what
/// Jacobian reuse and the factorisation cache rely on.
#[test]
fn ros34pw2_keeps_order_three_with_an_inexact_jacobian() {
    let p = Linear {
        l1: -1.0,
        l2: -3.0,
        c: 2.0,
    };
    let order = observed_order(&p, 0.6);
    assert!((2.7..3.4).contains(&order), "observed order {order}");
}

/// L-stability and stiff accuracy: with a mode of `λ = −1e6` and `hλ = −2.5e4`, the step
/// damps the stiff transient and follows the forced solution `φ(t)` instead of amplifying
/// it; the error stays at the level of the non-stiff truncation error.
#[test]
fn ros34pw2_is_accurate_on_a_stiff_forced_problem() {
    let stiff = Linear {
        l1: -1e6,
        l2: -2.0,
        c: 1.0,
    };
    let e40 = global_error(&stiff, 40, 1.0);
    let e80 = global_error(&stiff, 80, 1.0);
    let mild = Linear {
        l1: -1.0,
        l2: -2.0,
        c: 1.0,
    };
    assert!(e80 < e40, "no convergence: {e40:e} → {e80:e}");
    assert!(
        e80 < 10.0 * global_error(&mild, 80, 1.0).max(1e-9),
        "stiff error {e80:e}"
    );
}

/// The filtered error estimate of one step from an exact state is `O(h³)` on a non-stiff
/// problem: halving h divides it by about 8.
#[test]
fn ros34pw2_error_estimate_is_third_order_locally() {
    let p = Linear {
        l1: -1.0,
        l2: -3.0,
        c: 2.0,
    };
    let y0 = V2::new(1.0, -0.5);
    let est = |h: f64| {
        let mut s = Ros34pw2::new(p.a(), p.f_t(0.0));
        let f0 = p.f(0.0, &y0);
        let step = s
            .step(
                |tc, yc: &V2, out: &mut V2| {
                    *out = p.f(tc, yc);
                    Ok::<_, ()>(())
                },
                0.0,
                &y0,
                &f0,
                h,
            )
            .unwrap()
            .unwrap();
        step.error.amax()
    };
    let ratio = (est(0.02) / est(0.01)).log2();
    assert!((2.7..3.3).contains(&ratio), "estimate order {ratio}");
}

fn grid_loop(h_f: f64, cells: usize) -> (PaperLoop, State) {
    let values: Vec<[f64; 3]> = (0..cells)
        .map(|k| {
            let s = (k as f64 * 1.7).sin();
            [0.3 + 0.05 * s, 0.5 - 0.05 * s, 0.0]
        })
        .collect();
    paper_robot_loop(
        ThrusterMode::ClipAndDouble,
        Tsm::new(Gains::paper()).unwrap(),
        Uncertainty::default(),
        ForceSignal::Grid { h: h_f, values },
        &Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]),
        &Vec6::zeros(),
    )
}

/// DOPRI5 at the given tolerances, the other settings the adaptive defaults'.
fn dopri5(rtol: f64, atol: f64) -> Method {
    Method::Dopri5(Dopri5 {
        rtol,
        atol,
        h_max: Method::ROSENBROCK_H_MAX,
        control_dt: None,
    })
}

/// Both adaptive methods land exactly on every force-grid boundary `k h_F` (no step
/// straddles a jump of the zero-order-held force), and every force they report is the value
/// of the cell its step lies in.
#[test]
fn adaptive_steps_land_exactly_on_the_force_grid() {
    let (h_f, cells) = (1e-3, 30);
    let (cl, x0) = grid_loop(h_f, cells);
    for method in [Method::rosenbrock_default(), dopri5(1e-4, 1e-8)] {
        let mut times = Vec::new();
        let mut forces = Vec::new();
        let mut observer = |ev: &Eval<Model>| {
            times.push(ev.t);
            forces.push(ev.force);
            std::ops::ControlFlow::Continue(())
        };
        let options = Options {
            t_end: 0.025,
            ..Options::default()
        };
        let stats = simulate(&cl, &x0, &method, &options, &mut observer).unwrap();
        let name = method.name();
        assert!(stats.steps >= 25, "{name}: {stats:?}");
        for k in 1..=25 {
            let boundary = cl.force().next_breakpoint((k - 1) as f64 * h_f).unwrap();
            assert!(
                times.contains(&boundary),
                "{name}: boundary {k}: {boundary} not an accepted time"
            );
        }
        for w in times.windows(2) {
            assert!(w[1] > w[0]);
            assert!(
                cl.force().on_interval(w[0], w[1]).is_some(),
                "{name}: step [{}, {}] straddles a force jump",
                w[0],
                w[1]
            );
        }
        for (t, f) in times.iter().zip(&forces) {
            assert_eq!(*f, cl.force().at(*t), "{name}");
        }
    }
}

/// The default tolerances stay within 1 % in ‖e‖ of a fine RK4 on a jumping force (short
/// horizon; the 25 s figures are in `examples/paper.rs` and the benchmarks), for both
/// adaptive methods.
#[test]
fn adaptive_default_tolerances_agree_with_fine_rk4_on_a_force_grid() {
    let (cl, x0) = grid_loop(1e-3, 80);
    let run = |method: Method| crate::final_e_norm(&cl, &x0, method, 0.06).0;
    let rk4 = run(Method::Rk4(Rk4 {
        dt: 5e-6,
        control_dt: None,
    }));
    for method in [Method::rosenbrock_default(), dopri5(1e-4, 1e-8)] {
        let e = run(method);
        assert!(
            (rk4 - e).abs() <= 1e-2 * rk4,
            "rk4 {rk4:e} vs {} {e:e}",
            method.name()
        );
    }
}

/// The transposed-Jacobian PD loop of the paper's robot under a constant force.
fn pd_loop() -> (PaperLoop<TransposePd>, State) {
    paper_robot_loop(
        ThrusterMode::ClipAndDouble,
        TransposePd::new(PdGains { kp: 25.0, kd: 10.0 }).unwrap(),
        Uncertainty::default(),
        ForceSignal::constant(&[0.3, 0.5]),
        &Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]),
        &Vec6::zeros(),
    )
}

/// On a loop that is not stiff (the PD baseline) DOPRI5's steps are set by its tolerance:
/// its error against a fine RK4's `‖e‖(2 s)` falls as the tolerance does, with a small
/// fraction of RK4's steps, and its guard warns where stability, not accuracy, sets the step.
#[test]
fn dopri5_converges_with_its_tolerance_on_a_loop_that_is_not_stiff() {
    let (cl, x0) = pd_loop();
    let t_end = 2.0;
    let (rk4, rk4_steps) = crate::final_e_norm(
        &cl,
        &x0,
        Method::Rk4(Rk4 {
            dt: 1e-5,
            control_dt: None,
        }),
        t_end,
    );
    let mut errors = Vec::new();
    let mut steps = Vec::new();
    for (rtol, atol) in [(1e-4, 1e-8), (1e-6, 1e-10), (1e-8, 1e-12)] {
        let method = Method::Dopri5(Dopri5 {
            rtol,
            atol,
            h_max: 0.1,
            control_dt: None,
        });
        let mut monitor = Monitor::new(MonitorConfig::default());
        let options = Options {
            t_end,
            ..Options::default()
        };
        let stats = simulate(&cl, &x0, &method, &options, &mut monitor).unwrap();
        assert!(stats.guard_checks >= 2, "{stats:?}");
        // At 1e-4 the steps reach the stable step of the loop's |λ| ≈ 150 1/s (0.98 of its
        // 23 ms, measured) and the guard says so; the tighter settings stay below it.
        let warned = stats
            .warnings
            .iter()
            .any(|w| w.message.starts_with("dopri5"));
        assert_eq!(warned, rtol == 1e-4, "rtol {rtol}: {:?}", stats.warnings);
        errors.push(((monitor.summary().e_norm_final - rk4) / rk4).abs());
        steps.push(stats.steps);
    }
    assert!(
        steps[2] * 20 < rk4_steps,
        "{steps:?} against RK4's {rk4_steps}"
    );
    assert!(steps[0] < steps[1] && steps[1] < steps[2], "{steps:?}");
    assert!(errors[2] < 1e-8, "{errors:?}");
    assert!(errors[0] > 10.0 * errors[2], "{errors:?} ({steps:?} steps)");
}

/// On the stiff TSM loop DOPRI5 stays stable — its error control holds the step near the
/// stable step — and its guard says that stability, not accuracy, sets the step.
#[test]
fn dopri5_on_a_stiff_loop_is_stable_and_says_it_is_stiff() {
    let (cl, x0) = grid_loop(1e-3, 300);
    let mut monitor = Monitor::new(MonitorConfig::default());
    let options = Options {
        t_end: 0.3,
        ..Options::default()
    };
    let stats = simulate(&cl, &x0, &dopri5(1e-4, 1e-8), &options, &mut monitor).unwrap();
    let stiff: Vec<_> = stats
        .warnings
        .iter()
        .filter(|w| {
            w.message
                .starts_with("dopri5: the step is limited by stability")
        })
        .collect();
    assert_eq!(stiff.len(), 1, "{:?}", stats.warnings);
    assert_eq!(stiff[0].t, 0.25);
    // The guard's stable step of DOPRI5 bounds the mean step from above.
    let mean_step = 0.3 / stats.steps as f64;
    assert!(
        stats.dt_stable.is_finite() && mean_step < stats.dt_stable,
        "{mean_step:e} vs {:e}",
        stats.dt_stable
    );
    let (rk4, _) = crate::final_e_norm(
        &cl,
        &x0,
        Method::Rk4(Rk4 {
            dt: 2e-6,
            control_dt: None,
        }),
        0.3,
    );
    let e = monitor.summary().e_norm_final;
    assert!((e - rk4).abs() < 1e-3 * rk4, "{e:e} vs {rk4:e}");
}

/// The analytic cusp part of `W` ([`Eval::cusp`]) is what lets 1 ms steps follow
/// the TSM's finite-time convergence: with a constant force `e → 0`, and fixed 1 ms steps
/// (tolerances so loose that the error control never acts) reach `‖e‖(4 s)` within 25 % of
/// the fine RK4 value. With a finite-difference `W` alone the same steps stall twenty times
/// above it (and three orders of magnitude at 10 s: docs/numerics.md).
#[test]
fn one_millisecond_steps_follow_the_finite_time_convergence() {
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut <rand_pcg::Pcg64Mcg as rand::SeedableRng>::seed_from_u64(1),
    );
    let (cl, x0) = ClosedLoop::paper(unc, ForceSignal::constant(&[0.3, 0.5]));
    let run = |method: Method, t_end: f64| crate::final_e_norm(&cl, &x0, method, t_end);
    let fixed_1ms = Method::Rosenbrock(Rosenbrock {
        rtol: 0.9,
        atol: 0.9,
        h_max: 1e-3,
        control_dt: None,
        jacobian_reuse: 100,
    });
    let (ros, steps) = run(fixed_1ms, 4.0);
    // One step per 1 ms cell, bar the first cell, where the step grows from 1e-5 s.
    assert!(
        steps <= 4010,
        "the error control must not have refined: {steps} steps"
    );
    let (rk4, _) = run(
        Method::Rk4(Rk4 {
            dt: 5e-6,
            control_dt: None,
        }),
        4.0,
    );
    assert!(rk4 < 1e-9, "the exact e converges: {rk4:e}");
    // Measured: 7.9e-10 against 8.6e-10; with a finite-difference W alone, 1.8e-8.
    assert!((ros - rk4).abs() < 0.25 * rk4, "ros {ros:e} vs rk4 {rk4:e}");
}

/// The explicit methods' guard checks at `t = 0` and then every `interval`, before each
/// step, never at the final state (no step follows it): three checks over three intervals
/// (binary fractions of a second, so that the final state falls exactly on a check's time).
#[test]
fn the_guard_checks_every_interval_but_not_at_the_end() {
    let (cl, x0) = grid_loop(1e-3, 10);
    let interval = 2f64.powi(-13);
    for method in [Method::rk4(2f64.powi(-19)), dopri5(1e-4, 1e-8)] {
        let options = Options {
            t_end: 3.0 * interval,
            guard: StabilityGuard {
                interval,
                ..StabilityGuard::default()
            },
            ..Options::default()
        };
        let mut ignore = |_: &Eval<Model>| std::ops::ControlFlow::Continue(());
        let stats = simulate(&cl, &x0, &method, &options, &mut ignore).unwrap();
        assert_eq!(stats.guard_checks, 3, "{}: {stats:?}", method.name());
        assert_eq!(stats.jacobians, 3, "{}", method.name());
    }
}

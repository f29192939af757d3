//! Closed-loop properties that need the real plant: allocation with the nominal `B`,
//! thruster post-processing, and the integrators against each other.

use nalgebra::{DimName, U6, U11};
use spacemanip_control::{
    AnyController, ComputedTorque, ControlInput, Controller, PdGains, TransposePd, Uncertainty,
    allocate,
};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{Model, Params, Plant, THRUSTER_PAIRS, ThrusterMode, Vec6};
use spacemanip_sim::*;

use crate::{PaperLoop, State};

fn paper_loop(uncertainty: Uncertainty<U6, U11>) -> (PaperLoop, State) {
    ClosedLoop::paper(uncertainty, ForceSignal::constant(&[0.3, 0.5]))
}

const F: [f64; 3] = [0.3, 0.5, 0.0];

/// With ΔB = 0, (9) reproduces the requested generalised force exactly: B v = Ĵᵀ u.
#[test]
fn allocation_reproduces_the_wrench_with_exact_b() {
    let model = Model::new(Params::default()).unwrap();
    for theta in [-2.0, 0.0, 0.7, 3.0] {
        let q = Vec6::new(0.1, -0.2, theta, -0.458, 2.19, -0.161);
        let dy = model.evaluate(&q, &Vec6::zeros());
        let u = Vec6::new(0.3, -1.0, 0.2, 0.05, 0.4, -0.1);
        let want = dy.J.tr_mul(&u);
        let v = allocate(&dy.B.matrix(), &want).unwrap();
        assert!(
            (dy.B.mul(&v) - want).amax() < 1e-12,
            "{}",
            (dy.B.mul(&v) - want).amax()
        );
    }
}

/// The loop's own path (the law's command, the structured allocation, the Jacobian-free
/// `B v`) against the control crate's general one on the same input (the command allocated
/// by a dense factorisation of `B̂B̂ᵀ`, [`spacemanip_control::Command::inputs`]), and the
/// right-hand side against the observation's rate bit for bit, for the TSM law and the
/// baselines.
#[test]
fn the_loop_agrees_with_the_general_law_and_rhs_with_evaluate() {
    use rand::SeedableRng;
    let unc = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(11),
    );
    let (cl, mut x) = paper_loop(unc.clone());
    for (i, dx) in [0.02, -0.03, 0.05, 0.04, -0.02, 0.03].iter().enumerate() {
        x[i] += dx;
        x[i + 6] = 0.1 * dx;
        x[i + 12] = -0.5 * dx;
    }
    let t = 0.7;
    let ev = cl.evaluate(t, &x, &F, None).unwrap();
    let q: Vec6 = x.fixed_rows::<6>(0).into();
    let qd: Vec6 = x.fixed_rows::<6>(6).into();
    let z: Vec6 = x.fixed_rows::<6>(12).into();
    let model = cl.plant();
    let mut ws = model.workspace();
    let reference = cl.trajectory().sample(t);
    Plant::evaluate(model, &q, &qd, &reference, &mut ws);
    let task = model.task(&ws);
    let j_hat = unc.jacobian_estimate(task.jacobian);
    let input = ControlInput {
        e: task.e,
        e_dot: task.e_dot,
        pdd_d: &reference.p_ddot,
        bias: task.bias,
        v_norm_sq: qd.norm_squared(),
        disturbance_gain: model.disturbance_gain(&ws),
        j_hat: &j_hat,
        mass: model.mass_matrix(&ws),
        nle: model.nle(&ws),
        bound_rate: None,
    };
    let general = cl.controller().control(cl.start(), &z, &input).unwrap();
    let v = general
        .inputs(&unc.control_matrix_estimate(&model.actuation_matrix(&ws)))
        .unwrap();
    assert!(
        (ev.v_cmd - v).amax() < 1e-12 * v.amax(),
        "{} vs {v}",
        ev.v_cmd
    );
    assert_eq!(
        (ev.s, ev.u, ev.w_bound),
        (general.s, general.u, general.w_bound)
    );
    let gains = PdGains {
        kp: 400.0,
        kd: 40.0,
    };
    for controller in [
        AnyController::Tsm(*cl.controller()),
        AnyController::TransposePd(TransposePd::new(gains).unwrap()),
        AnyController::ComputedTorque(
            ComputedTorque::new(PdGains {
                kp: 100.0,
                kd: 20.0,
            })
            .unwrap(),
        ),
    ] {
        let (c, _) = cl.clone().with_controller(controller, &x);
        let ev = c.evaluate(t, &x, &F, None).unwrap();
        assert_eq!(
            c.rhs_at(t, &x, &F, None).unwrap(),
            ev.x_dot,
            "{}",
            Controller::<U6>::name(&controller)
        );
    }
}

/// For the nominal B, the pseudo-inverse gives each opposite thruster pair (+f/2, −f/2),
/// so clip-and-double applies the same net wrench with push-only thrusters.
#[test]
fn clip_and_double_keeps_the_net_wrench_for_nominal_b() {
    let model = Model::new(Params::default()).unwrap();
    let q = Vec6::new(0.0, 0.0, 0.4, -0.458, 2.19, -0.161);
    let dy = model.evaluate(&q, &Vec6::zeros());
    let u = Vec6::new(0.8, -0.3, 0.1, 0.2, -0.5, 0.3);
    let v = allocate(&dy.B.matrix(), &dy.J.tr_mul(&u)).unwrap();
    for (i, j) in THRUSTER_PAIRS {
        assert!(
            (v[i] + v[j]).abs() < 1e-12,
            "pair ({i}, {j}): {} {}",
            v[i],
            v[j]
        );
    }
    let applied = model.apply_actuators(&v);
    assert_eq!(model.params().thrusters, ThrusterMode::ClipAndDouble);
    assert!(applied.iter().take(8).all(|&f| f >= 0.0));
    assert!(dy.B.mul(&(applied - v)).amax() < 1e-12);
}

/// With ΔB ≠ 0 the post-processing is only approximate: the mismatch is measured.
#[test]
fn wrench_mismatch_is_measured_with_model_error() {
    use rand::SeedableRng;
    let u = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(5),
    );
    let (cl, mut x) = paper_loop(u);
    // Away from s = 0 (where u = 0): a non-zero TSM integral z.
    x[12] = 1e-3;
    x[14] = -2e-3;
    let ev = cl.evaluate(0.0, &x, &F, None).unwrap();
    let (cl0, _) = paper_loop(Uncertainty::default());
    let ev0 = cl0.evaluate(0.0, &x, &F, None).unwrap();
    assert!(ev0.v_cmd.norm() > 1e-3);
    assert!(ev0.wrench_mismatch < 1e-12, "{}", ev0.wrench_mismatch);
    assert!(ev.wrench_mismatch > 1e-9, "{}", ev.wrench_mismatch);
}

/// Short horizon: the adaptive Rosenbrock and a fine RK4 agree on ‖e‖.
#[test]
fn rosenbrock_agrees_with_fine_rk4() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let run = |method: Method| crate::final_e_norm(&cl, &x0, method, 0.05).0;
    let rk4 = run(Method::Rk4(Rk4 {
        dt: 2.5e-6,
        control_dt: None,
    }));
    let ros = run(Method::Rosenbrock(Rosenbrock {
        rtol: 1e-7,
        atol: 1e-11,
        h_max: 1e-3,
        control_dt: None,
        jacobian_reuse: 4,
    }));
    assert!(
        (rk4 - ros).abs() <= 1e-3 * rk4,
        "rk4 {rk4:e} vs ros {ros:e}"
    );
}

/// Regression (docs/interpretation.md, Numerics): RK4 at dt = 1e-4 is far outside the stability region; the
/// guard refuses it before the first step with an error that names dt and the estimate.
#[test]
fn issue_4_rk4_outside_stability_region_is_refused() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 1.0,
        ..Options::default()
    };
    let mut m = Monitor::new(MonitorConfig::default());
    let err = simulate(
        &cl,
        &x0,
        &Method::Rk4(Rk4 {
            dt: 1e-4,
            control_dt: None,
        }),
        &options,
        &mut m,
    )
    .unwrap_err();
    match &err {
        Error::Unstable {
            dt,
            lambda,
            dt_max,
            t,
            ..
        } => {
            assert_eq!(*dt, 1e-4);
            assert!(*lambda > 1e5 && *dt_max < 2e-5 && *t == 0.0, "{err}");
            assert_eq!(err.time(), Some(0.0));
        }
        other => panic!("expected Unstable, got {other}"),
    }
    assert!(m.summary().observations == 0);
}

/// Zero-order hold at a control rate: the commanded `v` is constant over each control period
/// and changes between periods; the closed loop still tracks. The period must resolve the
/// stiff feedback (|λ| ≈ 3e5 1/s, so |λ| T < 2 needs T ≲ 6 µs): at T = 1e-4 s the sampled
/// loop diverges within 1 ms — a physical limit of a digital implementation of law (20) with
/// these gains, not an integration error.
#[test]
fn zero_order_hold_holds_the_command_over_each_control_period() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 0.005,
        ..Options::default()
    };
    let control_dt = 5e-6;
    let mut seen: Vec<(f64, spacemanip_model::Vec11)> = Vec::new();
    let mut observer = |ev: &Eval<Model>| {
        seen.push((ev.t, ev.v_cmd));
        std::ops::ControlFlow::Continue(())
    };
    let method = Method::Rk4(Rk4 {
        dt: 2.5e-6,
        control_dt: Some(control_dt),
    });
    simulate(&cl, &x0, &method, &options, &mut observer).unwrap();
    let period = |t: f64| (t / control_dt + 1e-9).floor() as i64;
    let mut changes = 0;
    for w in seen.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        if period(t0) == period(t1) && t1 < options.t_end {
            assert_eq!(v0, v1, "v changed inside a control period at t = {t1}");
        } else if v0 != v1 {
            changes += 1;
        }
    }
    assert!(
        changes >= 900,
        "the command is refreshed every period ({changes} changes)"
    );
    // The sampled loop follows the continuous one: after 5 ms its rates q̇ (which the
    // controller drives; ‖e‖ itself barely moves in 5 ms) are the continuous-time law's up
    // to the sampling's effect, while a command held from t = 0 (no refresh) is far off.
    let final_qd = |method: Method| {
        let mut last = None;
        let mut keep = |ev: &Eval<Model>| {
            last = Some(ev.v());
            std::ops::ControlFlow::Continue(())
        };
        simulate(&cl, &x0, &method, &options, &mut keep).unwrap();
        last.unwrap()
    };
    let continuous = final_qd(Method::Rk4(Rk4 {
        dt: 2.5e-6,
        control_dt: None,
    }));
    let sampled = (final_qd(method) - continuous).norm() / continuous.norm();
    let frozen = final_qd(Method::Rk4(Rk4 {
        dt: 2.5e-6,
        control_dt: Some(options.t_end),
    }));
    let frozen = (frozen - continuous).norm() / continuous.norm();
    // Measured: 2.8e-4 and 24.
    assert!(
        sampled < 1e-3 && frozen > 1.0,
        "sampled {sampled:e}, frozen {frozen:e}"
    );
}

/// The stability guard watches explicit steps only: an adaptive run checks nothing and
/// reports no stable step (∞), an RK4 run reports the step its estimate allows.
#[test]
fn only_explicit_runs_report_a_stable_step() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 0.01,
        ..Options::default()
    };
    let mut keep = |_: &Eval<Model>| std::ops::ControlFlow::Continue(());
    let adaptive = simulate(&cl, &x0, &Method::rosenbrock_default(), &options, &mut keep).unwrap();
    assert_eq!(
        (adaptive.guard_checks, adaptive.dt_stable),
        (0, f64::INFINITY)
    );
    let rk4 = Method::Rk4(Rk4 {
        dt: 5e-6,
        control_dt: None,
    });
    let explicit = simulate(&cl, &x0, &rk4, &options, &mut keep).unwrap();
    assert!(explicit.guard_checks >= 1);
    // The loop's fastest mode at q(0) is real (|λ| ≈ 3e5 /s): the stable step is RK4's
    // real-axis stability limit, |R(z)| = 1 at z = −2.785293563405…, over |λ|.
    let z = explicit.dt_stable * explicit.lambda_max;
    assert!((z - 2.785_293_563_405).abs() < 1e-6, "{z}");
}

/// The smallest stable RK4 step the guard finds over a run of 1 µs steps under `options`.
fn guarded_stable_step(cl: &PaperLoop, x0: &State, options: &Options) -> f64 {
    let mut keep = |_: &Eval<Model>| std::ops::ControlFlow::Continue(());
    let mut stats = Stats::default();
    let probe = Method::Rk4(Rk4 {
        dt: 1e-6,
        control_dt: None,
    });
    let _ = simulate_counting(cl, x0, &probe, options, &mut keep, &mut stats);
    stats.dt_stable
}

/// Under `on_unstable = warn` a step outside the stability region is recorded once, however
/// many guard checks find it.
#[test]
fn an_unstable_step_is_warned_about_once() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 1e-3,
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            interval: 2e-4,
        },
        ..Options::default()
    };
    let mut keep = |_: &Eval<Model>| std::ops::ControlFlow::Continue(());
    // Just outside the stable step the guard finds here: the run may or may not survive.
    let rk4 = Method::Rk4(Rk4 {
        dt: 1.02 * guarded_stable_step(&cl, &x0, &options),
        control_dt: None,
    });
    let mut stats = Stats::default();
    let _ = simulate_counting(&cl, &x0, &rk4, &options, &mut keep, &mut stats);
    assert!(stats.guard_checks >= 3, "{}", stats.guard_checks);
    assert_eq!(stats.warnings.len(), 1, "{:?}", stats.warnings);
    assert!(
        stats.warnings[0].message.starts_with("step dt"),
        "{:?}",
        stats.warnings
    );
}

/// A run let go on with a fixed step far outside the stability region (50 times the stable
/// step; at 4 times it the paper loop still reached 0.05 s) fails, and its diagnosis
/// names that step and the guard's stable one as the cause (not the state it blew up to).
#[test]
fn a_fault_after_an_unstable_step_is_blamed_on_the_step() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 0.05,
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            interval: 2e-4,
        },
        ..Options::default()
    };
    let mut keep = |_: &Eval<Model>| std::ops::ControlFlow::Continue(());
    let dt = 50.0 * guarded_stable_step(&cl, &x0, &options);
    let rk4 = Method::Rk4(Rk4 {
        dt,
        control_dt: None,
    });
    let mut stats = Stats::default();
    let result = simulate_counting(&cl, &x0, &rk4, &options, &mut keep, &mut stats);
    assert!(result.is_err(), "{stats:?}");
    let d = stats.diagnosis.as_ref().expect("a diagnosis of the fault");
    let (step, stable) = d.unstable_step.expect("the step is named");
    assert_eq!(step, dt);
    assert!(stable > 0.0 && stable < dt, "{stable} vs {dt}");
}

/// An adaptive run steps exactly onto the stop times inside the run (checkpoints), and not
/// onto those outside it.
#[test]
fn adaptive_runs_step_onto_their_stop_times() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let options = Options {
        t_end: 0.01,
        stop_times: vec![0.0031, 0.0072, 0.02, -1.0],
        ..Options::default()
    };
    let mut times = Vec::new();
    let mut keep = |ev: &Eval<Model>| {
        times.push(ev.t);
        std::ops::ControlFlow::Continue(())
    };
    simulate(&cl, &x0, &Method::rosenbrock_default(), &options, &mut keep).unwrap();
    for stop in [0.0031, 0.0072, 0.01] {
        assert!(times.contains(&stop), "no step ends at {stop}: {times:?}");
    }
    assert!(times.iter().all(|&t| (0.0..=0.01).contains(&t)));
    // A setting error has no time.
    let bad = Method::Rk4(Rk4 {
        dt: -1.0,
        control_dt: None,
    });
    let err = simulate(&cl, &x0, &bad, &options, &mut |_: &Eval<Model>| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap_err();
    assert_eq!(err.time(), None);
}

/// The Jacobian policies (issue 24): the former one factorises at every attempt and
/// refreshes after every rejection; the default holds the cusp rows with the
/// finite-difference Jacobian (rank-one term by Sherman–Morrison–Woodbury), refactorising
/// only for a new step size or Jacobian, and ends within 1e-3 of it over a paper run with
/// its force jumps.
#[test]
fn issue_24_jacobian_policies_factorise_as_documented() {
    let (cl, x0) = ClosedLoop::paper_seeded(1, 2, 0.3);
    let run = |jacobian: JacobianPolicy| {
        let options = Options {
            t_end: 0.3,
            jacobian,
            ..Options::default()
        };
        let mut m = Monitor::new(MonitorConfig::default());
        let stats = simulate(&cl, &x0, &Method::rosenbrock(1e-5, 1e-9), &options, &mut m)
            .expect("the run completes");
        (stats, m.summary().e_norm_final)
    };
    let (former, e_former) = run(JacobianPolicy::EVERY_STEP);
    let (default, e_default) = run(JacobianPolicy::default());
    assert!(former.rejected > 0, "{former:?}");
    assert_eq!(former.factorisations, former.steps + former.rejected);
    assert!(
        10 * default.factorisations < default.steps,
        "{} factorisations in {} steps",
        default.factorisations,
        default.steps
    );
    assert!(
        default.jacobians < former.jacobians,
        "{} Jacobians against {}",
        default.jacobians,
        former.jacobians
    );
    assert!(
        (e_default - e_former).abs() <= 1e-3 * e_former,
        "{e_default:e} vs {e_former:e}"
    );
}

/// The recorder keeps `t = 0` and the first accepted state at or after each multiple of its
/// interval, in its reserved buffer, and its rows end with the last state observed.
#[test]
fn the_recorder_keeps_one_row_per_interval_and_the_last_state() {
    let (cl, x0) = paper_loop(Uncertainty::default());
    let (interval, t_end) = (0.01, 0.045);
    let options = Options {
        t_end,
        ..Options::default()
    };
    let mut recorder = Recorder::<Model>::with_capacity(interval, t_end);
    let reserved = recorder.capacity();
    assert!(reserved >= 6, "{reserved}");
    let mut steps = 0;
    let mut observer = |ev: &Eval<Model>| {
        steps += 1;
        recorder.observe(ev)
    };
    simulate(
        &cl,
        &x0,
        &Method::rosenbrock_default(),
        &options,
        &mut observer,
    )
    .unwrap();
    let rows = recorder.decimated();
    assert!(steps > 2 * rows.len(), "{steps} steps, {} rows", rows.len());
    let times: Vec<f64> = rows.iter().map(|r| r.t).collect();
    assert_eq!(times.len(), 5, "{times:?}");
    assert_eq!(times[0], 0.0);
    let h_max = Method::ROSENBROCK_H_MAX;
    for (k, &t) in times.iter().enumerate() {
        let due = k as f64 * interval;
        assert!(t >= due - 1e-12 && t < due + h_max, "row {k} at {t}");
    }
    assert_eq!(recorder.capacity(), reserved);
    let all = recorder.rows();
    assert_eq!(all.len(), 6);
    assert_eq!(all[5].t, t_end);
    assert_eq!(&all[..5].iter().map(|r| r.t).collect::<Vec<_>>(), &times);
}

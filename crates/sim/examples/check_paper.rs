//! Are Theorem 1's hypotheses satisfied in the paper's scenario?
//!
//! Runs the paper's scenario, seeded exactly as `examples/paper.rs` (model error
//! `ΔJ, ΔB ~ 0.1 N(0, 1)` from seed 1, force (24) from seed 2), with a
//! [`HypothesisChecker`] beside the [`Monitor`], and prints
//!
//! 1. the paper's estimate of `a` under (8): `min λ_min(J M⁻¹ Jᵀ)` with the nominal `J`, `M`
//!    on the configurations solving `f(q) = p_d(t)`, every 0.05 s;
//! 2. (7), (8) for the run's `ΔJ, ΔB` on those configurations, against `a = 0.1`,
//!    `b1 = 0.03`, `b2 = 0.06`;
//! 3. the report of (7), (8), (14), (2) along the closed-loop run;
//! 4. over many draws of `ΔJ, ΔB ~ σ N(0, 1)` (seed 3) and several `σ`, the fraction for which
//!    (7)–(8) hold on the trajectory with the paper's constants, and with the tightest ones
//!    (`λ_min − b1_term − b2_term > 0` at every sample: some `a`, `b1`, `b2` would do).
//!
//! `cargo run --release -p spacemanip-sim --example check_paper -- [ros2 RTOL ATOL | rk4 DT]`
//! (env `T_END` `[s]` shortens the run, `DRAWS` sets the number of draws, default 200).

use nalgebra::{DimName, U6, U11};
use rand::SeedableRng;
use spacemanip_control::{Gains, Uncertainty};
use spacemanip_disturbance::{ForceProcess, ForceSignal, Increment};
use spacemanip_model::Vec6;
use spacemanip_sim::hypotheses::configurations_along;
use spacemanip_sim::*;

type PaperLoop = ClosedLoop<spacemanip_model::Model, spacemanip_control::Tsm, PaperTrajectory>;

fn paper_loop(uncertainty: Uncertainty<U6, U11>, force: ForceSignal) -> (PaperLoop, LoopState<U6>) {
    ClosedLoop::paper(uncertainty, force)
}

/// (7)–(8) at the trajectory's configurations, at rest (they do not depend on `q̇`).
fn static_report(cl: &PaperLoop, configs: &[(f64, Vec6)]) -> HypothesisReport {
    let mut checker = HypothesisChecker::new(cl).unwrap();
    for (t, q) in configs {
        let mut x = LoopState::<U6>::zeros();
        x.fixed_rows_mut::<6>(0).copy_from(q);
        checker.add(&HypothesisSample::evaluate(cl, *t, &x, &[0.0; 3]).unwrap());
    }
    checker.report()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let method = match args.first().map(String::as_str) {
        Some("rk4") => Method::Rk4(Rk4 {
            dt: args.get(1).map_or(5e-6, |s| s.parse().expect("dt")),
            control_dt: None,
        }),
        _ => Method::Rosenbrock(Rosenbrock {
            rtol: args.get(1).map_or(1e-6, |s| s.parse().expect("rtol")),
            atol: args.get(2).map_or(1e-10, |s| s.parse().expect("atol")),
            h_max: 1e-3,
            control_dt: None,
            jacobian_reuse: 8,
        }),
    };
    let t_end: f64 = std::env::var("T_END").map_or(25.0, |s| s.parse().expect("T_END"));
    let draws: usize = std::env::var("DRAWS").map_or(200, |s| s.parse().expect("DRAWS"));
    let uncertainty = Uncertainty::draw(
        0.1,
        U6::name(),
        U11::name(),
        &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
    );
    let force = ForceProcess::brownian(&[0.3, 0.5], Increment::Paper, 1e-3)
        .unwrap()
        .realise(t_end, &mut rand_pcg::Pcg64Mcg::seed_from_u64(2));
    let (cl, x0) = paper_loop(uncertainty, force);
    let q0: Vec6 = x0.fixed_rows::<6>(0).into();
    let g = Gains::paper();

    // 1. The paper's estimate of a.
    let times: Vec<f64> = (0..=500).map(|k| k as f64 * 0.05).collect();
    let est = estimate_a(cl.plant(), cl.trajectory(), &q0, &times).unwrap();
    println!(
        "1. estimate of a (7), nominal J, M on f(q) = p_d(t), {} times in [0, 25] s:",
        est.samples
    );
    println!(
        "   min λ_min(J M⁻¹ Jᵀ) = {:.6e} at t = {:.2} s (max {:.6e}); paper's a = {}: {}",
        est.a,
        est.t,
        est.a_max,
        g.a,
        if est.a >= g.a { "holds" } else { "FAILS" }
    );

    // Why: rows 4–5 of J are (x_c, y_c), so λ_min(J M⁻¹ Jᵀ) ≤ (M⁻¹)_{x_c x_c}, the
    // spacecraft's acceleration per newton on its centre — about 1/(58.7 kg + arm).
    let m_inv = cl
        .plant()
        .evaluate(&Vec6::from_column_slice(&est.q), &Vec6::zeros())
        .M
        .try_inverse()
        .unwrap();
    println!(
        "   there (M⁻¹)_{{x_c x_c}} = {:.6e}, (M⁻¹)_{{y_c y_c}} = {:.6e} [1/kg] \
         bound λ_min from above",
        m_inv[(0, 0)],
        m_inv[(1, 1)]
    );

    // 2. (7)–(8) on the trajectory for the run's ΔJ, ΔB.
    let configs = configurations_along(cl.plant(), cl.trajectory(), &q0, &times).unwrap();
    let st = static_report(&cl, &configs);
    println!("2. ΔJ, ΔB of the run (0.1 N(0,1), seed 1) on the same configurations:");
    println!(
        "   λ_min(Ĵ M⁻¹ Ĵᵀ) ∈ [{:.4e}, {:.4e}] vs a = {}; b1 term ∈ [{:.4e}, {:.4e}] vs b1 = {}; \
         b2 term ∈ [{:.4e}, {:.4e}] vs b2 = {}; min(λ_min − b1 − b2 terms) = {:.4e}",
        st.lambda_min_range.0,
        st.lambda_min_range.1,
        g.a,
        st.b1_range.0,
        st.b1_range.1,
        g.b1,
        st.b2_range.0,
        st.b2_range.1,
        g.b2,
        st.tight_margin_min
    );

    // 3. Along the closed-loop run.
    let options = Options {
        t_end,
        stop_times: vec![1.0, 3.0, 10.0],
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            ..StabilityGuard::default()
        },
        cancel: None,
        jacobian: JacobianPolicy::EVERY_STEP,
    };
    let mut observers = (
        Monitor::new(MonitorConfig::default()),
        HypothesisChecker::new(&cl).unwrap(),
    );
    let start = std::time::Instant::now();
    let result = simulate(&cl, &x0, &method, &options, &mut observers);
    let wall = start.elapsed().as_secs_f64();
    let (monitor, checker) = &observers;
    let s = monitor.summary();
    let r = checker.report();
    println!("3. closed-loop run, {method:?}, t_end = {t_end} s, wall {wall:.1} s:");
    match &result {
        Ok(stats) => println!("   {} steps, {} rejected", stats.steps, stats.rejected),
        Err(e) => println!("   run error: {e}"),
    }
    if let Some(e) = checker.error() {
        println!("   checker error: {e}");
    }
    println!(
        "   ‖e‖ at {:?}; max ‖e‖ after 3 s {:.3e}; thrust [{:.4}, {:.4}] N; reaching {:?}",
        s.e_norm_at,
        s.e_norm_max_after_settle.unwrap_or(f64::NAN),
        s.thrust_min,
        s.thrust_max,
        s.reaching_time
    );
    println!("   {} samples", r.samples);
    println!(
        "   (7)  λ_min(Ĵ M⁻¹ Ĵᵀ) ∈ [{:.4e}, {:.4e}] vs a = {}; first failure {:?}",
        r.lambda_min_range.0, r.lambda_min_range.1, g.a, r.first_failure.eq7
    );
    println!(
        "   (8)  b1 term ∈ [{:.4e}, {:.4e}] vs b1 = {}, first failure {:?}; b2 term ∈ [{:.4e}, \
         {:.4e}] vs b2 = {}, first failure {:?}; min(λ_min − b1 − b2 terms) = {:.4e}",
        r.b1_range.0,
        r.b1_range.1,
        g.b1,
        r.first_failure.eq8_b1,
        r.b2_range.0,
        r.b2_range.1,
        g.b2,
        r.first_failure.eq8_b2,
        r.tight_margin_min
    );
    println!(
        "   (14) max ‖R‖/W = {:.4e}, first failure {:?}",
        r.r_over_w_max, r.first_failure.eq14
    );
    println!(
        "   (2)  max ‖d‖/α = {:.4e}, first failure {:?}",
        r.d_over_alpha_max, r.first_failure.eq2
    );
    println!(
        "   thruster post-processing: max ‖J M⁻¹ B (v_applied − v_cmd)‖ / ‖J M⁻¹ B v_cmd‖ = {:.4e}",
        r.post_processing_ratio_max
    );
    println!("   all hypotheses held: {}", r.hypotheses_hold);

    // 4. Many draws.
    let coarse: Vec<(f64, Vec6)> = configs.iter().step_by(20).copied().collect();
    println!(
        "4. {draws} draws of ΔJ, ΔB ~ σ N(0,1) (seed 3), (7)–(8) at {} configurations:",
        coarse.len()
    );
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    for sigma in [0.1, 1e-2, 1e-3, 1e-4, 1e-5] {
        let (mut paper_ok, mut tight_ok) = (0, 0);
        let mut ratios = Vec::with_capacity(draws);
        for _ in 0..draws {
            let (cl, _) = paper_loop(
                Uncertainty::draw(sigma, U6::name(), U11::name(), &mut rng),
                ForceSignal::constant(&[0.0; 2]),
            );
            let rep = static_report(&cl, &coarse);
            // (14) and (2) concern the state and the force, not the draw: only (7)–(8) here.
            if rep.first_failure.eq7.is_none()
                && rep.first_failure.eq8_b1.is_none()
                && rep.first_failure.eq8_b2.is_none()
            {
                paper_ok += 1;
            }
            if rep.tight_margin_min > 0.0 {
                tight_ok += 1;
            }
            ratios.push((rep.b1_range.1 + rep.b2_range.1) / rep.lambda_min_range.0);
        }
        ratios.sort_by(f64::total_cmp);
        println!(
            "   σ = {sigma:.0e}: paper's a, b1, b2 hold for {paper_ok}/{draws}; some a, b1, b2 \
             would hold for {tight_ok}/{draws}; median max(b1 + b2 terms)/min λ_min = {:.3e}",
            ratios[ratios.len() / 2]
        );
    }
}

//! The paper's scenario through the library API alone (no TOML, no files): seeded force and
//! model error, then ‖e‖ at 1, 3, 10, 25 s and the thrust range.
//!
//! `cargo run --release -p spacemanip-sim --example paper -- [rk4 DT | ros2 RTOL ATOL [H_MAX [JACOBIAN_REUSE]]]`

use spacemanip_sim::*;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let method = match args.first().map(String::as_str) {
        Some("rk4") => Method::Rk4(Rk4 {
            dt: args.get(1).map_or(5e-6, |s| s.parse().expect("dt")),
            control_dt: None,
        }),
        _ => {
            let arg = |i: usize, default: f64| {
                args.get(i).map_or(default, |s| s.parse().expect("number"))
            };
            Method::Rosenbrock(Rosenbrock {
                rtol: arg(1, Method::ROSENBROCK_RTOL),
                atol: arg(2, Method::ROSENBROCK_ATOL),
                h_max: arg(3, Method::ROSENBROCK_H_MAX),
                control_dt: None,
                jacobian_reuse: args.get(4).map_or(Method::ROSENBROCK_JACOBIAN_REUSE, |s| {
                    s.parse().expect("jacobian_reuse")
                }),
            })
        }
    };
    let t_end: f64 = std::env::var("T_END").map_or(25.0, |s| s.parse().expect("T_END"));
    let (cl, x0) = ClosedLoop::paper_seeded(1, 2, t_end);
    let options = Options {
        t_end,
        stop_times: vec![1.0, 3.0, 10.0],
        guard: StabilityGuard {
            on_unstable: OnUnstable::Warn,
            ..StabilityGuard::default()
        },
        cancel: None,
        // The policy the paper's published figures were computed with.
        jacobian: JacobianPolicy::EVERY_STEP,
    };
    let mut monitor = Monitor::new(MonitorConfig::default());
    let start = std::time::Instant::now();
    let result = simulate(&cl, &x0, &method, &options, &mut monitor);
    let wall = start.elapsed().as_secs_f64();
    let s = monitor.summary();
    println!(
        "{method:?}: {:?}",
        result.as_ref().map(|st| (
            st.steps,
            st.rejected,
            st.rhs_evaluations,
            st.jacobians,
            st.factorisations,
            st.lambda_max,
            st.dt_stable
        ))
    );
    if let Err(e) = &result {
        println!("error: {e}");
    }
    for (t, e) in &s.e_norm_at {
        println!("  |e|({t}) = {e:.6e}");
    }
    println!(
        "  max|e| after 3 s = {:.4e}, thrust [{:.4}, {:.4}] N, after 0.1 s max {:.4}, torque max {:.4}, mismatch {:.3e}, reach {:?}, chatter {:?}, wall {wall:.3} s",
        s.e_norm_max_after_settle.unwrap_or(f64::NAN),
        s.thrust_min,
        s.thrust_max,
        s.thrust_max_after,
        s.joint_torque_absmax,
        s.wrench_mismatch_max,
        s.reaching_time,
        s.chatter
    );
}

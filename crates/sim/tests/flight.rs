//! The flight computer (issue 27): a sampled, delayed, held law on measured states, on/off
//! thrusters, propellant.

use std::ops::ControlFlow;

use nalgebra::U6;
use rand::SeedableRng;
use spacemanip_control::{PdGains, TransposePd, Tsm, Uncertainty};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{Model, ThrusterMode as Thrusters, Vec6, Vec11};
use spacemanip_sim::flight::{
    FlightComputer, FlightConfig, G0, Layout, ModulatorKind, PerThruster, Streams, ThrusterMode,
};
use spacemanip_sim::{
    ClosedLoop, Eval, Method, Options, PaperTrajectory, Rk4, Rosenbrock, simulate_counting,
    simulate_scheduled,
};

use crate::paper_robot_loop;

type Loop<C> = ClosedLoop<Model, C, PaperTrajectory>;

fn q0() -> Vec6 {
    Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161])
}

/// The paper's robot under the transposed-Jacobian PD law (a loop that a 10 kHz computer
/// resolves; the TSM law's needs ≲ 6 µs, docs/numerics.md), constant force.
fn pd_loop() -> (Loop<TransposePd>, spacemanip_sim::LoopState<U6>) {
    paper_robot_loop(
        Thrusters::ClipAndDouble,
        TransposePd::new(PdGains {
            kp: 400.0,
            kd: 40.0,
        })
        .unwrap(),
        Uncertainty::default(),
        ForceSignal::constant(&[0.3, 0.5]),
        &q0(),
        &Vec6::zeros(),
    )
}

fn rosenbrock() -> Method {
    Method::Rosenbrock(Rosenbrock {
        rtol: 1e-6,
        atol: 1e-10,
        h_max: 1e-3,
        control_dt: None,
        jacobian_reuse: 10,
    })
}

/// Every observation of a run with computer `config` (log kept), and the computer.
fn flown<C: spacemanip_control::Controller<U6>>(
    cl: &Loop<C>,
    x0: &spacemanip_sim::LoopState<U6>,
    config: &FlightConfig,
    method: &Method,
    t_end: f64,
) -> (Vec<Eval<Model>>, FlightComputer<Model>) {
    let mut computer = FlightComputer::new(
        cl,
        config,
        8,
        Layout::PLANAR,
        Streams {
            sensors: rand_pcg::Pcg64Mcg::seed_from_u64(5),
            valves: rand_pcg::Pcg64Mcg::seed_from_u64(6),
        },
        t_end,
        true,
    );
    let mut seen = Vec::new();
    let mut observer = |ev: &Eval<Model>| {
        seen.push(ev.clone());
        ControlFlow::Continue(())
    };
    let options = Options {
        t_end,
        stop_times: vec![1.0, 3.0],
        ..Options::default()
    };
    let mut stats = spacemanip_sim::Stats::default();
    simulate_scheduled(
        cl,
        x0,
        method,
        &options,
        &mut computer,
        &mut observer,
        &mut stats,
    )
    .unwrap();
    (seen, computer)
}

fn e_at(seen: &[Eval<Model>], t: f64) -> f64 {
    seen.iter()
        .find(|e| e.t == t)
        .expect("a checkpoint")
        .e_norm()
}

/// As the rate grows the sampled loop converges to the continuous one: at 10 kHz, no delay,
/// no noise, `‖e‖` at 1 and 3 s within 1e-3 relative of the continuous law's (measured:
/// 6.8e-5 and 1.6e-6), and the error is first order in the period (1 kHz: 6.8e-4, 1.5e-5).
#[test]
fn sampled_loop_converges_to_the_continuous_one() {
    let (cl, x0) = pd_loop();
    let mut continuous = Vec::new();
    let mut observer = |ev: &Eval<Model>| {
        continuous.push(ev.clone());
        ControlFlow::Continue(())
    };
    let options = Options {
        t_end: 3.0,
        stop_times: vec![1.0, 3.0],
        ..Options::default()
    };
    let mut stats = spacemanip_sim::Stats::default();
    simulate_counting(&cl, &x0, &rosenbrock(), &options, &mut observer, &mut stats).unwrap();
    let rel = |rate: f64| {
        let config = FlightConfig {
            rate,
            ..FlightConfig::default()
        };
        let (seen, _) = flown(&cl, &x0, &config, &rosenbrock(), 3.0);
        [1.0, 3.0].map(|t| (e_at(&seen, t) / e_at(&continuous, t) - 1.0).abs())
    };
    let fine = rel(1e4);
    let coarse = rel(1e3);
    eprintln!("‖e‖ relative to continuous at 1, 3 s: 10 kHz {fine:?}, 1 kHz {coarse:?}");
    assert!(fine.iter().all(|&r| r < 1e-3), "10 kHz: {fine:?}");
    assert!(coarse[0] > 5.0 * fine[0] && coarse[1] > 5.0 * fine[1]);
}

/// The held command is constant between application instants; a delay of one period
/// applies the command of sample k at sample k + 1 exactly — the law evaluated by hand at
/// the sampled state with the computer's forward-Euler integral.
#[test]
fn delay_of_one_period_shifts_the_held_command_by_one_period() {
    let (cl, x0) = pd_loop();
    let rate = 200.0;
    let period = 1.0 / rate;
    let config = FlightConfig {
        rate,
        delay: period,
        ..FlightConfig::default()
    };
    let t_end = 0.1;
    let (seen, computer) = flown(&cl, &x0, &config, &rosenbrock(), t_end);
    let log = computer.log().unwrap();
    // Every sample and application instant is an observed instant, exactly.
    for (k, &t) in log.sample_t.iter().enumerate() {
        assert_eq!(t, k as f64 * period);
        assert!(seen.iter().any(|e| e.t == t), "no step ends at sample {t}");
    }
    for (k, &t) in log.apply_t.iter().enumerate() {
        assert_eq!(t, (k + 1) as f64 * period);
    }
    // By hand: z_{k+1} = z_k + T ż_k at the sampled (true, noise-free) state.
    let mut z = Vec6::zeros();
    let mut expected: Vec<(f64, Vec11)> = Vec::new();
    for (k, &t) in log.sample_t.iter().enumerate() {
        let ev = seen.iter().find(|e| e.t == t).unwrap();
        let mut x = ev.x;
        x.fixed_rows_mut::<6>(12).copy_from(&z);
        let law = cl.evaluate(t, &x, &ev.force, None).unwrap();
        z += law.z_dot() * period;
        // Applied at the next sample's instant, (k + 1) T.
        expected.push(((k + 1) as f64 * period, law.v_cmd));
    }
    let mut checked = 0;
    for ev in &seen {
        // The command in force: that of the last application at or before t; zero before
        // the first.
        let want = expected
            .iter()
            .rev()
            .find(|(ta, _)| *ta <= ev.t)
            .map_or(Vec11::zeros(), |(_, v)| *v);
        let err = (ev.v_cmd - want).norm();
        assert!(
            err <= 1e-12 * want.norm().max(1.0),
            "t = {}: held {:?} vs {:?}",
            ev.t,
            ev.v_cmd,
            want
        );
        checked += 1;
    }
    assert!(checked > 20 && log.apply_t.len() == 20, "{checked}");
}

/// On/off thrusters: every applied thrust is 0 or `max_force` at every step; each PWM
/// period's impulse is the demanded one within one `min_on_time × max_force`, and the
/// propellant is `∫ F / (Isp g0) dt` of the record (left rule over the steps, exact for
/// a piecewise-constant force whose edges are steps).
#[test]
fn on_off_thrusters_are_off_or_full_and_propellant_is_the_integral() {
    let (cl, x0) = paper_robot_loop(
        Thrusters::ClipAndDouble,
        TransposePd::new(PdGains { kp: 25.0, kd: 10.0 }).unwrap(),
        Uncertainty::default(),
        ForceSignal::constant(&[0.3, 0.5]),
        &q0(),
        &Vec6::zeros(),
    );
    let (f_max, m, isp) = (1.0, 5e-4, [60.0, 70.0, 80.0, 90.0, 60.0, 70.0, 80.0, 90.0]);
    let mut config = FlightConfig {
        rate: 100.0,
        delay: 0.002,
        isp: PerThruster::Each(isp.to_vec()),
        ..FlightConfig::default()
    };
    config.thrusters.mode = ThrusterMode::OnOff;
    config.thrusters.max_force = Some(PerThruster::All(f_max));
    config.thrusters.min_on_time = m;
    let t_end = 2.0;
    let (seen, computer) = flown(&cl, &x0, &config, &rosenbrock(), t_end);
    let mut fired = 0;
    for ev in &seen {
        for i in 0..8 {
            let f = ev.v_applied[i];
            assert!(
                f == 0.0 || f == f_max,
                "t = {}: thruster {i} at {f} N",
                ev.t
            );
            fired += usize::from(f > 0.0);
        }
    }
    assert!(
        fired > 100,
        "the thrusters fire ({fired} step-thrusters on)"
    );
    // Impulse per period against the demand.
    let log = computer.log().unwrap();
    let period = 0.01;
    for (k, &ta) in log.apply_t.iter().enumerate() {
        if ta + period > t_end {
            break;
        }
        for i in 0..8 {
            let demand = log.demand[k * 11 + i].clamp(0.0, f_max);
            let delivered: f64 = seen
                .windows(2)
                .filter(|w| w[0].t >= ta - 1e-12 && w[1].t <= ta + period + 1e-12)
                .map(|w| w[0].v_applied[i] * (w[1].t - w[0].t))
                .sum();
            assert!(
                (delivered - demand * period).abs() <= m * f_max * (1.0 + 1e-9),
                "period {k}, thruster {i}: {delivered} N s for {} N s",
                demand * period
            );
        }
    }
    let mut by_record = [0.0; 8];
    for w in seen.windows(2) {
        for (i, p) in by_record.iter_mut().enumerate() {
            *p += w[0].v_applied[i] * (w[1].t - w[0].t) / (isp[i] * G0);
        }
    }
    let propellant = computer.propellant_until(t_end);
    for i in 0..8 {
        assert!(
            (propellant[i] - by_record[i]).abs() <= 1e-12 * by_record[i].max(1e-9),
            "thruster {i}: {} kg vs {} kg",
            propellant[i],
            by_record[i]
        );
    }
}

/// The Schmitt trigger also gives 0 or full thrust, switching only at application
/// instants; with a valve rise time the thrust is continuous and below full.
#[test]
fn schmitt_switches_at_applications_and_rise_time_smooths() {
    let (cl, x0) = pd_loop();
    let mut config = FlightConfig {
        rate: 100.0,
        ..FlightConfig::default()
    };
    config.thrusters.mode = ThrusterMode::OnOff;
    config.thrusters.max_force = Some(PerThruster::All(2.0));
    config.thrusters.modulator = ModulatorKind::Schmitt;
    let (seen, _) = flown(&cl, &x0, &config, &rosenbrock(), 0.2);
    for w in seen.windows(2) {
        for i in 0..8 {
            let (a, b) = (w[0].v_applied[i], w[1].v_applied[i]);
            assert!(b == 0.0 || b == 2.0);
            if a != b {
                let k = (w[1].t * 100.0).round();
                assert!((w[1].t - k / 100.0).abs() < 1e-12, "switch at {}", w[1].t);
            }
        }
    }
    config.thrusters.rise_time = 0.002;
    let (seen, computer) = flown(&cl, &x0, &config, &rosenbrock(), 0.2);
    let partial = seen
        .iter()
        .flat_map(|e| e.v_applied.iter().take(8).copied().collect::<Vec<_>>())
        .filter(|&f| f > 0.0 && f < 2.0)
        .count();
    assert!(partial > 10, "{partial}");
    let mut by_record = 0.0;
    for w in seen.windows(2) {
        // Trapezoids over the steps (the profile is smooth between events, which are steps).
        by_record += 0.5 * (w[0].v_applied[0] + w[1].v_applied[0]) * (w[1].t - w[0].t);
    }
    let exact = computer.impulse_until(0.2)[0];
    assert!(
        (exact - by_record).abs() < 1e-3 * exact.max(1e-6),
        "{exact} vs {by_record}"
    );
}

/// The same computer over the TSM law runs (a smoke test of the stiff loop at a fast rate).
#[test]
fn tsm_law_flies_at_a_fast_rate() {
    let (cl, x0) = paper_robot_loop(
        Thrusters::ClipAndDouble,
        Tsm::new(spacemanip_control::Gains::paper()).unwrap(),
        Uncertainty::default(),
        ForceSignal::constant(&[0.3, 0.5]),
        &q0(),
        &Vec6::zeros(),
    );
    let config = FlightConfig {
        rate: 1e6,
        ..FlightConfig::default()
    };
    let method = Method::Rk4(Rk4 {
        dt: 1e-6,
        control_dt: None,
    });
    let (seen, _) = flown(&cl, &x0, &config, &method, 0.01);
    assert!(seen.last().unwrap().e_norm() < 1e-3);
}

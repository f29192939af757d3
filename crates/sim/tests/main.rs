//! Integration tests of the sim crate.

mod along_run;
mod closed_loop_tests;
mod flight;
mod numerics;
mod stepper_cache;
mod theorem;

use nalgebra::U6;
use spacemanip_control::{Controller, Tsm};
use spacemanip_disturbance::ForceSignal;
use spacemanip_model::{Model, Params, ThrusterMode, Vec6};
use spacemanip_sim::{
    ClosedLoop, LoopState, Method, Monitor, MonitorConfig, Options, PaperTrajectory, simulate,
};

/// The paper's state `(q, q̇, z)`.
type State = LoopState<U6>;

/// A loop of the paper's robot with any controller.
type PaperLoop<C = Tsm> = ClosedLoop<Model, C, PaperTrajectory>;

/// The paper's robot with thrusters `thrusters`, the trajectory (26), `q̇(0) = 0` at `q0`.
fn paper_robot_loop<C: Controller<U6>>(
    thrusters: ThrusterMode,
    controller: C,
    uncertainty: spacemanip_control::Uncertainty<U6, nalgebra::U11>,
    force: ForceSignal,
    q0: &Vec6,
    qd0: &Vec6,
) -> (PaperLoop<C>, State) {
    ClosedLoop::new(
        Model::new(Params {
            thrusters,
            ..Params::default()
        })
        .unwrap(),
        controller,
        uncertainty,
        PaperTrajectory::default(),
        force,
        q0,
        qd0,
    )
}

/// Simulates `cl` from `x0` to `t_end` with `method`: the final `‖e‖` and the steps taken.
fn final_e_norm<C: Controller<U6>>(
    cl: &PaperLoop<C>,
    x0: &State,
    method: Method,
    t_end: f64,
) -> (f64, u64) {
    let mut monitor = Monitor::new(MonitorConfig::default());
    let options = Options {
        t_end,
        ..Options::default()
    };
    let stats = simulate(cl, x0, &method, &options, &mut monitor).unwrap();
    (monitor.summary().e_norm_final, stats.steps)
}

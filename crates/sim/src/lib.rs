//! Closed-loop simulation of free-flying space manipulators under the control of
//! "Robust Trajectory Tracking Control of Space Manipulators in Extended Task Space": any
//! [`Plant`](spacemanip_model::Plant) (the paper's robot, a URDF robot), any
//! [`Controller`](spacemanip_control::Controller) (the TSM law (9), (12), (20) or a
//! baseline), a desired [`Trajectory`] and a disturbance force realisation, as one
//! [`ClosedLoop`] — a [`System`] that the one driver [`simulate`] integrates with a
//! [`Method`] (fixed-step RK4 with a stability guard, adaptive ROS34PW2, adaptive explicit
//! DOPRI5: the registry of [`integrator`]), handing each
//! accepted step to an [`Observer`] — [`Monitor`] for summary statistics, [`Recorder`] for a
//! decimated time series, or your own closure (Monte Carlo, hypothesis checks, animation).
//!
//! ```
//! use spacemanip_control::{Gains, Tsm, Uncertainty};
//! use spacemanip_disturbance::ForceSignal;
//! use spacemanip_model::{Model, Params, Vec6};
//! use spacemanip_sim::*;
//!
//! let q0 = Vec6::from([0.0, 0.0, 0.0, -0.458, 2.19, -0.161]);
//! let (cl, x0) = ClosedLoop::new(
//!     Model::new(Params::default()).unwrap(),
//!     Tsm::new(Gains::paper()).unwrap(),
//!     Uncertainty::default(),
//!     PaperTrajectory::default(),
//!     ForceSignal::constant(&[0.3, 0.5]),
//!     &q0,
//!     &Vec6::zeros(),
//! );
//! let method = Method::Rosenbrock(Rosenbrock { rtol: 1e-6, atol: 1e-10, h_max: 1e-3, control_dt: None, jacobian_reuse: 4 });
//! let options = Options { t_end: 0.05, ..Options::default() };
//! let mut monitor = Monitor::new(MonitorConfig::default());
//! let stats = simulate(&cl, &x0, &method, &options, &mut monitor).unwrap();
//! assert!(stats.steps > 0);
//! assert!(monitor.summary().e_norm_final < 1e-3);
//! ```

mod closed_loop;
mod config;
mod driver;
mod error;
pub mod flight;
pub mod hypotheses;
pub mod integrator;
mod monitor;
pub mod stepper;
mod system;
mod task_config;
mod task_trajectory;
mod trajectory;

pub use closed_loop::{
    Cause, ClosedLoop, CuspJacobian, Diagnosis, DiagnosisNames, Eval, Held, ILL_CONDITIONED_MASS,
    LoopState, LoopStorage, LoopWorkspace, SINGULAR_RATIO, StateDim,
};
pub use config::{
    InitialConfig, IntegratorConfig, InvalidConfig, UncertaintyConfig, UncertaintyScale, rms,
};
pub use driver::{
    OnUnstable, Options, Schedule, StabilityGuard, Stats, Warning, simulate, simulate_counting,
    simulate_scheduled,
};
pub use error::Error;
pub use hypotheses::{
    AEstimate, FirstFailure, HypothesisChecker, HypothesisReport, HypothesisSample, TsmLaw,
    estimate_a,
};
pub use integrator::{Integrator, Method, MethodKind, two_digits};
pub use monitor::{
    Chatter, LimitViolations, Monitor, MonitorConfig, RUNAWAY_CROSSING_TIME, RUNAWAY_FACTOR,
    RUNAWAY_FLOOR, Recorder, Runaway, Summary,
};
pub use stepper::{
    AdaptiveDopri5, CuspUpdate, DenseLu, Dopri5, IterationMatrix, JacobianPolicy, KinematicLu,
    RK4_REAL_STABILITY_LIMIT, RefreshOnReject, Rk4, Ros34pw2, RosStep, Rosenbrock,
};
pub use system::{Cancel, Observed, Observer, System};
pub use task_config::{
    BlockShape, PlanError, Table, TaskConfig, TaskKind, TrajectoryConfig, TrajectoryKind,
    TrajectoryPlan,
};
pub use task_trajectory::{BlockTrajectory, Profile, Spline, TaskTrajectory};
pub use trajectory::{PaperTrajectory, Trajectory};

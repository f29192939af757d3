//! Closed-loop simulation of the free-flying space manipulator of "Robust Trajectory
//! Tracking Control of Space Manipulators in Extended Task Space": the plant (1) from
//! `spacemanip-model`, the end-effector force (23)–(24) from `spacemanip-disturbance`, the
//! TSM law (9), (12), (20) from `spacemanip-control`, the thruster post-processing of
//! Section 4, the desired trajectory (26), and the integrators that tie them together.
//!
//! The state is `x = (q, q̇, z)` ([`State`], 18). [`ClosedLoop`] is immutable and cheap to
//! share; [`simulate`] integrates it and hands each accepted step to an [`Observer`] —
//! [`Monitor`] for summary statistics, [`Recorder`] for a decimated time series, or your own
//! closure (Monte Carlo, hypothesis checks, animation).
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
//!     Controller::Tsm(Tsm::new(Gains::paper()).unwrap()),
//!     Uncertainty::zero(),
//!     PaperTrajectory::default(),
//!     ForceSignal::Constant([0.3, 0.5]),
//!     1.0,
//!     ThrusterMode::ClipAndDouble,
//!     &q0,
//!     &Vec6::zeros(),
//! );
//! let method = Method::Rosenbrock { rtol: 1e-6, atol: 1e-10, h_max: 1e-3, control_dt: None, jacobian_reuse: 4 };
//! let options = Options { t_end: 0.05, ..Options::default() };
//! let mut monitor = Monitor::new(MonitorConfig::default());
//! let stats = simulate(&cl, &x0, &method, &options, &mut monitor).unwrap();
//! assert!(stats.steps > 0);
//! assert!(monitor.summary().e_norm_final < 1e-3);
//! ```

mod closed_loop;
mod error;
pub mod hypotheses;
mod integrate;
mod monitor;
mod trajectory;

pub use closed_loop::{
    ClosedLoop, Controller, CuspJacobian, Eval, Held, STATE_DIM, State, ThrusterMode,
};
pub use error::Error;
pub use hypotheses::{
    AEstimate, FirstFailure, HypothesisChecker, HypothesisReport, HypothesisSample, estimate_a,
};
pub use integrate::{
    DenseLu, IterationMatrix, KinematicLu, Method, Observer, OnUnstable, Options,
    RK4_REAL_STABILITY_LIMIT, Ros34pw2, RosStep, StabilityGuard, Stats, Warning, simulate,
    simulate_counting,
};
pub use monitor::{Chatter, Monitor, MonitorConfig, Recorder, Summary};
pub use trajectory::{PaperTrajectory, Trajectory};

//! Observers: the run summary ([`Monitor`], every accepted step) and the decimated time
//! series ([`Recorder`]).

use std::ops::ControlFlow;

use nalgebra::{DefaultAllocator, DimMul, U3};
use spacemanip_model::Plant;

use crate::Error;
use crate::closed_loop::{Eval, LoopStorage};
use crate::system::Observer;

/// What the [`Monitor`] measures and when.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorConfig {
    /// Times at which `‖e‖` is reported `[s]`. By default 1, 3, 10, 25.
    pub checkpoints: Vec<f64>,
    /// `‖e‖` is maximised over `t ≥ settle_time` `[s]`. By default 3 (the paper's claim).
    pub settle_time: f64,
    /// Thrust is maximised also over `t ≥ thrust_after` `[s]`. By default 0.1.
    pub thrust_after: f64,
    /// Boundary-layer width `ε` of the law (20), for the reaching time and chattering.
    pub eps: f64,
    /// How many of the inputs, from the first, are thrusters (`[N]`, the thrust range);
    /// the others are joint torques (`[N·m]`). By default 8 (the paper's robot).
    pub thrusters: usize,
    /// Joint position limits to watch: `(name, index in q, lower, upper)`. By default none.
    pub joint_limits: Vec<(String, usize, f64, f64)>,
    /// The runaway cut-off: the monitor stops the run ([`Summary::runaway`]) at the first
    /// accepted step with `‖e‖ > B = runaway × max(‖e(0)‖, RUNAWAY_FLOOR)` or
    /// `‖ė‖ > B / RUNAWAY_CROSSING_TIME` — a loop whose error grew a thousandfold, or changes
    /// fast enough to cross that bound in a millisecond, is not coming back, and following
    /// it costs millions of ever smaller steps as the state runs off. (The rate catches a
    /// loop whose velocities run off while its error stays bounded by the arm's reach.)
    /// `∞`: never. By default [`RUNAWAY_FACTOR`].
    pub runaway: f64,
}

/// The default runaway factor ([`MonitorConfig::runaway`]).
pub const RUNAWAY_FACTOR: f64 = 1e3;

/// The floor of the error the runaway bound is relative to `[m, rad]`: a run that starts on
/// its trajectory (`‖e(0)‖ ≈ 0`) is stopped at `factor × 1e-3`, 1 m or rad by default.
pub const RUNAWAY_FLOOR: f64 = 1e-3;

/// The time in which an error changing at the runaway cut-off's rate bound would cross its
/// error bound ([`MonitorConfig::runaway`]) `[s]`.
pub const RUNAWAY_CROSSING_TIME: f64 = 1e-3;

/// Where the runaway cut-off stopped a run ([`MonitorConfig::runaway`]); the payload of
/// [`Error::Runaway`].
#[derive(Debug, Clone, PartialEq)]
pub struct Runaway {
    /// Time of the step that passed the bound `[s]`.
    pub t: f64,
    /// `‖e‖` there `[m, rad]`.
    pub e_norm: f64,
    /// `‖ė‖` there `[m/s, rad/s]`.
    pub e_dot_norm: f64,
    /// `‖e(0)‖` `[m, rad]`.
    pub e_initial: f64,
    /// The factor the bound was formed with.
    pub factor: f64,
    /// The state there: `(q, v, z)`, the configuration in place of chart coordinates.
    pub state: Vec<f64>,
}

impl Runaway {
    /// The error's bound `factor × max(‖e(0)‖, RUNAWAY_FLOOR)` `[m, rad]`.
    pub fn bound(&self) -> f64 {
        runaway_bound(self.factor, self.e_initial)
    }

    /// The rate's bound, the error's per [`RUNAWAY_CROSSING_TIME`] `[m/s, rad/s]`.
    pub fn rate_bound(&self) -> f64 {
        self.bound() / RUNAWAY_CROSSING_TIME
    }
}

/// The runaway cut-off's bound on `‖e‖` for `factor` and `‖e(0)‖ = e_initial` `[m, rad]`.
fn runaway_bound(factor: f64, e_initial: f64) -> f64 {
    factor * e_initial.max(RUNAWAY_FLOOR)
}

impl std::fmt::Display for Runaway {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the loop ran away at t = {} s: ‖e‖ = {:.4e} (bound {:.4e} = {:e} × max(‖e(0)‖ = \
             {:.4e}, {RUNAWAY_FLOOR:e})), ‖ė‖ = {:.4e} (bound {:.4e} /s: the error's bound \
             crossed in {RUNAWAY_CROSSING_TIME:e} s); the run was stopped there; state (q, q̇, \
             z) = {:?}",
            self.t,
            self.e_norm,
            self.bound(),
            self.factor,
            self.e_initial,
            self.e_dot_norm,
            self.rate_bound(),
            self.state
        )
    }
}

/// Joint-limit violations over a run ([`MonitorConfig::joint_limits`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LimitViolations {
    /// Accepted steps at which some joint was outside its limits.
    pub steps: u64,
    /// The first time one was `[s]`.
    pub first_time: Option<f64>,
    /// The largest excess beyond a limit `[rad or m]` (0 if none).
    pub worst_excess: f64,
    /// The joint of the largest excess.
    pub worst_joint: Option<String>,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            checkpoints: vec![1.0, 3.0, 10.0, 25.0],
            settle_time: 3.0,
            thrust_after: 0.1,
            eps: 0.01,
            thrusters: 8,
            joint_limits: Vec::new(),
            runaway: RUNAWAY_FACTOR,
        }
    }
}

/// Chattering diagnostics, computed after the fact from consecutive accepted steps inside the
/// boundary layer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Chatter {
    /// Fraction of (step, component) pairs in which `s_i` changed sign from one step to
    /// the next, over the steps after the reaching time.
    pub sign_flip_fraction: f64,
    /// Median of `‖s‖/ε` over the second half of the run.
    pub s_over_eps_median: f64,
    /// Either indicator is at the level of a numerical limit cycle: more than 20 % sign
    /// flips, or `‖s‖` stuck above a tenth of the boundary layer.
    pub flagged: bool,
}

/// Summary statistics of one run, measured on every accepted step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Summary {
    /// `(t, ‖e(t)‖)` at each checkpoint reached (first accepted time ≥ the checkpoint).
    pub e_norm_at: Vec<(f64, f64)>,
    /// `max ‖e‖` over the accepted steps at `t ≥ settle_time`; `None` if the run has none
    /// (it ended, or failed, before `settle_time`).
    pub e_norm_max_after_settle: Option<f64>,
    /// Smallest applied thruster force `[N]`.
    pub thrust_min: f64,
    /// Largest applied thruster force `[N]`.
    pub thrust_max: f64,
    /// Largest applied thruster force over `t ≥ thrust_after` `[N]`.
    pub thrust_max_after: f64,
    /// Largest joint torque `|v|` `[N·m]`.
    pub joint_torque_absmax: f64,
    /// Largest `‖B (v_applied − v_cmd)‖`.
    pub wrench_mismatch_max: f64,
    /// First time `‖s‖ < ε` `[s]` (`s(0) = 0` by construction, so this is the first time
    /// after `s` has left the layer, or 0 if it never did).
    pub reaching_time: Option<f64>,
    /// Largest increase of `V = ½‖s‖²` between consecutive accepted steps while `‖s‖ ≥ ε`,
    /// relative to `V` (Theorem 1: `V̇ < 0` there).
    pub v_increase_max: f64,
    /// Chattering diagnostics.
    pub chatter: Chatter,
    /// Final time reached `[s]`.
    pub t_final: f64,
    /// `‖e‖` at the final time.
    pub e_norm_final: f64,
    /// `‖e‖` at the first observation (`t = 0`): the error the run started with.
    pub e_norm_initial: f64,
    /// Accepted observations.
    pub observations: u64,
    /// Total impulse of each thruster `∫ |v_i| dt` `[N·s]` (trapezoidal over the accepted
    /// steps): the propellant use, up to the specific impulse.
    pub impulse: Vec<f64>,
    /// Joint-limit violations (all zero without limits).
    pub joint_limits: LimitViolations,
    /// Where the runaway cut-off stopped the run, if it did ([`MonitorConfig::runaway`]).
    pub runaway: Option<Runaway>,
}

impl Summary {
    /// The run's error for a run the runaway cut-off stopped ([`Error::Runaway`]), `None`
    /// otherwise.
    pub fn runaway_error(&self) -> Option<Error> {
        self.runaway.clone().map(Error::Runaway)
    }
}

/// Observer computing a [`Summary`].
#[derive(Debug, Clone)]
pub struct Monitor {
    config: MonitorConfig,
    summary: Summary,
    next_checkpoint: usize,
    /// The previous `s`, its norm and its squared norm.
    last_s: Option<(Vec<f64>, f64, f64)>,
    left_layer: bool,
    flips: u64,
    flip_samples: u64,
    s_over_eps: Vec<(f64, f64)>,
    /// The previous observation's time and applied thrusts.
    last_thrust: Option<(f64, Vec<f64>)>,
    /// The index in `config.joint_limits` of the joint furthest outside its limits (its
    /// name is copied into the summary on request, not at every step).
    worst_joint: Option<usize>,
}

impl Monitor {
    /// A monitor with the given configuration.
    pub fn new(mut config: MonitorConfig) -> Self {
        config.checkpoints.sort_by(f64::total_cmp);
        Self {
            config,
            summary: Summary {
                thrust_min: f64::INFINITY,
                thrust_max: f64::NEG_INFINITY,
                thrust_max_after: f64::NEG_INFINITY,
                ..Summary::default()
            },
            next_checkpoint: 0,
            last_s: None,
            left_layer: false,
            flips: 0,
            flip_samples: 0,
            s_over_eps: Vec::new(),
            last_thrust: None,
            worst_joint: None,
        }
    }

    /// Room for `observations` more accepted observations in the per-step log (the
    /// chattering median's samples), which otherwise grows geometrically during a run.
    pub fn reserve(&mut self, observations: usize) {
        self.s_over_eps.reserve(observations);
    }

    /// A run's result as this monitor saw it: a run that its runaway cut-off stopped (the
    /// driver reports [`Error::Interrupted`] for any observer's stop) is [`Error::Runaway`].
    pub fn result<T>(&self, result: Result<T, Error>) -> Result<T, Error> {
        match self.summary.runaway_error() {
            Some(e) => Err(e),
            None => result,
        }
    }

    /// The last observed time `[s]` (0 before the first observation).
    pub fn t_final(&self) -> f64 {
        self.summary.t_final
    }

    /// The configuration.
    pub fn config(&self) -> &MonitorConfig {
        &self.config
    }

    /// The summary so far (complete once the run has ended).
    pub fn summary(&self) -> Summary {
        let mut s = self.summary.clone();
        if let Some(k) = self.worst_joint {
            s.joint_limits.worst_joint = Some(self.config.joint_limits[k].0.clone());
        }
        s.chatter.sign_flip_fraction = if self.flip_samples == 0 {
            0.0
        } else {
            self.flips as f64 / self.flip_samples as f64
        };
        let half = 0.5 * s.t_final;
        let mut late: Vec<f64> = self
            .s_over_eps
            .iter()
            .filter(|(t, _)| *t >= half)
            .map(|(_, r)| *r)
            .collect();
        // The median by selection, O(n): a fixed-step run keeps millions of samples.
        let mid = late.len() / 2;
        s.chatter.s_over_eps_median = if late.is_empty() {
            0.0
        } else {
            *late.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        s.chatter.flagged = s.chatter.sign_flip_fraction > 0.2 || s.chatter.s_over_eps_median > 0.1;
        s
    }
}

impl<P: Plant> Observer<Eval<P>> for Monitor
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn observe(&mut self, ev: &Eval<P>) -> ControlFlow<()> {
        let c = &self.config;
        let sm = &mut self.summary;
        let t = ev.t;
        let e_norm = ev.e_norm();
        if sm.observations == 0 {
            sm.e_norm_initial = e_norm;
        }
        while self.next_checkpoint < c.checkpoints.len()
            && t >= c.checkpoints[self.next_checkpoint] * (1.0 - 1e-12)
        {
            sm.e_norm_at
                .push((c.checkpoints[self.next_checkpoint], e_norm));
            self.next_checkpoint += 1;
        }
        if t >= c.settle_time * (1.0 - 1e-12) {
            let prev = sm.e_norm_max_after_settle.unwrap_or(0.0);
            sm.e_norm_max_after_settle = Some(prev.max(e_norm));
        }
        // Slices, not nalgebra's strided iterators: this runs at every accepted step.
        let applied = ev.v_applied.as_slice();
        let (thrusts, torques) = applied.split_at(c.thrusters.min(applied.len()));
        for &v in thrusts {
            sm.thrust_min = sm.thrust_min.min(v);
            sm.thrust_max = sm.thrust_max.max(v);
            if t >= c.thrust_after {
                sm.thrust_max_after = sm.thrust_max_after.max(v);
            }
        }
        for &v in torques {
            sm.joint_torque_absmax = sm.joint_torque_absmax.max(v.abs());
        }
        sm.wrench_mismatch_max = sm.wrench_mismatch_max.max(ev.wrench_mismatch);
        // ∫|v_i| dt by the trapezoidal rule, from one accepted step to the next.
        match &mut self.last_thrust {
            Some((t_prev, prev)) => {
                let dt = t - *t_prev;
                for ((acc, p), &v) in sm.impulse.iter_mut().zip(prev.iter_mut()).zip(thrusts) {
                    *acc += 0.5 * (p.abs() + v.abs()) * dt;
                    *p = v;
                }
                *t_prev = t;
            }
            None => {
                sm.impulse = vec![0.0; thrusts.len()];
                self.last_thrust = Some((t, thrusts.to_vec()));
            }
        }
        if !c.joint_limits.is_empty() {
            let q = ev.q.as_slice();
            let mut outside = false;
            for (index, (_, k, lo, hi)) in c.joint_limits.iter().enumerate() {
                let excess = (lo - q[*k]).max(q[*k] - hi);
                if excess > 0.0 {
                    outside = true;
                    let jl = &mut sm.joint_limits;
                    if excess > jl.worst_excess {
                        jl.worst_excess = excess;
                        self.worst_joint = Some(index);
                    }
                }
            }
            if outside {
                let jl = &mut sm.joint_limits;
                jl.steps += 1;
                jl.first_time.get_or_insert(t);
            }
        }

        let s_norm = ev.s_norm();
        if s_norm >= c.eps {
            self.left_layer = true;
        } else if sm.reaching_time.is_none() && (self.left_layer || t == 0.0) {
            sm.reaching_time = Some(t);
        }
        if let Some((prev, prev_norm, prev_sq)) = &self.last_s {
            let (prev_norm, v_prev) = (*prev_norm, 0.5 * prev_sq);
            let v_now = 0.5 * s_norm * s_norm;
            if prev_norm >= c.eps && s_norm >= c.eps {
                sm.v_increase_max = sm.v_increase_max.max((v_now - v_prev) / v_prev);
            }
            if s_norm < c.eps && sm.reaching_time.is_some() {
                for (p, s) in prev.iter().zip(ev.s.as_slice()) {
                    if p * s < 0.0 {
                        self.flips += 1;
                    }
                }
                self.flip_samples += ev.s.len() as u64;
            }
        }
        let s_sq = ev.s.norm_squared();
        match &mut self.last_s {
            Some((prev, norm, sq)) => {
                prev.copy_from_slice(ev.s.as_slice());
                (*norm, *sq) = (s_norm, s_sq);
            }
            None => self.last_s = Some((ev.s.as_slice().to_vec(), s_norm, s_sq)),
        }
        self.s_over_eps.push((t, s_norm / c.eps));
        sm.t_final = t;
        sm.e_norm_final = e_norm;
        sm.observations += 1;
        let bound = runaway_bound(c.runaway, sm.e_norm_initial);
        let e_dot_norm = ev.e_dot.norm();
        // Not `<=`: a NaN error is the integrator's to report (its state check names it).
        if e_norm > bound || e_dot_norm > bound / RUNAWAY_CROSSING_TIME {
            // The loop state is (ξ, v, z), nv each; ξ (chart coordinates on a free-flyer)
            // is reported as the configuration q.
            let x = ev.x.as_slice();
            let nv = x.len() / 3;
            sm.runaway = Some(Runaway {
                t,
                e_norm,
                e_dot_norm,
                e_initial: sm.e_norm_initial,
                factor: c.runaway,
                state: ev.q.iter().chain(&x[nv..]).copied().collect(),
            });
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

/// Observer keeping every [`Eval`] at most every `interval` seconds (and the first and last).
#[derive(Debug, Clone)]
pub struct Recorder<P: Plant>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    interval: f64,
    next: f64,
    rows: Vec<Eval<P>>,
    last: Option<Eval<P>>,
}

impl<P: Plant> Recorder<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// Records at `t = 0, interval, 2 interval, …` (the first accepted time at or after each).
    pub fn new(interval: f64) -> Self {
        Self {
            interval,
            next: 0.0,
            rows: Vec::new(),
            last: None,
        }
    }

    /// [`Recorder::new`] with room for the rows of a run to `t_end` `[s]`
    /// (`⌈t_end / interval⌉ + 1`, at most [`Recorder::MAX_RESERVED`]), so that the row buffer
    /// does not grow during the run.
    pub fn with_capacity(interval: f64, t_end: f64) -> Self {
        let mut r = Self::new(interval);
        let rows = (t_end / interval).ceil() + 1.0;
        if rows.is_finite() && rows >= 0.0 {
            r.rows.reserve((rows as usize).min(Self::MAX_RESERVED));
        }
        r
    }

    /// The most rows [`Recorder::with_capacity`] reserves (beyond, the buffer grows).
    pub const MAX_RESERVED: usize = 1 << 20;

    /// Rows the buffer holds without growing.
    pub fn capacity(&self) -> usize {
        self.rows.capacity()
    }

    /// The recorded rows, including the last observed state.
    pub fn rows(&self) -> Vec<Eval<P>> {
        let mut rows = self.rows.clone();
        if let Some(last) = &self.last
            && rows.last().is_none_or(|r| r.t < last.t)
        {
            rows.push(last.clone());
        }
        rows
    }

    /// The rows recorded at the decimation times only (without the trailing last state).
    pub fn decimated(&self) -> &[Eval<P>] {
        &self.rows
    }
}

impl<P: Plant> Observer<Eval<P>> for Recorder<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn observe(&mut self, ev: &Eval<P>) -> ControlFlow<()> {
        if ev.t >= self.next - 1e-9 * self.interval {
            self.rows.push(ev.clone());
            let k = (ev.t / self.interval + 1e-9).floor() + 1.0;
            self.next = k * self.interval;
        }
        match &mut self.last {
            Some(last) => last.clone_from(ev),
            None => self.last = Some(ev.clone()),
        }
        ControlFlow::Continue(())
    }
}

/// Two observers in sequence; stops if either does.
impl<O, A: Observer<O>, B: Observer<O>> Observer<O> for (A, B) {
    fn observe(&mut self, ev: &O) -> ControlFlow<()> {
        self.0.observe(ev)?;
        self.1.observe(ev)
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use spacemanip_model::{Model, Vec6, Vec11};

    type State = crate::LoopState<nalgebra::U6>;
    type Eval = crate::Eval<Model>;

    /// An observation at `t` with task error of norm `e`, sliding vector `s`, applied
    /// thrusts `thrust` (v1..v8) and joint torques `torque` (v9..v11).
    fn ev(t: f64, e: f64, s: Vec6, thrust: f64, torque: f64) -> Eval {
        let mut v = Vec11::repeat(thrust);
        v[3] = 0.5 * thrust;
        for i in 8..11 {
            v[i] = if i == 9 { -torque } else { 0.1 * torque };
        }
        Eval {
            t,
            q: Vec6::zeros(),
            x: State::zeros(),
            x_dot: State::zeros(),
            e: Vec6::new(0.6 * e, 0.0, -0.8 * e, 0.0, 0.0, 0.0),
            e_dot: Vec6::zeros(),
            s,
            w_bound: 0.0,
            u: Vec6::zeros(),
            v_cmd: v,
            v_applied: v,
            force: [0.0; 3],
            wrench_mismatch: t,
            z_rate: Vec6::zeros(),
        }
    }

    fn s(norm: f64) -> Vec6 {
        Vec6::new(0.0, norm, 0.0, 0.0, 0.0, 0.0)
    }

    fn run(config: MonitorConfig, evals: &[Eval]) -> Summary {
        let mut m = Monitor::new(config);
        for e in evals {
            assert!(m.observe(e).is_continue());
        }
        m.summary()
    }

    #[test]
    fn the_runaway_cut_off_stops_at_the_first_error_past_its_bound() {
        // ‖e(0)‖ = 2e-3 > the floor: the bound is 10 × 2e-3 = 2e-2.
        let config = MonitorConfig {
            runaway: 10.0,
            ..MonitorConfig::default()
        };
        let mut m = Monitor::new(config.clone());
        for (t, e) in [(0.0, 2e-3), (0.1, 1.9e-2), (0.2, 2e-2)] {
            assert!(
                m.observe(&ev(t, e, s(0.0), 0.5, 0.0)).is_continue(),
                "t = {t}"
            );
        }
        assert!(m.result(Ok(())).is_ok());
        assert!(m.observe(&ev(0.3, 2.1e-2, s(0.0), 0.5, 0.0)).is_break());
        let r = m.summary().runaway.expect("stopped");
        assert_eq!(
            (r.t, r.e_norm, r.bound(), r.factor),
            (0.3, 2.1e-2, 2e-2, 10.0)
        );
        // The driver reports an observer's stop as `Interrupted`; the monitor says why.
        let stopped: Result<(), _> = Err(Error::Interrupted { t: 0.3 });
        match m.result(stopped) {
            Err(Error::Runaway(r)) => assert_eq!((r.t, r.e_initial, r.bound()), (0.3, 2e-3, 2e-2)),
            other => panic!("{other:?}"),
        }
        // Starting on the trajectory, the floor 1e-3 sets the bound; NaN is not a runaway
        // (the integrator's state check reports it), and `∞` never stops.
        let mut m = Monitor::new(config);
        assert!(m.observe(&ev(0.0, 0.0, s(0.0), 0.5, 0.0)).is_continue());
        assert!(
            m.observe(&ev(0.1, f64::NAN, s(0.0), 0.5, 0.0))
                .is_continue()
        );
        assert!(m.observe(&ev(0.2, 1e-2, s(0.0), 0.5, 0.0)).is_continue());
        assert!(m.observe(&ev(0.3, 1.01e-2, s(0.0), 0.5, 0.0)).is_break());
        let never = MonitorConfig {
            runaway: f64::INFINITY,
            ..MonitorConfig::default()
        };
        let huge = [
            ev(0.0, 1e-3, s(0.0), 0.5, 0.0),
            ev(0.1, 1e300, s(0.0), 0.5, 0.0),
        ];
        assert_eq!(run(never, &huge).runaway, None);
    }

    #[test]
    fn the_runaway_cut_off_stops_an_error_rate_that_would_cross_the_bound_in_a_millisecond() {
        // ‖e‖ stays below its bound 10 × 2e-3 = 2e-2 (an arm's reach bounds it while its
        // velocities run off); the rate bound is 2e-2 / 1e-3 s = 20 /s.
        let config = MonitorConfig {
            runaway: 10.0,
            ..MonitorConfig::default()
        };
        let moving = |t: f64, rate: f64| {
            let mut e = ev(t, 2e-3, s(0.0), 0.5, 0.0);
            e.e_dot = Vec6::new(0.0, 0.0, 0.0, 0.0, 0.6 * rate, 0.8 * rate);
            e
        };
        let mut m = Monitor::new(config);
        assert!(m.observe(&moving(0.0, 0.0)).is_continue());
        assert!(m.observe(&moving(0.1, 20.0)).is_continue());
        assert!(m.observe(&moving(0.2, 20.5)).is_break());
        let r = m.summary().runaway.expect("stopped");
        assert_eq!((r.t, r.e_norm, r.bound()), (0.2, 2e-3, 2e-2));
        assert!((r.e_dot_norm - 20.5).abs() < 1e-12);
        match m.result(Err::<(), _>(Error::Interrupted { t: 0.2 })) {
            Err(Error::Runaway(r)) => assert!((r.rate_bound() - 20.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn checkpoints_maxima_and_thrusts_are_taken_where_they_belong() {
        let config = MonitorConfig {
            checkpoints: vec![3.0, 1.0, 30.0],
            ..MonitorConfig::default()
        };
        let evals = [
            ev(0.0, 1e-2, s(0.0), 0.5, 0.1),
            ev(0.05, 5e-3, s(0.0), 7.0, 0.2),
            ev(0.5, 1e-3, s(0.0), 0.25, 0.3),
            // Within rounding of 1 s counts as reaching it; the first step at or after wins.
            ev(1.0 - 1e-13, 4e-4, s(0.0), 0.4, 0.1),
            ev(1.2, 3e-4, s(0.0), 0.3, 0.1),
            ev(2.9, 9e-2, s(0.0), 0.3, 2.5),
            ev(3.0 - 1e-13, 8e-6, s(0.0), 0.3, 0.1),
            ev(4.0, 5e-6, s(0.0), 0.9, 0.1),
            ev(5.0, 1e-7, s(0.0), -0.2, 0.1),
        ];
        let sm = run(config, &evals);
        assert_eq!(sm.e_norm_at, vec![(1.0, 4e-4), (3.0, 8e-6)]);
        // The max after 3 s ignores t = 2.9 (9e-2) and includes the step at 3 − 1e-13, the
        // largest after it.
        assert_eq!(sm.e_norm_max_after_settle, Some(8e-6));
        // Thrust: v1..v8 only (v4 is half the rest), every step; after 0.1 s: not t = 0.05.
        assert_eq!((sm.thrust_min, sm.thrust_max), (-0.2, 7.0));
        assert_eq!(sm.thrust_max_after, 0.9);
        assert_eq!(sm.joint_torque_absmax, 2.5);
        assert_eq!(sm.wrench_mismatch_max, 5.0);
        assert_eq!(
            (sm.t_final, sm.e_norm_final, sm.observations),
            (5.0, 1e-7, 9)
        );
        // The error the run started with is the first observation's, not a later one's.
        assert_eq!(sm.e_norm_initial, 1e-2);
        // A run that ends before the settle time has no maximum there.
        let short = run(MonitorConfig::default(), &evals[..4]);
        assert_eq!(short.e_norm_max_after_settle, None);
        assert_eq!(short.e_norm_at, vec![(1.0, 4e-4)]);
    }

    /// Observations are equal field by field.
    #[test]
    fn observations_differ_in_any_field() {
        let a = ev(0.5, 1e-3, s(0.02), 1.0, 0.1);
        assert_eq!(a, a.clone());
        let differs = |f: &dyn Fn(&mut Eval)| {
            let mut b = a.clone();
            f(&mut b);
            assert_ne!(a, b);
        };
        differs(&|b| b.t = 0.6);
        differs(&|b| b.q[1] = 0.1);
        differs(&|b| b.s[0] = 0.1);
        differs(&|b| b.w_bound = 1.0);
        differs(&|b| b.v_applied[0] = 0.0);
        differs(&|b| b.force[2] = 1.0);
        differs(&|b| b.wrench_mismatch = 0.0);
    }

    #[test]
    fn joint_limit_violations_and_impulse_by_hand() {
        let config = MonitorConfig {
            joint_limits: vec![
                ("elbow".into(), 4, -0.5, 0.5),
                ("wrist".into(), 5, 0.0, 1.0),
            ],
            ..MonitorConfig::default()
        };
        // (t, q4, q5, thrust): outside at 0.1 s (elbow by 0.2), at 0.2 s (both; the wrist by
        // 0.3, the worst), inside at 0.3 s, outside at 0.4 s (wrist by 0.05).
        let trace = [
            (0.0, 0.2, 0.5, 1.0),
            (0.1, 0.7, 0.5, -3.0),
            (0.2, 0.6, -0.3, 2.0),
            (0.3, 0.0, 1.0, 0.0),
            (0.4, 0.0, 1.05, 0.0),
        ];
        let evals: Vec<Eval> = trace
            .iter()
            .map(|&(t, q4, q5, thrust)| {
                let mut e = ev(t, 0.0, s(0.0), thrust, 0.0);
                (e.q[4], e.q[5]) = (q4, q5);
                e
            })
            .collect();
        let sm = run(config, &evals);
        assert_eq!(
            sm.joint_limits,
            LimitViolations {
                steps: 3,
                first_time: Some(0.1),
                worst_excess: 0.3,
                worst_joint: Some("wrist".into()),
            }
        );
        // ∫|v| dt, trapezoidal: ½(1 + 3)·0.1 + ½(3 + 2)·0.1 + ½(2 + 0)·0.1 = 0.55 for the
        // thrusters at full thrust, half that for v4.
        assert_eq!(sm.impulse.len(), 8);
        for (i, &impulse) in sm.impulse.iter().enumerate() {
            let want = if i == 3 { 0.275 } else { 0.55 };
            assert!((impulse - want).abs() < 1e-12, "thruster {i}: {impulse}");
        }
        // Two joints beyond their limits by the same amount: the first listed is named.
        let mut tie = ev(0.0, 0.0, s(0.0), 0.0, 0.0);
        (tie.q[4], tie.q[5]) = (0.75, 1.25);
        let config = MonitorConfig {
            joint_limits: vec![
                ("elbow".into(), 4, -0.5, 0.5),
                ("wrist".into(), 5, 0.0, 1.0),
            ],
            ..MonitorConfig::default()
        };
        let sm = run(config, &[tie]);
        assert_eq!(sm.joint_limits.worst_joint.as_deref(), Some("elbow"));
        assert_eq!(sm.joint_limits.worst_excess, 0.25);
        // No limits configured: nothing is counted.
        let free = run(MonitorConfig::default(), &evals);
        assert_eq!(free.joint_limits, LimitViolations::default());
    }

    #[test]
    fn reaching_time_and_v_increase_outside_the_layer() {
        let eps = 0.01;
        // s(0) = 0 lies in the layer: reached at t = 0.
        let sm = run(MonitorConfig::default(), &[ev(0.0, 0.0, s(0.0), 0.0, 0.0)]);
        assert_eq!(sm.reaching_time, Some(0.0));
        // Started outside: ‖s‖ 0.1 → 0.02 → 0.03 (V up by 125 % relative) → 0.012 → inside
        // at 0.4 s; then up and down inside the layer, which is not an increase outside it.
        let trace = [
            (0.0, 0.1),
            (0.1, 0.02),
            (0.2, 0.03),
            (0.3, 0.012),
            (0.4, 0.5 * eps),
            (0.5, 0.9 * eps),
            (0.6, 0.1 * eps),
        ];
        let evals: Vec<Eval> = trace
            .iter()
            .map(|&(t, n)| ev(t, 0.0, s(n), 0.0, 0.0))
            .collect();
        let sm = run(MonitorConfig::default(), &evals);
        assert_eq!(sm.reaching_time, Some(0.4));
        assert!(
            (sm.v_increase_max - 1.25).abs() < 1e-12,
            "{}",
            sm.v_increase_max
        );
        // Leaving the layer (‖s‖ 0.5 ε → 2 ε) is not an increase outside it; after it, ‖s‖
        // falls.
        let leaving: Vec<Eval> = [(0.0, 0.5 * eps), (0.1, 2.0 * eps), (0.2, 1.5 * eps)]
            .iter()
            .map(|&(t, n)| ev(t, 0.0, s(n), 0.0, 0.0))
            .collect();
        assert_eq!(run(MonitorConfig::default(), &leaving).v_increase_max, 0.0);
        // Monotone decrease outside: no increase.
        let sm = run(MonitorConfig::default(), &evals[..2]);
        assert_eq!(sm.v_increase_max, 0.0);
        assert_eq!(sm.reaching_time, None);
    }

    #[test]
    fn chattering_is_flagged_by_sign_flips_or_a_stuck_sliding_vector() {
        let eps = 0.01;
        let steps = |f: &dyn Fn(usize) -> Vec6| -> Vec<Eval> {
            (0..200)
                .map(|k| ev(k as f64 * 1e-3, 0.0, f(k), 0.0, 0.0))
                .collect()
        };
        // Settled, one sign, well inside the layer: not flagged.
        let calm = run(MonitorConfig::default(), &steps(&|_| s(1e-4 * eps)));
        assert_eq!(calm.chatter.sign_flip_fraction, 0.0);
        assert!(!calm.chatter.flagged);
        assert!((calm.chatter.s_over_eps_median - 1e-4).abs() < 1e-15);
        // Every step flips the sign of one of six components: 1/6 of the pairs, under 20 %.
        let one = run(
            MonitorConfig::default(),
            &steps(&|k| s(1e-4 * eps * if k % 2 == 0 { 1.0 } else { -1.0 })),
        );
        assert!((one.chatter.sign_flip_fraction - 1.0 / 6.0).abs() < 1e-12);
        assert!(!one.chatter.flagged);
        // Two components flipping every step: a third of the pairs.
        let two = run(
            MonitorConfig::default(),
            &steps(&|k| {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                Vec6::new(1e-6 * sign, -1e-6 * sign, 0.0, 0.0, 0.0, 1e-6)
            }),
        );
        assert!(two.chatter.sign_flip_fraction > 0.2 && two.chatter.flagged);
        // Reached at t = 0, then flipping outside the layer: not chattering in it.
        let outside = run(
            MonitorConfig::default(),
            &steps(&|k| match k {
                0 => s(0.0),
                _ => s(2.0 * eps * if k % 2 == 0 { 1.0 } else { -1.0 }),
            }),
        );
        assert_eq!(outside.reaching_time, Some(0.0));
        assert_eq!(outside.chatter.sign_flip_fraction, 0.0);
        // No flips, but ‖s‖ stuck at half the layer in the second half of the run.
        let stuck = run(
            MonitorConfig::default(),
            &steps(&|k| s(if k < 100 { 1e-4 } else { 0.5 } * eps)),
        );
        assert_eq!(stuck.chatter.sign_flip_fraction, 0.0);
        assert!((stuck.chatter.s_over_eps_median - 0.5).abs() < 1e-12);
        assert!(stuck.chatter.flagged);
    }
}

//! Fly it as flown: a sampled flight computer ([`FlightComputer`]) between the plant and
//! the law. At each tick `t_k = k T` (`T = 1/rate`) it measures the state ([`sensors`]),
//! evaluates the law on the measurement with its own integral `z` (forward Euler at its
//! rate, `z_{k+1} = z_k + T ż_k`), and applies the command `delay` seconds later, held
//! until the next application; on/off thrusters turn each held force into valve states
//! ([`modulators`]), whose edges are events of the integrator; propellant is
//! `∫ F / (Isp g0) dt` over the valves' exact force profile.
//!
//! The driver ([`crate::simulate_scheduled`]) lands every step on the computer's instants —
//! samples, applications, valve edges — so no step straddles a change of the applied
//! force. With fixed-step RK4 they must lie on its grid: the step must divide the period,
//! the delay and (for PWM) the minimum on-time ([`FlightConfig::check_grid`]).
//!
//! The plant's state keeps its own `z` block, integrated continuously from the true state:
//! it is the observers' (summary, hypothesis checks) true-state sliding variable, never the
//! law's.

mod config;
pub mod modulators;
pub mod sensors;

pub use config::{
    FlightConfig, G0, ModulatorKind, PerThruster, SensorConfig, ThrusterConfig, ThrusterMode,
};
pub use modulators::Valves;
pub use sensors::{Layout, Sensors};

use nalgebra::{DefaultAllocator, Dim, DimMul, OVector, U1, U3};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use spacemanip_control::Controller;
use spacemanip_disturbance::Force;
use spacemanip_model::{Plant, TaskReference};

use crate::closed_loop::{ClosedLoop, Eval, Held, LoopState, LoopStorage, LoopWorkspace};
use crate::driver::Schedule;
use crate::system::System;
use crate::{Error, InvalidConfig, Stats, Trajectory};

impl FlightConfig {
    /// With fixed-step RK4 of step `dt` `[s]`: every instant of the computer must lie on the
    /// step's grid — `dt` divides the period, the delay and, for PWM, the minimum on-time
    /// (on-times are its multiples; `min_on_time = 0` is refused then).
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the key (relative to `[flight]`).
    pub fn check_grid(&self, dt: f64) -> Result<(), InvalidConfig> {
        let on_grid = |x: f64| {
            let n = (x / dt).round();
            (x - n * dt).abs() <= 1e-9 * dt.max(x)
        };
        let why =
            |what: &str| format!("a multiple of the RK4 step integrator.dt = {dt:?} [s] ({what})");
        let period = self.period();
        if !on_grid(period) {
            return Err(InvalidConfig::new(
                "rate",
                format!("{:?}", self.rate),
                why("the period 1/rate must be one: RK4 lands on every sample"),
            ));
        }
        if !on_grid(self.delay) {
            return Err(InvalidConfig::new(
                "delay",
                format!("{:?}", self.delay),
                why("RK4 lands on every application"),
            ));
        }
        let th = &self.thrusters;
        if th.on_time_sigma > 0.0 {
            return Err(InvalidConfig::new(
                "thrusters.on_time_sigma",
                format!("{:?}", th.on_time_sigma),
                "0 under RK4: a drawn closing edge lies off the step's grid (the adaptive \
                 integrator lands on it)",
            ));
        }
        if th.mode == ThrusterMode::OnOff && th.modulator == ModulatorKind::Pwm {
            let m = th.min_on_time;
            if m == 0.0 || !on_grid(m) {
                return Err(InvalidConfig::new(
                    "thrusters.min_on_time",
                    format!("{m:?}"),
                    why("PWM valves close after whole minimum on-times, on RK4's grid; > 0"),
                ));
            }
        }
        Ok(())
    }
}

/// A flight computer's random streams, each seeded on its own (a run's draws of one do not
/// move when the other is switched on).
#[derive(Debug, Clone)]
pub struct Streams {
    /// Sensor noise ([`SensorConfig`]).
    pub sensors: Pcg64Mcg,
    /// Valve timing ([`ThrusterConfig::on_time_sigma`]).
    pub valves: Pcg64Mcg,
}

/// What the runner records of a flight computer: at every sample the measured chart
/// coordinates and velocity, at every application the demand (the post-processed command)
/// and each thruster's modulated force.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlightLog {
    /// Sample times `[s]`.
    pub sample_t: Vec<f64>,
    /// Measured `(ξ, v)`, `2 nv` per sample.
    pub measured: Vec<f64>,
    /// Application times `[s]`.
    pub apply_t: Vec<f64>,
    /// The demand (nu per application) `[N, N·m]`.
    pub demand: Vec<f64>,
    /// Each thruster's on-time from the application `[s]` (∞: on until the next).
    pub on_time: Vec<f64>,
}

/// The flight computer of one run ([`Schedule`] of a [`ClosedLoop`]): its settings, the
/// sensor stream and everything it keeps between events, allocated once.
pub struct FlightComputer<P: Plant>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    config: FlightConfig,
    period: f64,
    /// Instants within this of each other are one `[s]`.
    tol: f64,
    thrusters: usize,
    layout: Layout,
    rng: Pcg64Mcg,
    /// The valve timing stream ([`ThrusterConfig::on_time_sigma`]).
    valve_rng: Pcg64Mcg,
    sensors: Sensors,
    max_force: Vec<f64>,
    isp: Vec<f64>,
    next_sample: u64,
    pending: Option<f64>,
    pending_u: OVector<f64, P::Nv>,
    pending_v: OVector<f64, P::Nu>,
    pending_demand: OVector<f64, P::Nu>,
    /// The law's output of the last application (zero before the first).
    applied_u: OVector<f64, P::Nv>,
    applied_v: OVector<f64, P::Nu>,
    /// The law's integral as the computer forms it.
    z: OVector<f64, P::Nv>,
    x_meas: LoopState<P::Nv>,
    scratch: Eval<P>,
    off_time: Vec<f64>,
    remainder: Vec<f64>,
    schmitt_on: Vec<bool>,
    on_since: Vec<f64>,
    /// `∫ F_i dt` of each thruster up to its last event `[N·s]`.
    impulse: Vec<f64>,
    /// The valves' profile at the last event (a copy of the held one).
    valves: Valves<P::Nu>,
    log: Option<FlightLog>,
}

impl<P: Plant> FlightComputer<P>
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    /// A computer for `sys` with a validated `config`, `thrusters` leading inputs that are
    /// thrusters, the tangent coordinates' `layout`, the run's sensor and valve streams, and a
    /// log with room for a run to `t_end` `[s]` if `log`.
    pub fn new<C: Controller<P::Nv>, T: Trajectory<P::Nv>>(
        sys: &ClosedLoop<P, C, T>,
        config: &FlightConfig,
        thrusters: usize,
        layout: Layout,
        streams: Streams,
        t_end: f64,
        log: bool,
    ) -> Self {
        let plant = sys.plant();
        let (nv, nu) = (plant.nv(), plant.nu());
        let period = config.period();
        let per = |p: &PerThruster| (0..thrusters).map(|i| p.of(i)).collect::<Vec<_>>();
        let max_force = config
            .thrusters
            .max_force
            .as_ref()
            .map_or_else(|| vec![f64::INFINITY; thrusters], per);
        let log = log.then(|| {
            let samples = (t_end / period).ceil() as usize + 2;
            let n = nv.value();
            FlightLog {
                sample_t: Vec::with_capacity(samples),
                measured: Vec::with_capacity(samples * 2 * n),
                apply_t: Vec::with_capacity(samples),
                demand: Vec::with_capacity(samples * nu.value()),
                on_time: Vec::with_capacity(samples * thrusters),
            }
        });
        Self {
            period,
            tol: 1e-9 * period,
            thrusters,
            layout,
            rng: streams.sensors,
            valve_rng: streams.valves,
            sensors: Sensors::new(config.sensors.clone(), layout),
            max_force,
            isp: per(&config.isp),
            next_sample: 0,
            pending: None,
            pending_u: OVector::zeros_generic(nv, U1),
            pending_v: OVector::zeros_generic(nu, U1),
            pending_demand: OVector::zeros_generic(nu, U1),
            applied_u: OVector::zeros_generic(nv, U1),
            applied_v: OVector::zeros_generic(nu, U1),
            z: OVector::zeros_generic(nv, U1),
            x_meas: LoopState::<P::Nv>::zeros_generic(nv.mul(U3), U1),
            scratch: sys.observation(),
            off_time: vec![f64::INFINITY; thrusters],
            remainder: vec![0.0; thrusters],
            schmitt_on: vec![false; thrusters],
            on_since: vec![0.0; thrusters],
            impulse: vec![0.0; thrusters],
            valves: Valves::zeros_generic(nu, thrusters, config.thrusters.rise_time),
            log,
            config: config.clone(),
        }
    }

    /// The log, if kept.
    pub fn log(&self) -> Option<&FlightLog> {
        self.log.as_ref()
    }

    /// Each thruster's impulse `∫ F_i dt` `[N·s]` from 0 to `t` (at or after its last
    /// event: the run's final time), exact for the valves' profile.
    pub fn impulse_until(&self, t: f64) -> Vec<f64> {
        (0..self.thrusters)
            .map(|i| {
                let since = self.valves.since[i];
                self.impulse[i] + self.valves.integral(i, since, t.max(since))
            })
            .collect()
    }

    /// Each thruster's propellant `∫ F_i / (Isp_i g0) dt` `[kg]` from 0 to `t`.
    pub fn propellant_until(&self, t: f64) -> Vec<f64> {
        self.impulse_until(t)
            .iter()
            .zip(&self.isp)
            .map(|(j, isp)| j / (isp * G0))
            .collect()
    }

    /// Sets input `i`'s target at `t`, the impulse of its ending segment accounted.
    fn set(&mut self, i: usize, t: f64, target: f64) {
        if i < self.thrusters {
            let since = self.valves.since[i];
            self.impulse[i] += self.valves.integral(i, since, t);
        }
        self.valves.set(i, t, target);
    }

    /// Applies the pending command at `t`: the law's output held, each thruster's target
    /// from the modulator.
    fn apply(&mut self, t: f64) {
        self.pending = None;
        self.applied_u.copy_from(&self.pending_u);
        self.applied_v.copy_from(&self.pending_v);
        let nu = self.pending_demand.len();
        let th = &self.config.thrusters;
        let (mode, modulator) = (th.mode, th.modulator);
        let (min_on_time, carry) = (th.min_on_time, th.carry_remainder);
        let (on_level, off_level) = (th.on_level, th.off_level);
        let on_time_sigma = th.on_time_sigma;
        for i in 0..nu {
            let demand = self.pending_demand[i];
            if i >= self.thrusters || mode == ThrusterMode::Continuous {
                self.set(i, t, demand);
                if i < self.thrusters {
                    self.off_time[i] = f64::INFINITY;
                }
                continue;
            }
            let f_max = self.max_force[i];
            let on_time = match modulator {
                ModulatorKind::Pwm => {
                    let on = modulators::pwm_on_time(
                        demand,
                        f_max,
                        self.period,
                        min_on_time,
                        carry,
                        &mut self.remainder[i],
                    );
                    // The valve's timing error moves the closing edge (not the carried
                    // remainder: the computer does not know it).
                    let on = if on > 0.0 && on_time_sigma > 0.0 {
                        let n: f64 = StandardNormal.sample(&mut self.valve_rng);
                        modulators::valve_on_time(on, on_time_sigma, self.period, n)
                    } else {
                        on
                    };
                    if on < self.tol {
                        // Too short to be an instant of its own: carried if carrying.
                        if carry {
                            self.remainder[i] += on;
                        }
                        0.0
                    } else {
                        on
                    }
                }
                ModulatorKind::Schmitt => {
                    let on = modulators::schmitt(
                        demand,
                        f_max,
                        on_level,
                        off_level,
                        min_on_time,
                        t,
                        &mut self.schmitt_on[i],
                        &mut self.on_since[i],
                    );
                    if on { f64::INFINITY } else { 0.0 }
                }
            };
            self.set(i, t, if on_time > 0.0 { f_max } else { 0.0 });
            self.off_time[i] = if on_time.is_finite() && on_time > 0.0 {
                t + on_time
            } else {
                f64::INFINITY
            };
            if let Some(log) = self.log.as_mut() {
                log.on_time.push(on_time);
            }
        }
        if let Some(log) = self.log.as_mut() {
            if mode == ThrusterMode::Continuous {
                log.on_time
                    .extend(std::iter::repeat_n(f64::INFINITY, self.thrusters));
            }
            log.apply_t.push(t);
            log.demand.extend(self.pending_demand.iter());
        }
    }
}

impl<P, C, T> Schedule<ClosedLoop<P, C, T>> for FlightComputer<P>
where
    P: Plant,
    P::Nv: DimMul<U3>,
    C: Controller<P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    fn next_event(&self, t: f64) -> Option<f64> {
        let after = t + self.tol;
        let mut next = self.next_sample as f64 * self.period;
        if let Some(a) = self.pending {
            next = next.min(a);
        }
        for &off in &self.off_time {
            if off > after {
                next = next.min(off);
            }
        }
        (next > after).then_some(next)
    }

    fn update(
        &mut self,
        sys: &ClosedLoop<P, C, T>,
        ws: &mut LoopWorkspace<P>,
        t: f64,
        reference: &TaskReference<P::Nv>,
        x: &LoopState<P::Nv>,
        input: &Force,
        held: &mut Option<Held<P::Nv, P::Nu>>,
        _stats: &mut Stats,
    ) -> Result<(), Error> {
        let due = t + self.tol;
        // Valves closing at the end of their on-time.
        for i in 0..self.thrusters {
            if self.off_time[i] <= due {
                self.off_time[i] = f64::INFINITY;
                self.set(i, t, 0.0);
            }
        }
        if self.pending.is_some_and(|a| a <= due) {
            self.apply(t);
        }
        if (self.next_sample as f64 * self.period) <= due {
            self.next_sample += 1;
            let plant = sys.plant();
            let n = plant.nv().value();
            self.x_meas.copy_from(x);
            let (xi, rest) = self.x_meas.as_mut_slice().split_at_mut(n);
            let v = &mut rest[..n];
            let nb = self.layout.base();
            let euclidean = plant.is_euclidean();
            let jq = self.layout.joints_in_q;
            let base = &ws.base;
            let xs = x.as_slice();
            self.sensors.measure(
                xi,
                v,
                |j| {
                    if euclidean {
                        xs[nb + j]
                    } else {
                        base[jq + j] + xs[nb + j]
                    }
                },
                self.period,
                &mut self.rng,
            );
            self.x_meas.rows_mut(2 * n, n).copy_from(&self.z.rows(0, n));
            if let Some(log) = self.log.as_mut() {
                log.sample_t
                    .push((self.next_sample - 1) as f64 * self.period);
                log.measured.extend(self.x_meas.iter().take(2 * n));
            }
            sys.observe(
                ws,
                t,
                reference,
                &self.x_meas,
                input,
                None,
                false,
                &mut self.scratch,
            )?;
            // z_{k+1} = z_k + T ż(measurement k).
            let period = self.period;
            self.z
                .zip_apply(&self.scratch.z_rate, |z, zd| *z += period * zd);
            self.pending_u.copy_from(&self.scratch.u);
            self.pending_v.copy_from(&self.scratch.v_cmd);
            plant.apply_actuators_into(&self.pending_v, &mut self.pending_demand);
            // k T + d; a delay of one period is the next sample's instant itself, exactly.
            let k = self.next_sample - 1;
            self.pending = Some(if self.config.delay == self.period {
                (k + 1) as f64 * self.period
            } else {
                k as f64 * self.period + self.config.delay
            });
            if self.config.delay == 0.0 {
                self.apply(t);
            }
        }
        let h = held.get_or_insert_with(|| Held {
            u: self.applied_u.clone(),
            v_cmd: self.applied_v.clone(),
            valves: None,
        });
        h.u.copy_from(&self.applied_u);
        h.v_cmd.copy_from(&self.applied_v);
        match h.valves.as_mut() {
            Some(v) => v.copy_from(&self.valves),
            None => h.valves = Some(self.valves.clone()),
        }
        Ok(())
    }
}

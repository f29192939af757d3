//! A scenario's `[flight]` for every command: the flight computer of one run seeded on its
//! own stream, the one run function every command calls ([`run_loop`]), and what a run adds
//! to `summary.json` and `timeseries.csv`. The checks that span sections and the run's
//! settings ([`FlightRun`]) are the scenario crate's.

use nalgebra::{DefaultAllocator, DimMin, DimMul, U3};
use serde_json::{Value, json};
use spacemanip_control::AnyController;
use spacemanip_model::Plant;
use spacemanip_sim::flight::{FlightComputer, FlightConfig, FlightLog, Streams, ThrusterMode};
use spacemanip_sim::{
    ClosedLoop, Error as SimError, Eval, LoopState, LoopStorage, Observer, Options, Stats,
    Trajectory, simulate_counting, simulate_scheduled,
};

use spacemanip_scenario::scenario::Built;
use spacemanip_scenario::seeds::{Stream, rng_for};

pub use spacemanip_scenario::flight::{FlightRun, validate};

/// What a flight computer's run adds to its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightOutcome {
    /// Each thruster's impulse `∫ F dt` over the valves' exact profile `[N·s]`.
    pub impulse: Vec<f64>,
    /// Each thruster's propellant `∫ F / (Isp g0) dt` `[kg]`.
    pub propellant: Vec<f64>,
    /// The log (samples and applications), if the run was recorded.
    pub log: Option<FlightLog>,
    /// Inputs, thrusters, tangent dimension: to read the log.
    pub dims: (usize, usize, usize),
    /// Each thruster's full thrust `[N]` (∞ for continuous thrusters without one).
    pub max_force: Vec<f64>,
    /// Whether the thrusters are on/off.
    pub on_off: bool,
    /// The computer's period `[s]`: instants within 1e-9 of it are one, as the computer
    /// takes them (a valve edge one rounding after a force-grid breakpoint closes there).
    pub period: f64,
}

/// Runs a built scenario's loop: [`simulate_counting`] without a flight computer, else
/// [`simulate_scheduled`] with the run's computer (its log kept if `log`). Returns the run's
/// result and, with a computer, what it adds (impulse and propellant to the last observed
/// time `t_final`, which the caller's monitor knows: use [`finish`]).
pub fn run_loop<P, T>(
    built: &Built,
    cl: &ClosedLoop<P, AnyController, T>,
    x0: &LoopState<P::Nv>,
    options: &Options,
    observer: &mut dyn Observer<Eval<P>>,
    stats: &mut Stats,
    log: bool,
) -> (Result<(), SimError>, Option<FlightComputer<P>>)
where
    P: Plant,
    P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
    T: Trajectory<P::Nv>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    let Some(f) = &built.flight else {
        return (
            simulate_counting(cl, x0, &built.method, options, observer, stats),
            None,
        );
    };
    let mut computer = FlightComputer::new(
        cl,
        &f.config,
        f.thrusters,
        f.layout,
        Streams {
            sensors: rng_for(f.seed.0, f.seed.1, Stream::Sensors),
            valves: rng_for(f.seed.0, f.seed.1, Stream::Valves),
        },
        options.t_end,
        log,
    );
    let result = simulate_scheduled(
        cl,
        x0,
        &built.method,
        options,
        &mut computer,
        observer,
        stats,
    );
    (result, Some(computer))
}

/// The flight outcome of a computer whose run ended at `t_final` `[s]`.
pub fn finish<P: Plant>(
    f: &FlightRun,
    computer: FlightComputer<P>,
    t_final: f64,
    nu: usize,
    nv: usize,
) -> FlightOutcome
where
    P::Nv: DimMul<U3>,
    DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
{
    let t = if t_final.is_finite() { t_final } else { 0.0 };
    let max_force = (0..f.thrusters)
        .map(|i| {
            f.config
                .thrusters
                .max_force
                .as_ref()
                .map_or(f64::INFINITY, |m| m.of(i))
        })
        .collect();
    FlightOutcome {
        impulse: computer.impulse_until(t),
        propellant: computer.propellant_until(t),
        log: computer.log().cloned(),
        dims: (nu, f.thrusters, nv),
        max_force,
        on_off: f.config.thrusters.mode == ThrusterMode::OnOff,
        period: f.config.period(),
    }
}

impl FlightOutcome {
    /// `summary.json`'s `flight` section: the propellant and impulse per thruster (by
    /// input name) and in total.
    pub fn json(&self, names: &[String], config: &FlightConfig) -> Value {
        let per = |v: &[f64]| {
            names
                .iter()
                .zip(v)
                .map(|(n, x)| (n.clone(), crate::run::num(*x)))
                .collect::<serde_json::Map<_, _>>()
        };
        json!({
            "rate": config.rate,
            "delay": config.delay,
            "thrusters": if self.on_off { "on-off" } else { "continuous" },
            "propellant_kg": {
                "per_thruster": per(&self.propellant),
                "total": crate::run::num(self.propellant.iter().sum()),
            },
            "impulse": {
                "per_thruster": per(&self.impulse),
                "total": crate::run::num(self.impulse.iter().sum()),
            },
        })
    }

    /// The extra columns of `timeseries.csv`: the measured tangent coordinates and velocity
    /// (`xim1…`, `vm1…`, the last sample at or before the row), the demand (`dem_<input>`:
    /// the held command after the actuators' post-processing) and each thruster's modulated
    /// force (`mod_<input>`: full thrust while its valve is commanded open, else 0), at the
    /// last application at or before the row. Empty without a log.
    pub fn columns(&self, inputs: &[String], times: &[f64]) -> (Vec<String>, Vec<Vec<f64>>) {
        let Some(log) = &self.log else {
            return (Vec::new(), Vec::new());
        };
        let (nu, nt, nv) = self.dims;
        let mut header: Vec<String> = (1..=nv).map(|k| format!("xim{k}")).collect();
        header.extend((1..=nv).map(|k| format!("vm{k}")));
        header.extend(inputs.iter().take(nu).map(|n| format!("dem_{n}")));
        header.extend(inputs.iter().take(nt).map(|n| format!("mod_{n}")));
        let last_at = |ts: &[f64], t: f64| ts.partition_point(|&s| s <= t * (1.0 + 1e-12) + 1e-15);
        let rows = times
            .iter()
            .map(|&t| {
                let mut row = Vec::with_capacity(header.len());
                match last_at(&log.sample_t, t) {
                    0 => row.extend(std::iter::repeat_n(f64::NAN, 2 * nv)),
                    k => row.extend_from_slice(&log.measured[(k - 1) * 2 * nv..k * 2 * nv]),
                }
                match last_at(&log.apply_t, t) {
                    0 => row.extend(std::iter::repeat_n(0.0, nu + nt)),
                    k => {
                        let ta = log.apply_t[k - 1];
                        row.extend_from_slice(&log.demand[(k - 1) * nu..k * nu]);
                        for i in 0..nt {
                            let on = log.on_time[(k - 1) * nt + i];
                            let open = if self.on_off {
                                on > 0.0 && t < ta + on - 1e-9 * self.period
                            } else {
                                true
                            };
                            row.push(match (self.on_off, open) {
                                (true, true) => self.max_force[i],
                                (true, false) => 0.0,
                                (false, _) => log.demand[(k - 1) * nu + i],
                            });
                        }
                    }
                }
                row
            })
            .collect();
        (header, rows)
    }
}

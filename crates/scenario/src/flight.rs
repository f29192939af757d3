//! A scenario's `[flight]` as the scenario knows it: the flight computer of one run (its
//! settings, thrusters, tangent layout and sensor-stream seed) and the checks of `[flight]`
//! that span sections (the plant's thrusters, the integrator's grid). Running it is the
//! study's (`spacemanip-study`'s `flight`).

use spacemanip_model::ThrusterMode as PlantThrusters;
use spacemanip_sim::flight::{FlightConfig, Layout, ThrusterMode};

use crate::scenario::Scenario;
use spacemanip_sim::InvalidConfig;

/// The flight computer of one run: its settings, how many inputs are thrusters, where the
/// base sits in the tangent coordinates, and the seed of its sensor stream.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightRun {
    /// `[flight]`.
    pub config: FlightConfig,
    /// The leading inputs that are thrusters.
    pub thrusters: usize,
    /// The tangent coordinates' layout.
    pub layout: Layout,
    /// The run's scenario seed and sensor-stream index.
    pub seed: (u64, u64),
}

/// How many of a scenario's inputs are thrusters: those `[robot]` declares (the scenario is
/// checked before its robot is resolved), else the paper robot's.
fn thruster_count(scenario: &Scenario) -> usize {
    match &scenario.robot {
        Some(r) => r.thruster.len(),
        None => spacemanip_model::paper_description().thrusters(),
    }
}

impl FlightRun {
    /// The flight computer of a scenario's run whose sensor stream has index `index`.
    pub fn of(scenario: &Scenario, index: u64) -> Option<Self> {
        let config = scenario.flight.clone()?;
        let layout = match scenario.robot.as_ref().map(|r| r.root) {
            None => Layout::PLANAR,
            Some(spacemanip_model::multibody::RootJoint::FreeFlyer) => Layout {
                base_position: 3,
                base_attitude: 3,
                joints_in_q: 7,
            },
            Some(spacemanip_model::multibody::RootJoint::Planar) => Layout::PLANAR,
            Some(_) => Layout {
                base_position: 0,
                base_attitude: 0,
                joints_in_q: 0,
            },
        };
        Some(Self {
            config,
            thrusters: thruster_count(scenario),
            layout,
            seed: (scenario.seed, index),
        })
    }
}

/// The checks of `[flight]` with the rest of the scenario: its own ranges, on-off thrusters
/// only with one-sided (clip-and-double) thrusters, no `integrator.control_dt` beside it,
/// and an RK4 step that lands on every instant of the computer.
///
/// # Errors
/// The first refusal, its key within the scenario (`flight.…`, `integrator.…`).
pub fn validate(scenario: &Scenario, f: &FlightConfig) -> Result<(), InvalidConfig> {
    let thrusters = thruster_count(scenario);
    f.validate(thrusters).map_err(|e| e.within("flight"))?;
    if f.thrusters.mode == ThrusterMode::OnOff {
        let bidirectional = match &scenario.robot {
            Some(r) => r.thrusters == PlantThrusters::Bidirectional,
            None => scenario.plant.thrusters == PlantThrusters::Bidirectional,
        };
        if bidirectional {
            return Err(InvalidConfig::new(
                "flight.thrusters.mode",
                "\"on-off\"",
                "\"continuous\" with bidirectional thrusters: an on/off valve pushes one way \
                 (use thrusters = \"clip-and-double\")",
            ));
        }
    }
    if let Some(c) = scenario.integrator.control_dt {
        return Err(InvalidConfig::number(
            "integrator.control_dt",
            c,
            "absent with [flight]: the flight computer holds the command at its rate",
        ));
    }
    if let Some(dt) = scenario.integrator.method().fixed_step() {
        f.check_grid(dt).map_err(|e| e.within("flight"))?;
    }
    Ok(())
}

//! Scenario files: TOML with every parameter of a run under named sections, each the
//! configuration type of the library it configures. Every field has a documented default
//! (docs/scenario.md); unknown keys are errors; the libraries validate their sections, this
//! module locates the errors (file, key, line) and adds the checks that span sections.

use std::path::{Path, PathBuf};

use nalgebra::{DVector, DefaultAllocator, Dim, DimMin, DimMul, DimName, Dyn, U3, U6, U11};
use serde::{Deserialize, Serialize};
use spacemanip_control::{AnyController, Controller, ControllerConfig, Gains};
use spacemanip_disturbance::{ForceConfig, ForceKind, ForceSignal, ForceSource};
use spacemanip_model::robot::{Robot, RobotConfig};
use spacemanip_model::{Description, Model, Params, Plant, Vec6};
use spacemanip_sim::{
    ClosedLoop, InitialConfig, IntegratorConfig, InvalidConfig, LoopState, LoopStorage, Method,
    Options, PaperTrajectory, TaskConfig, TaskTrajectory, Trajectory, UncertaintyConfig,
};

use crate::error::{InputError, find_key_line, fmt_num};
use crate::robot::{Cache, Located, ResolvedRobot};
use crate::seeds::{Stream, rng_for};

/// The closed loop of a scenario: the paper's robot under a controller chosen by the
/// scenario.
pub type PaperLoop = ClosedLoop<Model, AnyController, PaperTrajectory>;

/// An accepted instant of a [`PaperLoop`].
pub type PaperEval = spacemanip_sim::Eval<Model>;

/// The closed loop of a URDF robot scenario.
pub type RobotLoop = ClosedLoop<Robot, AnyController, TaskTrajectory>;

/// An accepted instant of a [`RobotLoop`].
pub type RobotEval = spacemanip_sim::Eval<Robot>;

/// A scenario's closed loop and its initial state, whatever its plant: the one handle every
/// command and the Python extension run. What is done with it is a [`LoopVisitor`], which
/// [`AnyLoop::visit`] hands the loop as its own type; [`Scenario::build`] is the one place
/// that knows which plants there are.
pub struct AnyLoop(Plants);

/// The plants a scenario can choose (`[robot]` absent or present).
enum Plants {
    /// The paper's robot (closed form, fixed sizes; loops are boxed, they are large).
    Paper(Box<PaperLoop>, LoopState<U6>),
    /// A URDF robot (sized at run time).
    Robot(Box<RobotLoop>, DVector<f64>),
}

/// What a command does with a scenario's closed loop, for any plant: [`AnyLoop::visit`] calls
/// [`LoopVisitor::visit`] with the loop the scenario built, monomorphised for its plant — the
/// paper's robot at fixed sizes keeps its stack-allocated path.
///
/// A visitor rather than a trait object: the observers a command attaches are generic over
/// the plant's observation (`Eval<P>`), and erasing it would put a dynamic call and a copy
/// of each accepted state on the paper's path.
pub trait LoopVisitor {
    /// What the visit gives.
    type Output;

    /// Does the command's work on the loop `cl` from its initial state `x0`.
    fn visit<P, T>(
        self,
        cl: &ClosedLoop<P, AnyController, T>,
        x0: &LoopState<P::Nv>,
    ) -> Self::Output
    where
        P: Plant,
        P::Nv: DimMul<U3> + DimMin<P::Nv, Output = P::Nv>,
        T: Trajectory<P::Nv>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>;
}

impl AnyLoop {
    /// Hands the loop and its initial state to `visitor`.
    pub fn visit<V: LoopVisitor>(&self, visitor: V) -> V::Output {
        match &self.0 {
            Plants::Paper(cl, x0) => visitor.visit(cl.as_ref(), x0),
            Plants::Robot(cl, x0) => visitor.visit(cl.as_ref(), x0),
        }
    }
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name, used for the default output directory `runs/<name>/`.
    pub name: String,
    /// Seed of every random draw (force, model error, initial state perturbation).
    pub seed: u64,
    /// The plant: the paper's robot (Section 4).
    pub plant: Params,
    /// The controller and its gains (`kind` selects the keys it accepts).
    pub controller: ControllerConfig,
    /// Model error (27).
    pub uncertainty: UncertaintyConfig,
    /// End-effector force (24).
    pub disturbance: ForceConfig,
    /// Desired trajectory (26).
    pub trajectory: PaperTrajectory,
    /// Initial state.
    pub initial: InitialConfig,
    /// Integrator.
    pub integrator: IntegratorConfig,
    /// Outputs.
    pub output: OutputCfg,
    /// A URDF robot in place of the paper's (`[plant]` and `[trajectory]` then do not
    /// apply).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotConfig>,
    /// A URDF robot's extended task: its coordinates with their trajectories.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub task: Vec<TaskConfig>,
    /// A sampled flight computer (absent: the law in continuous time on the true state).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight: Option<spacemanip_sim::flight::FlightConfig>,
    /// The robot resolved against its URDF when the scenario loaded.
    #[serde(skip)]
    pub resolved: Cache,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "scenario".into(),
            seed: 1,
            plant: Params::default(),
            controller: ControllerConfig::default(),
            uncertainty: UncertaintyConfig::default(),
            disturbance: ForceConfig::default(),
            trajectory: PaperTrajectory::default(),
            initial: InitialConfig::default(),
            integrator: IntegratorConfig::default(),
            output: OutputCfg::default(),
            robot: None,
            task: Vec::new(),
            flight: None,
            resolved: Cache::default(),
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputCfg {
    /// Output directory (default `runs/<name>`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dir: Option<PathBuf>,
    /// Time-series decimation interval `[s]`.
    pub record_interval: f64,
    /// Draw the figures.
    pub figures: bool,
}

impl Default for OutputCfg {
    fn default() -> Self {
        Self {
            dir: None,
            record_interval: 0.01,
            figures: true,
        }
    }
}

/// Everything a run needs, built from a scenario and a run index.
pub struct Built {
    /// The closed loop and its initial state.
    pub closed_loop: AnyLoop,
    /// The integrator.
    pub method: Method,
    /// Run-time options.
    pub options: Options,
    /// The flight computer of this run, if the scenario has one.
    pub flight: Option<crate::flight::FlightRun>,
}

/// The run index used for each random stream of a build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Draws {
    /// Index of the force stream.
    pub force: u64,
    /// Index of the ΔJ/ΔB stream.
    pub uncertainty: u64,
    /// Index of the initial-perturbation stream.
    pub initial: u64,
    /// Index of the flight computer's sensor stream.
    pub sensors: u64,
}

impl Draws {
    /// Every stream of run `run`.
    pub fn all(run: u64) -> Self {
        Self {
            force: run,
            uncertainty: run,
            initial: run,
            sensors: run,
        }
    }
}

/// The paper's robot's coordinates, as errors name them.
const COORDINATES: &str = "x_c, y_c, θ, y1, y2, y3";

impl Scenario {
    /// Loads `path`, applies `--set` overrides, validates.
    ///
    /// # Errors
    /// [`InputError`] naming the file, the key, the line, the value and what was expected.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
        Self::from_text(&text, path, overrides)
    }

    /// As [`Scenario::load`], from text; `path` names the file in errors, and relative
    /// replay files are resolved against its directory (and checked: readable, parseable).
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn from_text(
        text: &str,
        path: &Path,
        overrides: &[String],
    ) -> Result<Scenario, InputError> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| InputError::syntax(path, text, &e))?;
        for ov in overrides {
            crate::overrides::apply(&mut table, ov).map_err(|msg| InputError::Override {
                arg: ov.clone(),
                message: msg,
            })?;
        }
        // serde would read a struct from an array positionally (`[[plant]]`, `plant = […]`):
        // every section must be a table.
        if let Some((key, v)) = table
            .iter()
            .find(|(k, v)| SECTIONS.contains(&k.as_str()) && !v.is_table())
        {
            let message = format!("expected a table `[{key}]`, found {}", v.type_str());
            return Err(located(overrides, key, |from_file| InputError::Schema {
                path: path.to_path_buf(),
                key: key.clone(),
                line: if from_file {
                    find_key_line(text, key)
                } else {
                    None
                },
                message,
            }));
        }
        let section_error = |key: &str, message: String| {
            located(overrides, key, |from_file| InputError::Schema {
                path: path.to_path_buf(),
                key: key.to_string(),
                line: if from_file {
                    find_key_line(text, key)
                } else {
                    None
                },
                message,
            })
        };
        if let Some(t) = table.get("task")
            && !t
                .as_array()
                .is_some_and(|a| a.iter().all(toml::Value::is_table))
        {
            return Err(section_error(
                "task",
                format!(
                    "expected an array of tables `[[task]]`, found {}",
                    t.type_str()
                ),
            ));
        }
        let is_robot = table.contains_key("robot");
        if is_robot {
            for paper_only in ["plant", "trajectory"] {
                if table.contains_key(paper_only) {
                    return Err(section_error(
                        paper_only,
                        format!(
                            "[{paper_only}] describes the paper's robot; a scenario with \
                             [robot] takes its model from the URDF and its trajectory from \
                             [[task]]"
                        ),
                    ));
                }
            }
        } else if table.contains_key("task") {
            return Err(section_error(
                "task",
                "[[task]] declares a URDF robot's task: it needs a [robot] section".into(),
            ));
        }
        let given = |section: &str, key: &str| {
            table
                .get(section)
                .and_then(toml::Value::as_table)
                .is_some_and(|t| t.contains_key(key))
        };
        let (q_given, qd_given) = (given("initial", "q"), given("initial", "qd"));
        let force_given = [given("disturbance", "mean"), given("disturbance", "f0")];
        // The controller's section is read on its own: its `kind` selects the type (and
        // the keys) of the rest.
        let controller = table.remove("controller");
        let mut scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let key = schema_key("", &e);
                located(overrides, &key, |from_file| {
                    InputError::schema(path, if from_file { text } else { "" }, "", e)
                })
            })?;
        if let Some(toml::Value::Table(c)) = controller {
            scenario.controller = controller_section(c, path, text, overrides)?;
        }
        scenario.validate().map_err(
            |InvalidConfig {
                 key,
                 value,
                 expected,
             }| {
                located(overrides, &key, |from_file| {
                    InputError::invalid(
                        path,
                        if from_file { text } else { "" },
                        &key,
                        &value,
                        &expected,
                    )
                })
            },
        )?;
        let place = |(key, e): Located| place_error(path, text, overrides, &key, e);
        let force_dim = if is_robot {
            let resolved = crate::robot::resolve(&scenario, &base_dir(path), q_given, qd_given)
                .map_err(place)?;
            let robot = &resolved.robot;
            let (nv, nu) = (robot.model().nv(), robot.nu().value());
            let key_of = |section: &str, e: InvalidConfig| {
                place((
                    format!("{section}.{}", e.key),
                    InputError::Invalid {
                        path: Default::default(),
                        key: String::new(),
                        line: None,
                        value: e.value,
                        expected: e.expected,
                    },
                ))
            };
            scenario
                .uncertainty
                .validate(nv, nu)
                .map_err(|e| key_of("uncertainty", e))?;
            // The default force (0.3, 0.5) N is the paper's, in its plane: a 3-D robot's is
            // (0.3, 0.5, 0) N unless the file says otherwise.
            let d = &mut scenario.disturbance;
            for (values, given) in [&mut d.mean, &mut d.f0].into_iter().zip(force_given) {
                if !given {
                    values.resize(robot.force_dim(), 0.0);
                }
            }
            scenario
                .disturbance
                .validate(robot.force_dim())
                .map_err(|e| key_of("disturbance", e))?;
            // The resolved initial state, so that the echoed scenario reproduces the run.
            scenario.initial.q = resolved.q0.as_slice().to_vec();
            scenario.initial.qd = resolved.v0.as_slice().to_vec();
            scenario.initial.base_position = None;
            scenario.initial.base_rotation = None;
            scenario.initial.joints.clear();
            let dim = robot.force_dim();
            scenario.resolved = Cache(Some(std::sync::Arc::new(resolved)));
            dim
        } else {
            if scenario.disturbance.frame.is_some() {
                return Err(place((
                    "disturbance.frame".into(),
                    InputError::Schema {
                        path: Default::default(),
                        key: String::new(),
                        line: None,
                        message: "the paper's robot takes its force on the end-effector; \
                                  `frame` names a URDF robot's frame"
                            .into(),
                    },
                )));
            }
            Model::FORCE_DIM
        };
        if let Ok(ForceSource::Replay(file)) = scenario.disturbance.source() {
            crate::replay::read_force_csv(&base_dir(path).join(file), force_dim)
                .map_err(|source| key_error(path, text, overrides, "disturbance.file", source))?;
        }
        Ok(scenario)
    }

    /// The resolved URDF robot of a robot scenario.
    pub fn resolved_robot(&self) -> Option<&ResolvedRobot> {
        self.resolved.0.as_deref()
    }

    /// The description of the scenario's plant ([`Plant::describe`]): its coordinates' and
    /// inputs' names, units and limits and how its runs number them — the paper's robot, or
    /// the URDF robot of `[robot]`.
    ///
    /// # Panics
    /// For a `[robot]` not resolved against its URDF: every loaded scenario is; one read
    /// back from a run's `summary.json` is after [`Scenario::resolve_robot`].
    pub fn describe_plant(&self) -> Description {
        match (&self.robot, self.resolved_robot()) {
            (None, _) => spacemanip_model::paper_description(),
            (Some(_), Some(r)) => r.robot.describe(),
            (Some(_), None) => panic!("describe_plant: the scenario's [robot] is not resolved"),
        }
    }

    /// The scenario's plant as a model: the paper's closed-form robot, or the URDF robot of
    /// `[robot]` resolved against its file. The one place that tells the two apart: a run
    /// ([`Scenario::build`]), the report's view and the animation each start from it.
    ///
    /// # Errors
    /// The paper robot's parameters refused, or a `[robot]` not resolved (every loaded
    /// scenario's is; one read back from a run's `summary.json` after
    /// [`Scenario::resolve_robot`]).
    pub fn plant_model(&self) -> Result<PlantModel<'_>, InputError> {
        match (&self.robot, self.resolved_robot()) {
            (Some(_), Some(r)) => Ok(PlantModel::Robot(r)),
            (Some(_), None) => Err(refused(
                "robot",
                "not resolved against its URDF: load the scenario with Scenario::load, or \
                 call Scenario::resolve_robot",
            )),
            (None, _) => Model::new(self.plant)
                .map(PlantModel::Paper)
                .map_err(|e| refused("plant", e)),
        }
    }

    /// Resolves a robot scenario read back from a run's `summary.json` (its `scenario`,
    /// whose `initial.q`, `initial.qd` are explicit) against its URDF, with relative files
    /// under `base` (the original scenario file's directory, `scenario_dir` of the
    /// summary). Nothing to do for the paper's robot.
    ///
    /// # Errors
    /// As when the scenario loaded (a URDF or table gone or changed since).
    pub fn resolve_robot(&mut self, base: &Path) -> Result<(), InputError> {
        if self.robot.is_none() {
            return Ok(());
        }
        let resolved = crate::robot::resolve(self, base, true, true)
            .map_err(|(key, e)| place_error(Path::new("summary.json"), "", &[], &key, e))?;
        self.resolved = Cache(Some(std::sync::Arc::new(resolved)));
        Ok(())
    }

    /// An error about what `key` of the scenario file at `path` names (e.g. `output.dir`
    /// that cannot be created), located in the file, or attributed to `--set`.
    pub fn key_error_in(
        path: &Path,
        overrides: &[String],
        key: &str,
        source: InputError,
    ) -> InputError {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        key_error(path, &text, overrides, key, source)
    }

    /// Every section through its library's validation, with the keys prefixed by the
    /// section, then the checks across sections.
    fn validate(&self) -> Invalid {
        if self.name.is_empty()
            || self.name.contains(['/', '\\'])
            || self.name.starts_with('.')
            || self.name.chars().any(char::is_control)
        {
            return fail(
                "name",
                format!("{:?}", self.name),
                "a non-empty name without path separators, not starting with `.`",
            );
        }
        let paper = self.robot.is_none();
        if paper && let Err(spacemanip_model::Error::InvalidParameter(e)) = self.plant.validate() {
            return refuse(e.within("plant"));
        }
        if let Err(spacemanip_control::Error::InvalidGain(e)) = self.controller.validate() {
            return refuse(e.within("controller"));
        }
        let d = &self.disturbance;
        if paper {
            // A robot's sizes come from its URDF: checked once it is resolved.
            let (nv, nu) = (U6::DIM, U11::DIM);
            section("uncertainty", self.uncertainty.validate(nv, nu))?;
            if let Err(e) = d.validate(Model::FORCE_DIM) {
                return refuse(e.within("disturbance"));
            }
            if let Err((name, value)) = self.trajectory.validate() {
                return refuse(
                    InvalidConfig::number(name, value, "a finite number").within("trajectory"),
                );
            }
            section("initial", self.initial.validate(COORDINATES, COORDINATES))?;
            for (key, given) in [
                (
                    "initial.base_position",
                    self.initial.base_position.is_some(),
                ),
                (
                    "initial.base_rotation",
                    self.initial.base_rotation.is_some(),
                ),
                ("initial.joints", !self.initial.joints.is_empty()),
            ] {
                if given {
                    return fail(
                        key,
                        "given",
                        "no such key for the paper's robot: set `initial.q`",
                    );
                }
            }
            for (key, sigma) in [
                ("uncertainty.mass_sigma", self.uncertainty.mass_sigma),
                ("uncertainty.inertia_sigma", self.uncertainty.inertia_sigma),
            ] {
                if sigma != 0.0 {
                    return fail(
                        key,
                        fmt_num(sigma),
                        "0 for the paper's robot (its model errors are ΔJ, ΔB); link \
                         inertia errors are for URDF robots",
                    );
                }
            }
        } else if !(self.initial.q_sigma.is_finite() && self.initial.q_sigma >= 0.0) {
            return fail(
                "initial.q_sigma",
                fmt_num(self.initial.q_sigma),
                "a finite standard deviation >= 0",
            );
        }
        let g = &self.integrator;
        section("integrator", g.validate())?;
        // The Brownian force is drawn up front, one cell per h_f: bound its memory.
        if d.kind == ForceKind::Brownian && !(g.t_end / d.h_f <= MAX_FORCE_CELLS) {
            return fail(
                "disturbance.h_f",
                fmt_num(d.h_f),
                format!(
                    "a grid step >= t_end / {MAX_FORCE_CELLS:e} = {} [s] (at most {MAX_FORCE_CELLS:e} force cells)",
                    fmt_num(g.t_end / MAX_FORCE_CELLS)
                ),
            );
        }
        let o = &self.output;
        number(
            "output.record_interval",
            o.record_interval,
            o.record_interval > 0.0 && g.t_end / o.record_interval <= MAX_RECORDED_ROWS,
            &format!(
                "a finite interval > 0 and >= t_end / {MAX_RECORDED_ROWS:e} = {} [s] (at most {MAX_RECORDED_ROWS:e} rows)",
                fmt_num(g.t_end / MAX_RECORDED_ROWS)
            ),
        )?;
        if let Some(dir) = &o.dir
            && dir.as_os_str().is_empty()
        {
            return fail("output.dir", "\"\"", "a directory path");
        }
        if let Some(f) = &self.flight {
            crate::flight::validate(self, f)?;
        }
        Ok(())
    }

    /// The TSM gains, if the controller is the TSM law.
    pub fn gains(&self) -> Option<Gains> {
        match self.controller {
            ControllerConfig::Tsm(g) => Some(g),
            _ => None,
        }
    }

    /// The width `ε` of the boundary layer for the monitor's reaching time and chattering
    /// diagnostics: the law's own ([`Controller::boundary_layer`], the TSM law's `eps`), else
    /// the monitor's default (the paper's 0.01).
    pub fn boundary_layer(&self) -> f64 {
        self.controller
            .build()
            .ok()
            .and_then(|c| Controller::<U6>::boundary_layer(&c))
            .unwrap_or(spacemanip_sim::MonitorConfig::default().eps)
    }

    /// The summary's checkpoints, where `‖e‖` is reported by every command (`summary.json`'s
    /// `e_norm_at`, the columns of `runs.csv`, `compare` and `converge`): 1, 3, 10 and 25 s,
    /// those before `t_end`, and `t_end` itself.
    pub fn checkpoints(&self) -> Vec<f64> {
        let t_end = self.integrator.t_end;
        let mut times: Vec<f64> = [1.0, 3.0, 10.0, 25.0]
            .into_iter()
            .filter(|&t| t < t_end)
            .collect();
        times.push(t_end);
        times
    }

    /// Builds run `run` (0 for a single simulation): draws the model error, the force and
    /// the initial perturbation from streams seeded by `(seed, run, purpose)`. The scenario's
    /// settings are checked first, as [`Scenario::load`] checks them: a scenario made or
    /// changed in code gets the same refusals, without a file's line.
    ///
    /// # Errors
    /// A setting out of range, a `[robot]` not resolved, replay files that cannot be read or
    /// parsed.
    pub fn build(&self, base: &Path, run: u64) -> Result<Built, InputError> {
        self.build_draws(base, Draws::all(run))
    }

    /// As [`Scenario::build`], with a run index per random stream (Monte Carlo runs that
    /// redraw only some of the draws keep index 0 for the others).
    ///
    /// # Errors
    /// As [`Scenario::build`].
    pub fn build_draws(&self, base: &Path, draws: Draws) -> Result<Built, InputError> {
        self.validate().map_err(unlocated)?;
        let model = match self.plant_model()? {
            PlantModel::Robot(r) => return self.build_robot(base, draws, r),
            PlantModel::Paper(model) => model,
        };
        let controller = self.controller()?;
        let uncertainty = self.uncertainty.uncertainty(
            U6::name(),
            U11::name(),
            self.uncertainty_factors()?,
            &mut rng_for(self.seed, draws.uncertainty, Stream::Uncertainty),
        );
        let force = self.force(base, draws, Model::FORCE_DIM)?;
        let mut q0 = Vec6::from_column_slice(&self.initial.q);
        if self.initial.q_sigma > 0.0 {
            use rand_distr::Distribution;
            let mut rng = rng_for(self.seed, draws.initial, Stream::Initial);
            for k in 0..6 {
                let x: f64 = rand_distr::StandardNormal.sample(&mut rng);
                q0[k] += self.initial.q_sigma * x;
            }
        }
        let qd0 = Vec6::from_column_slice(&self.initial.qd);
        let (closed_loop, x0) = ClosedLoop::new(
            model,
            controller,
            uncertainty,
            self.trajectory,
            force,
            &q0,
            &qd0,
        );
        Ok(Built {
            closed_loop: AnyLoop(Plants::Paper(Box::new(closed_loop), x0)),
            method: self.integrator.method(),
            options: self.integrator.options(self.checkpoints()),
            flight: crate::flight::FlightRun::of(self, draws.sensors),
        })
    }

    /// The force realisation of a build (`dim` components).
    fn force(&self, base: &Path, draws: Draws, dim: usize) -> Result<ForceSignal, InputError> {
        let source = self
            .disturbance
            .source()
            .map_err(|e| unlocated(e.within("disturbance")))?;
        Ok(match source {
            ForceSource::Process(process) => process.realise(
                self.integrator.t_end,
                &mut rng_for(self.seed, draws.force, Stream::Force),
            ),
            ForceSource::Replay(file) => crate::replay::read_force_csv(&base.join(file), dim)?,
        })
    }

    /// The law of `[controller]`.
    fn controller(&self) -> Result<AnyController, InputError> {
        self.controller
            .build()
            .map_err(|e| refused("controller", e))
    }

    /// [`Scenario::build_draws`] for a URDF robot: `ΔJ`, `ΔB` then the link inertia errors
    /// from the uncertainty stream, the force, the initial perturbation `q(0) ⊕ δ` with
    /// `δ ~ q_sigma N(0, 1)` (nv entries, so a quaternion stays a unit one), the task's
    /// trajectory from the perturbed `q(0)`.
    fn build_robot(
        &self,
        base: &Path,
        draws: Draws,
        r: &ResolvedRobot,
    ) -> Result<Built, InputError> {
        use rand_distr::Distribution;
        let controller = self.controller()?;
        let mut robot = r.robot.clone();
        let (nv, nu) = (robot.model().nv(), robot.nu().value());
        let mut rng = rng_for(self.seed, draws.uncertainty, Stream::Uncertainty);
        let factors = self.uncertainty_factors()?;
        let uncertainty = self
            .uncertainty
            .uncertainty(Dyn(nv), Dyn(nu), factors, &mut rng);
        let (sm, si) = (self.uncertainty.mass_sigma, self.uncertainty.inertia_sigma);
        if sm > 0.0 || si > 0.0 {
            let mut factor = |sigma: f64| {
                let x: f64 = rand_distr::StandardNormal.sample(&mut rng);
                (sigma * x).exp()
            };
            let scaled = robot
                .model()
                .with_link_inertias(|l| {
                    let (fm, fi) = (factor(sm), factor(si));
                    l.inertia.scaled(fm, fi)
                })
                .expect("positive factors keep an inertia valid");
            robot = robot
                .with_controller_model(scaled)
                .expect("the same dimensions");
        }
        let force = self.force(base, draws, robot.force_dim())?;
        let mut q0 = r.q0.clone();
        if self.initial.q_sigma > 0.0 {
            let mut rng = rng_for(self.seed, draws.initial, Stream::Initial);
            let delta = DVector::from_fn(nv, |_, _| {
                let x: f64 = rand_distr::StandardNormal.sample(&mut rng);
                self.initial.q_sigma * x
            });
            q0 = robot.retract(&q0, &delta);
        }
        let trajectory = crate::robot::trajectory(r, &q0);
        let (closed_loop, x0) = ClosedLoop::new(
            robot,
            controller,
            uncertainty,
            trajectory,
            force,
            &q0,
            &r.v0,
        );
        Ok(Built {
            closed_loop: AnyLoop(Plants::Robot(Box::new(closed_loop), x0)),
            method: self.integrator.method(),
            options: self.integrator.options(self.checkpoints()),
            flight: crate::flight::FlightRun::of(self, draws.sensors),
        })
    }

    /// The true task Jacobian `J(q0)` (nv × nv) and actuation matrix `B(q0)` (nv × nu) at
    /// the initial configuration (before its seeded perturbation): what a relative `sigma`
    /// is relative to.
    ///
    /// # Errors
    /// The paper robot's parameters refused ([`InputError::Schema`] at `plant`).
    pub fn model_at_start(
        &self,
    ) -> Result<(nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>), InputError> {
        Ok(match self.plant_model()? {
            PlantModel::Robot(r) => {
                let robot = &r.robot;
                let nv = robot.model().nv();
                let mut ws = robot.workspace();
                let still = spacemanip_model::TaskReference {
                    p: DVector::zeros(nv),
                    p_dot: DVector::zeros(nv),
                    p_ddot: DVector::zeros(nv),
                };
                robot.evaluate(&r.q0, &r.v0, &still, &mut ws);
                (
                    robot.task(&ws).jacobian.clone(),
                    robot.actuation_matrix(&ws),
                )
            }
            PlantModel::Paper(model) => {
                let q0 = Vec6::from_column_slice(&self.initial.q);
                let (j, b) = (model.jacobian(&q0), model.control_matrix(&q0));
                (
                    nalgebra::DMatrix::from_fn(6, 6, |i, k| j[(i, k)]),
                    nalgebra::DMatrix::from_fn(6, 11, |i, k| b[(i, k)]),
                )
            }
        })
    }

    /// The factors of `ΔJ`, `ΔB` ([`UncertaintyConfig::factors`]); the plant is evaluated at
    /// `q(0)` only for a relative `sigma`, not on every build of an absolute one.
    fn uncertainty_factors(&self) -> Result<(f64, f64), InputError> {
        if self.uncertainty.scale.is_absolute() {
            return Ok((1.0, 1.0));
        }
        let (j0, b0) = self.model_at_start()?;
        Ok(self.uncertainty.factors(&j0, &b0))
    }

    /// What the scenario's settings imply that a user should hear before the run: an
    /// absolute `sigma` above 10 % of the root mean square of `J(q0)`'s or `B(q0)`'s elements
    /// (a model error that large makes the loop diverge on many draws; `scale = "relative"`
    /// gives `sigma` the same meaning on every robot). None for a scenario whose plant
    /// cannot be built (its build says why).
    pub fn warnings(&self) -> Vec<String> {
        let u = &self.uncertainty;
        if !u.scale.is_absolute() || u.sigma == 0.0 {
            return Vec::new();
        }
        let Ok((j0, b0)) = self.model_at_start() else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (name, m, explicit) in [("ΔJ", &j0, u.dj.is_some()), ("ΔB", &b0, u.db.is_some())] {
            let rms = spacemanip_sim::rms(m);
            if !explicit && u.sigma > 0.1 * rms {
                out.push(format!(
                    "uncertainty.sigma = {} is {:.0} % of the root mean square of the elements \
                     of {} at q(0) ({rms:.3e}): each element of {name} is that large; \
                     scale = \"relative\" makes sigma a relative error",
                    fmt_num(u.sigma),
                    100.0 * u.sigma / rms,
                    if name == "ΔJ" { "J" } else { "B" },
                ));
            }
        }
        out
    }

    /// Short name of the configured controller.
    pub fn controller_name(&self) -> &'static str {
        self.controller.kind()
    }
}

/// Reads the `[controller]` section: its `kind` (by default `"tsm"`), then the rest as that
/// controller's gains, with errors located at `controller.<key>`.
fn controller_section(
    mut table: toml::Table,
    path: &Path,
    text: &str,
    overrides: &[String],
) -> Result<ControllerConfig, InputError> {
    let schema = |key: String, message: String| {
        located(overrides, &key, |from_file| InputError::Schema {
            path: path.to_path_buf(),
            line: if from_file {
                find_key_line(text, &key)
            } else {
                None
            },
            key: key.clone(),
            message,
        })
    };
    let kind = match table.remove("kind") {
        None => "tsm".to_string(),
        Some(toml::Value::String(s)) => s,
        Some(other) => {
            return Err(schema(
                "controller.kind".into(),
                format!(
                    "invalid type: {} `{other}`, expected a controller name",
                    other.type_str()
                ),
            ));
        }
    };
    let kind_from_set = overrides
        .iter()
        .any(|o| o.split('=').next().map(str::trim) == Some("controller.kind"));
    let mut track = serde_path_to_error::Track::new();
    let read = ControllerConfig::deserialize_kind(
        &kind,
        serde_path_to_error::Deserializer::new(toml::Value::Table(table), &mut track),
    );
    match read {
        Ok(Some(config)) => Ok(config),
        Err(e) => {
            let e = serde_path_to_error::Error::new(track.path(), e);
            let key = schema_key("controller", &e);
            let mut error = located(overrides, &key, |from_file| {
                InputError::schema(path, if from_file { text } else { "" }, "controller", e)
            });
            if kind_from_set && let InputError::Schema { message, .. } = &mut error {
                message.push_str(&format!(
                    "; to switch the controller with --set, replace the whole section: \
                     --set 'controller={{kind=\"{kind}\"}}'"
                ));
            }
            Err(error)
        }
        Ok(None) => {
            let other = kind.as_str();
            let known = ControllerConfig::KINDS.map(String::from);
            let mut message = format!(
                "unknown variant `{other}`, expected one of {}",
                known
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if let Some(best) = crate::error::nearest(other, &known) {
                message = format!("{message}; did you mean `{best}`?");
            }
            Err(schema("controller.kind".into(), message))
        }
    }
}

/// A section's [`InvalidConfig`] with its key prefixed by the section.
fn section(name: &str, r: Result<(), InvalidConfig>) -> Invalid {
    r.map_err(|e| e.within(name))
}

/// The tables of a scenario.
const SECTIONS: [&str; 10] = [
    "flight",
    "robot",
    "plant",
    "controller",
    "uncertainty",
    "disturbance",
    "trajectory",
    "initial",
    "integrator",
    "output",
];

/// Most force cells a Brownian realisation may have (`t_end / h_f`): 160 MB.
pub const MAX_FORCE_CELLS: f64 = 1e7;
/// Most rows `timeseries.csv` may have (`t_end / record_interval`): about 750 MB in memory.
pub const MAX_RECORDED_ROWS: f64 = 1e6;

/// A scenario's plant as a model ([`Scenario::plant_model`]).
#[derive(Debug, Clone)]
pub enum PlantModel<'a> {
    /// The paper's planar robot in closed form (drawn in its plane).
    Paper(Model),
    /// A URDF robot with its trajectories, initial state and visuals (drawn in 3-D).
    Robot(&'a ResolvedRobot),
}

/// The file name an error of a scenario made in code (not loaded from a file) carries.
const BUILT_IN_CODE: &str = "(scenario built in code)";

/// A setting of a scenario made in code refused, as [`Scenario::load`] would have refused it
/// but without a file's line.
fn unlocated(e: InvalidConfig) -> InputError {
    InputError::Invalid {
        path: PathBuf::from(BUILT_IN_CODE),
        key: e.key,
        line: None,
        value: e.value,
        expected: e.expected,
    }
}

/// What a library refused of a scenario made in code, which [`Scenario::load`]'s checks
/// would have located in its file: the library's message at `key`.
fn refused(key: &str, message: impl std::fmt::Display) -> InputError {
    InputError::Schema {
        path: PathBuf::from(BUILT_IN_CODE),
        key: key.to_string(),
        line: None,
        message: message.to_string(),
    }
}

type Invalid = Result<(), InvalidConfig>;

fn fail(key: &str, value: impl Into<String>, expected: impl Into<String>) -> Invalid {
    Err(InvalidConfig::new(key, value, expected))
}

fn refuse(e: InvalidConfig) -> Invalid {
    Err(e)
}

/// `key = value` must be finite and satisfy `ok`.
fn number(key: &str, value: f64, ok: bool, expected: &str) -> Invalid {
    if value.is_finite() && ok {
        Ok(())
    } else {
        fail(key, fmt_num(value), expected)
    }
}

/// The directory of the scenario file (relative paths inside it are relative to it).
pub fn base_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        // A bare file name (`ff.toml`): the working directory.
        _ => PathBuf::from("."),
    }
}

/// The key path of a deserialisation error in the section `prefix` (`""`: the file), as
/// [`InputError::schema`] will name it.
fn schema_key(prefix: &str, e: &serde_path_to_error::Error<toml::de::Error>) -> String {
    let key = crate::error::prefixed(prefix, &e.path().to_string());
    let message = e.inner().message();
    match message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split_once('`'))
    {
        Some((unknown, _)) if key == "." || key.is_empty() => unknown.to_string(),
        Some((unknown, _)) if !key.ends_with(unknown) => format!("{key}.{unknown}"),
        _ => key,
    }
}

/// The last `--set` argument that set `key`, a table containing it, or a value inside it.
fn override_for<'a>(overrides: &'a [String], key: &str) -> Option<&'a String> {
    let key = key.split(' ').next().unwrap_or(key);
    // `a.b` is `a`'s override's and `a.b.c`'s; `task[1]` is `task[1].frame`'s and `task`'s.
    let below = |r: &str| r.starts_with('.') || r.starts_with('[');
    overrides.iter().rev().find(|ov| {
        let Some((k, _)) = ov.split_once('=') else {
            return false;
        };
        let k = k.trim();
        !k.is_empty()
            && (k == key
                || key.strip_prefix(k).is_some_and(below)
                || k.strip_prefix(key).is_some_and(below))
    })
}

/// Builds the error for `key`: located in the file (`make(true)`), or, when the value came
/// from `--set`, attributed to that argument without a file line (`make(false)`).
fn located(overrides: &[String], key: &str, make: impl FnOnce(bool) -> InputError) -> InputError {
    match override_for(overrides, key) {
        Some(arg) => InputError::FromSet {
            arg: arg.clone(),
            source: Box::new(make(false)),
        },
        None => make(true),
    }
}

/// A located error of the robot resolution placed in the scenario: a range or schema
/// error gets the file, the key and its line (or the `--set` argument); an error about a
/// file the key names is wrapped with the key.
fn place_error(
    path: &Path,
    text: &str,
    overrides: &[String],
    key: &str,
    e: InputError,
) -> InputError {
    located(overrides, key, |from_file| {
        let line = if from_file {
            find_key_line(text, key)
        } else {
            None
        };
        match e {
            // An error of the key itself; one with a path of its own is about the file the
            // key names (a trajectory table), kept with its file and line below.
            InputError::Schema {
                message, path: p, ..
            } if p.as_os_str().is_empty() => InputError::Schema {
                path: path.to_path_buf(),
                key: key.to_string(),
                line,
                message,
            },
            InputError::Invalid {
                value,
                expected,
                path: p,
                ..
            } if p.as_os_str().is_empty() => InputError::Invalid {
                path: path.to_path_buf(),
                key: key.to_string(),
                line,
                value,
                expected,
            },
            other => InputError::Key {
                path: path.to_path_buf(),
                key: key.to_string(),
                line,
                source: Box::new(other),
            },
        }
    })
}

/// An error about what `key` of the scenario at `path` (with `text`) names.
pub fn key_error(
    path: &Path,
    text: &str,
    overrides: &[String],
    key: &str,
    source: InputError,
) -> InputError {
    located(overrides, key, |from_file| InputError::Key {
        path: path.to_path_buf(),
        key: key.to_string(),
        line: if from_file {
            find_key_line(text, key)
        } else {
            None
        },
        source: Box::new(source),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The monitor's boundary layer is the chosen law's own: the TSM law's `eps`, the
    /// monitor's default for a law without one.
    #[test]
    fn the_boundary_layer_is_the_laws() {
        let read = |text: &str| Scenario::from_text(text, Path::new("s.toml"), &[]).unwrap();
        let tsm = read("[controller]\nkind = \"tsm\"\neps = 0.037\n");
        assert_eq!(tsm.boundary_layer(), 0.037);
        let pd = read("[controller]\nkind = \"transpose-pd\"\nkp = 4.0\n");
        assert_eq!(
            pd.boundary_layer(),
            spacemanip_sim::MonitorConfig::default().eps
        );
        assert_eq!(pd.boundary_layer(), 0.01);
    }

    /// A scenario made or changed in code is checked when it is built, as a loaded one is:
    /// an error naming the key (no file, no line), never a panic.
    #[test]
    fn a_scenario_made_in_code_is_checked_when_built() {
        let message = |sc: &Scenario| match sc.build(Path::new("."), 0) {
            Ok(_) => panic!("built"),
            Err(e) => e.to_string(),
        };
        let bad_law = Scenario {
            controller: ControllerConfig::Tsm(Gains {
                eps: f64::NAN,
                ..Gains::paper()
            }),
            ..Scenario::default()
        };
        let m = message(&bad_law);
        assert!(
            m.starts_with(BUILT_IN_CODE) && m.contains("`controller.eps` = NaN"),
            "{m}"
        );
        let mut bad_plant = Scenario::default();
        bad_plant.plant.m0 = -1.0;
        assert!(
            message(&bad_plant).contains("`plant.m0`"),
            "{}",
            message(&bad_plant)
        );
        let mut no_file = Scenario::default();
        no_file.disturbance.kind = ForceKind::Replay;
        assert!(
            message(&no_file).contains("`disturbance.file`"),
            "{}",
            message(&no_file)
        );
        // A [robot] that was never resolved against its URDF: not the paper's robot instead.
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/freeflyer-arm3.toml"
        );
        let mut unresolved = Scenario::load(Path::new(file), &[]).unwrap();
        unresolved.resolved = Cache(None);
        assert!(
            message(&unresolved).contains("not resolved"),
            "{}",
            message(&unresolved)
        );
        assert!(Scenario::default().build(Path::new("."), 0).is_ok());
    }
}

//! Scenario files: TOML with every parameter of a run under named sections, each the
//! configuration type of the library it configures. Every field has a documented default
//! (docs/scenario.md); unknown keys are errors; the libraries validate their sections, this
//! module locates the errors (file, key, line) and adds the checks that span sections.

use std::path::{Path, PathBuf};

use nalgebra::{DimName, U6, U11};
use serde::{Deserialize, Serialize};
use spacemanip_control::{AnyController, ControllerConfig, Gains};
use spacemanip_disturbance::{ForceConfig, ForceKind, ForceSignal};
use spacemanip_model::{Model, Params, Vec6};
use spacemanip_sim::{
    ClosedLoop, InitialConfig, IntegratorConfig, InvalidConfig, LoopState, Method, Options,
    PaperTrajectory, UncertaintyConfig,
};

use crate::config::error::{InputError, find_key_line, fmt_num};
use crate::config::seeds::{Stream, rng_for};

/// The closed loop of a scenario: the paper's robot under a controller chosen by the
/// scenario.
pub type PaperLoop = ClosedLoop<Model, AnyController, PaperTrajectory>;

/// An accepted instant of a [`PaperLoop`].
pub type PaperEval = spacemanip_sim::Eval<Model>;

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
    /// The closed loop.
    pub closed_loop: PaperLoop,
    /// Its initial state.
    pub x0: LoopState<U6>,
    /// The integrator.
    pub method: Method,
    /// Run-time options.
    pub options: Options,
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
}

impl Draws {
    /// Every stream of run `run`.
    pub fn all(run: u64) -> Self {
        Self {
            force: run,
            uncertainty: run,
            initial: run,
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
            crate::config::overrides::apply(&mut table, ov).map_err(|msg| {
                InputError::Override {
                    arg: ov.clone(),
                    message: msg,
                }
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
        scenario.validate().map_err(|(key, value, expected)| {
            located(overrides, &key, |from_file| {
                InputError::invalid(
                    path,
                    if from_file { text } else { "" },
                    &key,
                    &value,
                    &expected,
                )
            })
        })?;
        if scenario.disturbance.kind == ForceKind::Replay {
            let file = scenario.replay_path(&base_dir(path)).expect("validated");
            crate::config::replay::read_force_csv(&file, Model::FORCE_DIM)
                .map_err(|source| key_error(path, text, overrides, "disturbance.file", source))?;
        }
        Ok(scenario)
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

    /// The replay file, resolved against `base` (the scenario file's directory).
    pub fn replay_path(&self, base: &Path) -> Option<PathBuf> {
        self.disturbance.file.as_ref().map(|f| base.join(f))
    }

    /// Every section through its library's validation, with the keys prefixed by the
    /// section, then the checks across sections. Returns `(key, value, expected)`.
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
        if let Err(spacemanip_model::Error::InvalidParameter {
            name,
            value,
            expected,
        }) = self.plant.validate()
        {
            return fail(format!("plant.{name}"), fmt_num(value), expected);
        }
        if let Err(spacemanip_control::Error::InvalidGain {
            name,
            value,
            expected,
        }) = self.controller.validate()
        {
            return fail(format!("controller.{name}"), fmt_num(value), expected);
        }
        let (nv, nu) = (U6::DIM, U11::DIM);
        section("uncertainty", self.uncertainty.validate(nv, nu))?;
        let d = &self.disturbance;
        if let Err(e) = d.validate(Model::FORCE_DIM) {
            return fail(format!("disturbance.{}", e.key), e.value, e.expected);
        }
        if let Err((name, value)) = self.trajectory.validate() {
            return fail(
                format!("trajectory.{name}"),
                fmt_num(value),
                "a finite number",
            );
        }
        section("initial", self.initial.validate(COORDINATES, COORDINATES))?;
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
    /// diagnostics: the TSM law's, else the paper's 0.01.
    pub fn boundary_layer(&self) -> f64 {
        self.gains().map_or(Gains::paper().eps, |g| g.eps)
    }

    /// The checkpoints of the summary inside `(0, t_end]`.
    pub fn checkpoints(&self) -> Vec<f64> {
        [1.0, 3.0, 10.0, 25.0]
            .into_iter()
            .filter(|&t| t <= self.integrator.t_end)
            .collect()
    }

    /// Builds run `run` (0 for a single simulation): draws the model error, the force and
    /// the initial perturbation from streams seeded by `(seed, run, purpose)`.
    ///
    /// # Errors
    /// Replay files that cannot be read or parsed.
    pub fn build(&self, base: &Path, run: u64) -> Result<Built, InputError> {
        self.build_draws(base, Draws::all(run))
    }

    /// As [`Scenario::build`], with a run index per random stream (Monte Carlo runs that
    /// redraw only some of the draws keep index 0 for the others).
    ///
    /// # Errors
    /// As [`Scenario::build`].
    pub fn build_draws(&self, base: &Path, draws: Draws) -> Result<Built, InputError> {
        let model = Model::new(self.plant).expect("validated");
        let controller = self.controller.build().expect("validated");
        let uncertainty = self.uncertainty.uncertainty(
            U6::name(),
            U11::name(),
            &mut rng_for(self.seed, draws.uncertainty, Stream::Uncertainty),
        );
        let t_end = self.integrator.t_end;
        let force: ForceSignal = match self.disturbance.process().expect("validated") {
            Some(process) => {
                process.realise(t_end, &mut rng_for(self.seed, draws.force, Stream::Force))
            }
            None => crate::config::replay::read_force_csv(
                &self.replay_path(base).expect("validated"),
                Model::FORCE_DIM,
            )?,
        };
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
            closed_loop,
            x0,
            method: self.integrator.method(),
            options: self.integrator.options(self.checkpoints()),
        })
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
            if let Some(best) = crate::config::error::nearest(other, &known) {
                message = format!("{message}; did you mean `{best}`?");
            }
            Err(schema("controller.kind".into(), message))
        }
    }
}

/// A section's [`InvalidConfig`] with its key prefixed by the section.
fn section(name: &str, r: Result<(), InvalidConfig>) -> Invalid {
    r.map_err(|e| (format!("{name}.{}", e.key), e.value, e.expected))
}

/// The tables of a scenario.
const SECTIONS: [&str; 8] = [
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

type Invalid = Result<(), (String, String, String)>;

fn fail(key: impl Into<String>, value: impl Into<String>, expected: impl Into<String>) -> Invalid {
    Err((key.into(), value.into(), expected.into()))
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
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The key path of a deserialisation error in the section `prefix` (`""`: the file), as
/// [`InputError::schema`] will name it.
fn schema_key(prefix: &str, e: &serde_path_to_error::Error<toml::de::Error>) -> String {
    let key = crate::config::error::prefixed(prefix, &e.path().to_string());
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
    let key = key.split([' ', '[']).next().unwrap_or(key);
    overrides.iter().rev().find(|ov| {
        let Some((k, _)) = ov.split_once('=') else {
            return false;
        };
        let k = k.trim();
        !k.is_empty()
            && (k == key
                || key.strip_prefix(k).is_some_and(|r| r.starts_with('.'))
                || k.strip_prefix(key).is_some_and(|r| r.starts_with('.')))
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

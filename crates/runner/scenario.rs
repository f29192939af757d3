//! Scenario files: TOML with every parameter of the paper under named sections. Every field
//! has a documented default (docs/scenario.md); unknown keys are errors.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use spacemanip_control::{Gains, Law, Tsm, Uncertainty};
use spacemanip_disturbance::{ForceProcess, ForceSignal, Increment};
use spacemanip_model::{Mat6, Mat6x11, Model, Params, Vec6};
use spacemanip_sim::{
    ClosedLoop, Controller, Method, OnUnstable, Options, PaperTrajectory, StabilityGuard, State,
    ThrusterMode,
};

use crate::error::{InputError, find_key_line, fmt_num};
use crate::seeds::{Stream, rng_for};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name, used for the default output directory `runs/<name>/`.
    pub name: String,
    /// Seed of every random draw (force, model error, initial state perturbation).
    pub seed: u64,
    /// The plant.
    pub plant: PlantCfg,
    /// The controller.
    pub controller: ControllerCfg,
    /// Model error (27).
    pub uncertainty: UncertaintyCfg,
    /// End-effector force (24).
    pub disturbance: DisturbanceCfg,
    /// Desired trajectory (26).
    pub trajectory: TrajectoryCfg,
    /// Initial state.
    pub initial: InitialCfg,
    /// Integrator.
    pub integrator: IntegratorCfg,
    /// Outputs.
    pub output: OutputCfg,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "scenario".into(),
            seed: 1,
            plant: PlantCfg::default(),
            controller: ControllerCfg::default(),
            uncertainty: UncertaintyCfg::default(),
            disturbance: DisturbanceCfg::default(),
            trajectory: TrajectoryCfg::default(),
            initial: InitialCfg::default(),
            integrator: IntegratorCfg::default(),
            output: OutputCfg::default(),
        }
    }
}

/// `[plant]`: the model parameters of Section 4 and the thruster post-processing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantCfg {
    /// Arm mounting point `(p1, p2)` in the spacecraft frame `[m]`.
    pub mount: [f64; 2],
    /// Link lengths `[m]`.
    pub l: [f64; 3],
    /// Joint-to-centre-of-mass distances `[m]` (default mid-link).
    pub lc: [f64; 3],
    /// Spacecraft mass `[kg]`.
    pub m0: f64,
    /// Spacecraft inertia `[kg·m²]`.
    pub i0: f64,
    /// Link masses `[kg]`.
    pub m: [f64; 3],
    /// Link inertias about their centres of mass `[kg·m²]`.
    pub i: [f64; 3],
    /// Thruster moment arm ω of (25) `[m]`.
    pub thruster_arm: f64,
    /// `"clip-and-double"` (paper) or `"bidirectional"`.
    pub thrusters: ThrusterKind,
}

impl Default for PlantCfg {
    fn default() -> Self {
        let p = Params::default();
        Self {
            mount: p.mount,
            l: p.l,
            lc: p.lc,
            m0: p.m0,
            i0: p.i0,
            m: p.m,
            i: p.i,
            thruster_arm: p.thruster_arm,
            thrusters: ThrusterKind::ClipAndDouble,
        }
    }
}

/// Thruster post-processing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThrusterKind {
    /// `v < 0 → 0`, else `2v`.
    ClipAndDouble,
    /// Unchanged.
    Bidirectional,
}

/// Controller family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's TSM law.
    Tsm,
    /// Transposed-Jacobian PD baseline.
    TransposePd,
    /// Inverse-Jacobian computed-torque baseline.
    ComputedTorque,
}

/// Law of the TSM controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// (20).
    BoundaryLayer,
    /// (15).
    Sign,
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerCfg {
    /// `"tsm"`, `"transpose-pd"` or `"computed-torque"`.
    pub kind: ControllerKind,
    /// `"boundary-layer"` (20) or `"sign"` (15).
    pub law: LawKind,
    /// ω0 of (12).
    pub omega0: f64,
    /// ω1 of (12).
    pub omega1: f64,
    /// α1 of (12).
    pub alpha1: f64,
    /// ε of (20).
    pub eps: f64,
    /// c' of Theorem 1.
    pub c_prime: f64,
    /// c0 of (15).
    pub c0: f64,
    /// a of (7).
    pub a: f64,
    /// b1 of (8).
    pub b1: f64,
    /// b2 of (8).
    pub b2: f64,
    /// w1 of (14).
    pub w1: f64,
    /// w2 of (14).
    pub w2: f64,
    /// F_bound of α (2) `[N]`.
    pub f_bound: f64,
    /// Baselines: proportional gain.
    pub kp: f64,
    /// Baselines: derivative gain.
    pub kd: f64,
}

impl Default for ControllerCfg {
    fn default() -> Self {
        let g = Gains::paper();
        Self {
            kind: ControllerKind::Tsm,
            law: LawKind::BoundaryLayer,
            omega0: g.omega0,
            omega1: g.omega1,
            alpha1: g.alpha1,
            eps: g.eps,
            c_prime: g.c_prime,
            c0: g.c0,
            a: g.a,
            b1: g.b1,
            b2: g.b2,
            w1: g.w1,
            w2: g.w2,
            f_bound: 1.0,
            kp: 25.0,
            kd: 10.0,
        }
    }
}

/// `[uncertainty]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UncertaintyCfg {
    /// Standard deviation of each element of ΔJ, ΔB (27).
    pub sigma: f64,
    /// Explicit ΔJ (6 rows of 6), replacing the draw.
    #[serde(rename = "dJ", skip_serializing_if = "Option::is_none")]
    pub dj: Option<Vec<Vec<f64>>>,
    /// Explicit ΔB (6 rows of 11), replacing the draw.
    #[serde(rename = "dB", skip_serializing_if = "Option::is_none")]
    pub db: Option<Vec<Vec<f64>>>,
}

impl Default for UncertaintyCfg {
    fn default() -> Self {
        Self {
            sigma: 0.1,
            dj: None,
            db: None,
        }
    }
}

/// Force kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceKind {
    /// (24) with Brownian η.
    Brownian,
    /// A constant force `f0`.
    Constant,
    /// Replay of a CSV of `t, F1, F2`.
    Replay,
}

/// Brownian increment modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IncrementKind {
    /// `√t X h_F`.
    Paper,
    /// `√h_F X`.
    Wiener,
    /// `√t √h_F X`.
    ScaledWiener,
}

/// `[disturbance]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceCfg {
    /// `"brownian"`, `"constant"` or `"replay"`.
    pub kind: ForceKind,
    /// Brownian increments.
    pub increment: IncrementKind,
    /// Mean force of (24) `[N]`.
    pub mean: [f64; 2],
    /// Force grid step `[s]`.
    pub h_f: f64,
    /// Constant force `[N]`.
    pub f0: [f64; 2],
    /// Replay file (CSV with header `t,F1,F2`), relative to the scenario file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

impl Default for DisturbanceCfg {
    fn default() -> Self {
        Self {
            kind: ForceKind::Brownian,
            increment: IncrementKind::Paper,
            mean: [0.3, 0.5],
            h_f: 1e-3,
            f0: [0.3, 0.5],
            file: None,
        }
    }
}

/// `[trajectory]`: the parameters of (26).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryCfg {
    /// `[m]`.
    pub x_e0: f64,
    /// `[m]`.
    pub y_e0: f64,
    /// `[rad]`.
    pub phi3: f64,
    /// `[m/s]`.
    pub speed: f64,
    /// `[m]`.
    pub amp: f64,
    /// `[1/s²]`.
    pub chirp: f64,
}

impl Default for TrajectoryCfg {
    fn default() -> Self {
        let t = PaperTrajectory::default();
        Self {
            x_e0: t.x_e0,
            y_e0: t.y_e0,
            phi3: t.phi3,
            speed: t.speed,
            amp: t.amp,
            chirp: t.chirp,
        }
    }
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialCfg {
    /// `q(0)` `[m, m, rad, rad, rad, rad]`.
    pub q: Vec<f64>,
    /// `q̇(0)`.
    pub qd: Vec<f64>,
    /// Standard deviation of a seeded perturbation added to `q(0)` (0: none).
    pub q_sigma: f64,
}

impl Default for InitialCfg {
    fn default() -> Self {
        Self {
            q: vec![0.0, 0.0, 0.0, -0.458, 2.19, -0.161],
            qd: vec![0.0; 6],
            q_sigma: 0.0,
        }
    }
}

/// Integrator method names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodKind {
    /// Fixed-step RK4.
    Rk4,
    /// Adaptive Rosenbrock–W (ROS34PW2).
    Rosenbrock,
}

/// What to do when the fixed step is unstable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnUnstableKind {
    /// Refuse / stop.
    Error,
    /// Run on, record a warning.
    Warn,
    /// Do not check.
    Ignore,
}

/// `[integrator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorCfg {
    /// `"rk4"` or `"rosenbrock"`.
    pub method: MethodKind,
    /// Final time `[s]`.
    pub t_end: f64,
    /// RK4 step `[s]`.
    pub dt: f64,
    /// Zero-order-hold period of the controller `[s]` (absent: continuous).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_dt: Option<f64>,
    /// Rosenbrock relative tolerance.
    pub rtol: f64,
    /// Rosenbrock absolute tolerance.
    pub atol: f64,
    /// Rosenbrock largest step `[s]`.
    pub h_max: f64,
    /// Rosenbrock: accepted steps between Jacobian refreshes.
    pub jacobian_reuse: u32,
    /// `"error"`, `"warn"` or `"ignore"`.
    pub on_unstable: OnUnstableKind,
    /// Period of the stability checks `[s]`.
    pub guard_interval: f64,
}

impl Default for IntegratorCfg {
    fn default() -> Self {
        Self {
            method: MethodKind::Rosenbrock,
            t_end: 25.0,
            dt: 5e-6,
            control_dt: None,
            rtol: Method::ROSENBROCK_RTOL,
            atol: Method::ROSENBROCK_ATOL,
            h_max: Method::ROSENBROCK_H_MAX,
            jacobian_reuse: Method::ROSENBROCK_JACOBIAN_REUSE,
            on_unstable: OnUnstableKind::Error,
            guard_interval: 0.25,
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
    pub closed_loop: ClosedLoop,
    /// Its initial state.
    pub x0: State,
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
        let scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let key = schema_key(&e);
                located(overrides, &key, |from_file| {
                    InputError::schema(path, if from_file { text } else { "" }, e)
                })
            })?;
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
            crate::output::read_force_csv(&file)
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

    /// Range checks that the types cannot express, for every field whether or not the
    /// configured controller, force or integrator uses it. Returns `(key, value, expected)`.
    fn validate(&self) -> Result<(), (String, String, String)> {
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
        }) = self.params().validate()
        {
            return fail(format!("plant.{name}"), fmt_num(value), expected);
        }
        let c = &self.controller;
        // The TSM gains are checked for every kind: the monitor uses `eps` for all of them.
        if let Err(spacemanip_control::Error::InvalidGain {
            name,
            value,
            expected,
        }) = self.gains().validate()
        {
            if name == "b1 + b2" {
                return fail(
                    "controller.b2",
                    fmt_num(c.b2),
                    format!(
                        "0 <= b1 + b2 < a (b1 + b2 = {}, a = {})",
                        fmt_num(value),
                        fmt_num(c.a)
                    ),
                );
            }
            return fail(format!("controller.{name}"), fmt_num(value), expected);
        }
        number("controller.kp", c.kp, c.kp >= 0.0, "a finite gain >= 0")?;
        number("controller.kd", c.kd, c.kd >= 0.0, "a finite gain >= 0")?;
        number(
            "controller.f_bound",
            c.f_bound,
            c.f_bound >= 0.0,
            "a finite force bound >= 0 [N]",
        )?;
        let u = &self.uncertainty;
        number(
            "uncertainty.sigma",
            u.sigma,
            u.sigma >= 0.0,
            "a finite standard deviation >= 0",
        )?;
        check_matrix("uncertainty.dJ", u.dj.as_deref(), 6, 6)?;
        check_matrix("uncertainty.dB", u.db.as_deref(), 6, 11)?;
        let d = &self.disturbance;
        number(
            "disturbance.h_f",
            d.h_f,
            d.h_f > 0.0,
            "a finite grid step > 0 [s]",
        )?;
        finite_all("disturbance.mean", &d.mean, "finite force components [N]")?;
        finite_all("disturbance.f0", &d.f0, "finite force components [N]")?;
        match &d.file {
            None if d.kind == ForceKind::Replay => {
                return fail(
                    "disturbance.file",
                    "(absent)",
                    "a CSV file of t,F1,F2 when kind = \"replay\"",
                );
            }
            Some(f) if f.as_os_str().is_empty() => {
                return fail("disturbance.file", "\"\"", "a CSV file of t,F1,F2");
            }
            _ => {}
        }
        let t = &self.trajectory;
        for (k, v) in [
            ("trajectory.x_e0", t.x_e0),
            ("trajectory.y_e0", t.y_e0),
            ("trajectory.phi3", t.phi3),
            ("trajectory.speed", t.speed),
            ("trajectory.amp", t.amp),
            ("trajectory.chirp", t.chirp),
        ] {
            number(k, v, true, "a finite number")?;
        }
        let i = &self.initial;
        for (k, v) in [("initial.q", &i.q), ("initial.qd", &i.qd)] {
            if v.len() != 6 {
                return fail(
                    k,
                    format!("{} numbers", v.len()),
                    "6 numbers (x_c, y_c, θ, y1, y2, y3)",
                );
            }
            finite_all(k, v, "finite numbers")?;
        }
        number(
            "initial.q_sigma",
            i.q_sigma,
            i.q_sigma >= 0.0,
            "a finite standard deviation >= 0",
        )?;
        let g = &self.integrator;
        number(
            "integrator.t_end",
            g.t_end,
            g.t_end > 0.0,
            "a finite time > 0 [s]",
        )?;
        let within = format!("<= t_end = {} [s]", fmt_num(g.t_end));
        number(
            "integrator.dt",
            g.dt,
            g.dt > 0.0 && g.dt <= g.t_end,
            &format!("0 < dt {within}"),
        )?;
        if let Some(cdt) = g.control_dt {
            number(
                "integrator.control_dt",
                cdt,
                cdt > 0.0 && cdt <= g.t_end,
                &format!("0 < control_dt {within}"),
            )?;
        }
        for (k, v) in [("integrator.rtol", g.rtol), ("integrator.atol", g.atol)] {
            number(k, v, v > 0.0 && v < 1.0, "a tolerance in (0, 1)")?;
        }
        number(
            "integrator.h_max",
            g.h_max,
            g.h_max > 0.0,
            "a finite step > 0 [s]",
        )?;
        if g.jacobian_reuse == 0 {
            return fail("integrator.jacobian_reuse", "0", "an integer >= 1");
        }
        number(
            "integrator.guard_interval",
            g.guard_interval,
            g.guard_interval > 0.0,
            "a finite period > 0 [s]",
        )?;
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

    /// The model parameters.
    pub fn params(&self) -> Params {
        let p = &self.plant;
        Params {
            mount: p.mount,
            l: p.l,
            lc: p.lc,
            m0: p.m0,
            i0: p.i0,
            m: p.m,
            i: p.i,
            thruster_arm: p.thruster_arm,
        }
    }

    /// The TSM gains.
    pub fn gains(&self) -> Gains {
        let c = &self.controller;
        Gains {
            omega0: c.omega0,
            omega1: c.omega1,
            alpha1: c.alpha1,
            eps: c.eps,
            c_prime: c.c_prime,
            c0: c.c0,
            a: c.a,
            b1: c.b1,
            b2: c.b2,
            w1: c.w1,
            w2: c.w2,
            law: match c.law {
                LawKind::BoundaryLayer => Law::BoundaryLayer,
                LawKind::Sign => Law::Sign,
            },
        }
    }

    /// The integrator.
    pub fn method(&self) -> Method {
        let g = &self.integrator;
        match g.method {
            MethodKind::Rk4 => Method::Rk4 {
                dt: g.dt,
                control_dt: g.control_dt,
            },
            MethodKind::Rosenbrock => Method::Rosenbrock {
                rtol: g.rtol,
                atol: g.atol,
                h_max: g.h_max,
                control_dt: g.control_dt,
                jacobian_reuse: g.jacobian_reuse,
            },
        }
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
        let model = Model::new(self.params()).expect("validated");
        let controller = match self.controller.kind {
            ControllerKind::Tsm => Controller::Tsm(Tsm::new(self.gains()).expect("validated")),
            ControllerKind::TransposePd => Controller::TransposePd {
                kp: self.controller.kp,
                kd: self.controller.kd,
            },
            ControllerKind::ComputedTorque => Controller::ComputedTorque {
                kp: self.controller.kp,
                kd: self.controller.kd,
            },
        };
        let mut uncertainty = Uncertainty::<6, 11>::draw(
            self.uncertainty.sigma,
            &mut rng_for(self.seed, draws.uncertainty, Stream::Uncertainty),
        );
        if let Some(dj) = &self.uncertainty.dj {
            uncertainty.dj = Mat6::from_fn(|r, c| dj[r][c]);
        }
        if let Some(db) = &self.uncertainty.db {
            uncertainty.db = Mat6x11::from_fn(|r, c| db[r][c]);
        }
        let t_end = self.integrator.t_end;
        let d = &self.disturbance;
        let force: ForceSignal = match d.kind {
            ForceKind::Brownian => {
                let inc = match d.increment {
                    IncrementKind::Paper => Increment::Paper,
                    IncrementKind::Wiener => Increment::Wiener,
                    IncrementKind::ScaledWiener => Increment::ScaledWiener,
                };
                ForceProcess::brownian(d.mean, inc, d.h_f)
                    .expect("validated")
                    .realise(t_end, &mut rng_for(self.seed, draws.force, Stream::Force))
            }
            ForceKind::Constant => ForceSignal::Constant(d.f0),
            ForceKind::Replay => {
                crate::output::read_force_csv(&self.replay_path(base).expect("validated"))?
            }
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
        let t = &self.trajectory;
        let trajectory = PaperTrajectory {
            x_e0: t.x_e0,
            y_e0: t.y_e0,
            phi3: t.phi3,
            speed: t.speed,
            amp: t.amp,
            chirp: t.chirp,
        };
        let thrusters = match self.plant.thrusters {
            ThrusterKind::ClipAndDouble => ThrusterMode::ClipAndDouble,
            ThrusterKind::Bidirectional => ThrusterMode::Bidirectional,
        };
        let (closed_loop, x0) = ClosedLoop::new(
            model,
            controller,
            uncertainty,
            trajectory,
            force,
            self.controller.f_bound,
            thrusters,
            &q0,
            &qd0,
        );
        let options = Options {
            t_end,
            stop_times: self.checkpoints(),
            guard: StabilityGuard {
                on_unstable: match self.integrator.on_unstable {
                    OnUnstableKind::Error => OnUnstable::Error,
                    OnUnstableKind::Warn => OnUnstable::Warn,
                    OnUnstableKind::Ignore => OnUnstable::Ignore,
                },
                interval: self.integrator.guard_interval,
            },
        };
        Ok(Built {
            closed_loop,
            x0,
            method: self.method(),
            options,
        })
    }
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

/// Every element finite; names the first bad one as `key[i]`.
fn finite_all(key: &str, values: &[f64], expected: &str) -> Invalid {
    match values.iter().position(|x| !x.is_finite()) {
        Some(k) => fail(format!("{key}[{k}]"), fmt_num(values[k]), expected),
        None => Ok(()),
    }
}

/// The directory of the scenario file (relative paths inside it are relative to it).
pub fn base_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The key path of a deserialisation error, as [`InputError::schema`] will name it.
fn schema_key(e: &serde_path_to_error::Error<toml::de::Error>) -> String {
    let key = e.path().to_string();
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

fn check_matrix(
    key: &str,
    m: Option<&[Vec<f64>]>,
    rows: usize,
    cols: usize,
) -> Result<(), (String, String, String)> {
    let Some(m) = m else { return Ok(()) };
    let expected = format!("{rows} rows of {cols} finite numbers");
    if m.len() != rows {
        return Err((key.into(), format!("{} rows", m.len()), expected));
    }
    for (r, row) in m.iter().enumerate() {
        if row.len() != cols {
            return Err((
                format!("{key}[{r}]"),
                format!("{} numbers", row.len()),
                expected,
            ));
        }
        if let Some(c) = row.iter().position(|x| !x.is_finite()) {
            return Err((format!("{key}[{r}][{c}]"), fmt_num(row[c]), expected));
        }
    }
    Ok(())
}

impl Scenario {
    /// Short name of the configured controller.
    pub fn controller_name(&self) -> &'static str {
        match self.controller.kind {
            ControllerKind::Tsm => "tsm",
            ControllerKind::TransposePd => "transpose-pd",
            ControllerKind::ComputedTorque => "computed-torque",
        }
    }
}

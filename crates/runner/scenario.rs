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

use crate::error::InputError;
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
            rtol: 1e-6,
            atol: 1e-10,
            h_max: 1e-3,
            jacobian_reuse: 8,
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

impl Scenario {
    /// Loads `path`, applies `--set` overrides, validates.
    ///
    /// # Errors
    /// [`InputError`] naming the file, the key, the line, the value and what was expected.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
        Self::from_text(&text, path, overrides)
    }

    /// As [`Scenario::load`], from text.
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
        let scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| InputError::schema(path, text, e))?;
        scenario.validate().map_err(|(key, value, expected)| {
            InputError::invalid(path, text, &key, &value, &expected)
        })?;
        Ok(scenario)
    }

    /// Range checks that the types cannot express. Returns `(key, value, expected)`.
    fn validate(&self) -> Result<(), (String, String, String)> {
        let err = |k: &str, v: String, e: &str| Err((k.to_string(), v, e.to_string()));
        let params = self.params();
        if let Err(spacemanip_model::Error::InvalidParameter {
            name,
            value,
            expected,
        }) = params.validate()
        {
            return err(&format!("plant.{name}"), value.to_string(), expected);
        }
        let c = &self.controller;
        if c.kind == ControllerKind::Tsm {
            if let Err(spacemanip_control::Error::InvalidGain {
                name,
                value,
                expected,
            }) = self.gains().validate()
            {
                let key = if name == "b1 + b2" {
                    "controller.b2".to_string()
                } else {
                    format!("controller.{name}")
                };
                return err(&key, value.to_string(), expected);
            }
        } else {
            for (k, v) in [("controller.kp", c.kp), ("controller.kd", c.kd)] {
                if !(v.is_finite() && v >= 0.0) {
                    return err(k, v.to_string(), "a finite gain >= 0");
                }
            }
        }
        if !(c.f_bound.is_finite() && c.f_bound >= 0.0) {
            return err(
                "controller.f_bound",
                c.f_bound.to_string(),
                "a finite force bound >= 0 [N]",
            );
        }
        let u = &self.uncertainty;
        if !(u.sigma.is_finite() && u.sigma >= 0.0) {
            return err(
                "uncertainty.sigma",
                u.sigma.to_string(),
                "a finite standard deviation >= 0",
            );
        }
        check_matrix("uncertainty.dJ", u.dj.as_deref(), 6, 6)?;
        check_matrix("uncertainty.dB", u.db.as_deref(), 6, 11)?;
        let d = &self.disturbance;
        if !(d.h_f.is_finite() && d.h_f > 0.0) {
            return err(
                "disturbance.h_f",
                d.h_f.to_string(),
                "a finite grid step > 0 [s]",
            );
        }
        for (k, v) in [("disturbance.mean", d.mean), ("disturbance.f0", d.f0)] {
            if !v.iter().all(|x| x.is_finite()) {
                return err(k, format!("{v:?}"), "two finite force components [N]");
            }
        }
        if d.kind == ForceKind::Replay && d.file.is_none() {
            return err(
                "disturbance.file",
                "(absent)".into(),
                "a CSV file of t,F1,F2 when kind = \"replay\"",
            );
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
            if !v.is_finite() {
                return err(k, v.to_string(), "a finite number");
            }
        }
        let i = &self.initial;
        for (k, v) in [("initial.q", &i.q), ("initial.qd", &i.qd)] {
            if v.len() != 6 {
                return err(k, format!("{v:?}"), "6 numbers (x_c, y_c, θ, y1, y2, y3)");
            }
            if !v.iter().all(|x| x.is_finite()) {
                return err(k, format!("{v:?}"), "finite numbers");
            }
        }
        if !(i.q_sigma.is_finite() && i.q_sigma >= 0.0) {
            return err(
                "initial.q_sigma",
                i.q_sigma.to_string(),
                "a finite standard deviation >= 0",
            );
        }
        let g = &self.integrator;
        if !(g.t_end.is_finite() && g.t_end > 0.0) {
            return err(
                "integrator.t_end",
                g.t_end.to_string(),
                "a finite time > 0 [s]",
            );
        }
        if !(g.dt.is_finite() && g.dt > 0.0 && g.dt <= g.t_end) {
            return err("integrator.dt", g.dt.to_string(), "0 < dt <= t_end [s]");
        }
        if let Some(c) = g.control_dt
            && !(c.is_finite() && c > 0.0 && c <= g.t_end)
        {
            return err(
                "integrator.control_dt",
                c.to_string(),
                "0 < control_dt <= t_end [s]",
            );
        }
        for (k, v) in [("integrator.rtol", g.rtol), ("integrator.atol", g.atol)] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return err(k, v.to_string(), "a tolerance in (0, 1)");
            }
        }
        if !(g.h_max.is_finite() && g.h_max > 0.0) {
            return err(
                "integrator.h_max",
                g.h_max.to_string(),
                "a finite step > 0 [s]",
            );
        }
        if g.jacobian_reuse == 0 {
            return err("integrator.jacobian_reuse", "0".into(), "an integer >= 1");
        }
        if !(g.guard_interval.is_finite() && g.guard_interval > 0.0) {
            return err(
                "integrator.guard_interval",
                g.guard_interval.to_string(),
                "a finite period > 0 [s]",
            );
        }
        let o = &self.output;
        if !(o.record_interval.is_finite() && o.record_interval > 0.0) {
            return err(
                "output.record_interval",
                o.record_interval.to_string(),
                "a finite interval > 0 [s]",
            );
        }
        if self.name.is_empty() || self.name.contains(['/', '\\']) || self.name.starts_with('.') {
            return err(
                "name",
                format!("{:?}", self.name),
                "a non-empty name without path separators",
            );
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
            &mut rng_for(self.seed, run, Stream::Uncertainty),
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
                    .realise(t_end, &mut rng_for(self.seed, run, Stream::Force))
            }
            ForceKind::Constant => ForceSignal::Constant(d.f0),
            ForceKind::Replay => {
                let file = base.join(d.file.as_ref().expect("validated"));
                crate::output::read_force_csv(&file)?
            }
        };
        let mut q0 = Vec6::from_column_slice(&self.initial.q);
        if self.initial.q_sigma > 0.0 {
            use rand_distr::Distribution;
            let mut rng = rng_for(self.seed, run, Stream::Initial);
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
            return Err((format!("{key}[{r}][{c}]"), row[c].to_string(), expected));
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

//! URDF robot scenarios: the `[robot]` section and the `[[task]]` list, resolved against
//! the URDF when the scenario loads, so that every bad input — a file, a frame, a thruster,
//! the task's size, a trajectory table, a singular task Jacobian at `q(0)` — is refused
//! before anything runs, with the key and its line.

// The errors of loading, once per scenario: their size does not matter.
#![allow(clippy::result_large_err)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Dyn};
use spacemanip_model::multibody::urdf::Visual;
use spacemanip_model::multibody::{Model as Multibody, RootJoint};
use spacemanip_model::robot::{Robot, RobotError, RobotSpec, TaskCoordinate};
use spacemanip_model::{Plant, TaskReference, so3};
use spacemanip_sim::{BlockShape, PlanError, Table, TaskTrajectory, TrajectoryPlan};

use crate::error::{InputError, fmt_num};
use crate::scenario::Scenario;

/// The largest trajectory table read (bytes) and its rows.
const MAX_TABLE_BYTES: u64 = 64 << 20;
const MAX_TABLE_ROWS: usize = 1_000_000;

/// A tabulated trajectory: times and one column per value.
/// A robot scenario resolved against its URDF (kept beside the scenario, not serialised).
#[derive(Debug, Clone)]
pub struct ResolvedRobot {
    /// The robot (the exact model; model errors are drawn per run).
    pub robot: Robot,
    /// Each task coordinate's desired trajectory, checked (with a `csv` kind's table).
    pub trajectories: Vec<TrajectoryPlan>,
    /// `q(0)` (nq) before the seeded perturbation.
    pub q0: DVector<f64>,
    /// `v(0)` (nv).
    pub v0: DVector<f64>,
    /// The URDF file (mesh file names are relative to its folder).
    pub urdf: PathBuf,
    /// Each link with `<visual>` elements, by name, and its visuals (drawing only).
    pub visuals: Vec<(String, Vec<Visual>)>,
}

/// An error located at `key`: (key, message) for the caller to place in the file.
pub type Located = (String, InputError);

fn schema(key: impl Into<String>, message: impl Into<String>) -> Located {
    let key = key.into();
    (
        key.clone(),
        InputError::Schema {
            path: Default::default(),
            key,
            line: None,
            message: message.into(),
        },
    )
}

/// The shape of task coordinate `c` on a robot with root `root`.
pub fn shape(c: &TaskCoordinate, root: RootJoint) -> BlockShape {
    BlockShape {
        dim: c.dim(root),
        rotation: c.rotation_block(root).is_some(),
        planar_paper: match (c, root) {
            (TaskCoordinate::Position { .. }, RootJoint::Planar) => Some(false),
            (TaskCoordinate::BasePose, RootJoint::Planar) => Some(true),
            _ => None,
        },
    }
}

/// Resolves the robot of `sc` (which has a `[robot]` section) with files relative to `base`.
/// `q_given`, `qd_given`: whether the file (or `--set`) sets `initial.q`, `initial.qd`.
///
/// # Errors
/// The key and what is wrong with it (the caller adds the file and line).
pub fn resolve(
    sc: &Scenario,
    base: &Path,
    q_given: bool,
    qd_given: bool,
) -> Result<ResolvedRobot, Located> {
    let rc = sc.robot.as_ref().expect("a robot scenario");
    let urdf = base.join(&rc.urdf);
    if urdf.is_dir() {
        return Err((
            "robot.urdf".into(),
            InputError::File {
                path: urdf,
                message: "is a directory; expected a URDF file".into(),
            },
        ));
    }
    let urdf_error = |e: spacemanip_model::Error| {
        (
            "robot.urdf".to_string(),
            match e {
                // The model's message names the file already: name it once.
                spacemanip_model::Error::Io { message, .. } => InputError::Io {
                    path: urdf.clone(),
                    message,
                },
                e => InputError::File {
                    path: urdf.clone(),
                    message: e.to_string(),
                },
            },
        )
    };
    let mut parsed = spacemanip_model::multibody::urdf::read(&urdf).map_err(urdf_error)?;
    let visuals = parsed
        .links
        .iter()
        .filter(|l| !l.visuals.is_empty())
        .map(|l| (l.name.clone(), l.visuals.clone()))
        .collect();
    if let Some(bus) = &rc.bus {
        bus.mount(&mut parsed).map_err(|e| {
            let key = match e.key.as_str() {
                "" => "robot.bus".to_string(),
                k => format!("robot.bus.{k}"),
            };
            schema(key, e.message)
        })?;
    }
    let model = Multibody::from_urdf(&parsed, rc.root).map_err(urdf_error)?;
    let root = model.root();
    for (k, t) in rc.thruster.iter().enumerate() {
        if let Some(body) = &t.body
            && body != model.root_link()
        {
            return Err(schema(
                format!("robot.thruster[{k}].body"),
                format!(
                    "`{body}` is not the root body: thrusters act on the root link `{}` \
                     (position and direction in its frame); a thruster on another body is \
                     not modelled",
                    model.root_link()
                ),
            ));
        }
    }
    if sc.task.is_empty() {
        return Err(schema(
            "task",
            format!(
                "a robot scenario needs its task: [[task]] entries (position, orientation, \
                 base-pose, joint) adding up to nv = {}",
                model.nv()
            ),
        ));
    }
    let mut task = Vec::new();
    for (i, t) in sc.task.iter().enumerate() {
        task.push(
            t.coordinate()
                .map_err(|e| schema(format!("task[{i}].{}", e.key), e.to_string()))?,
        );
    }
    if let Some(name) = rc.stray_limit(&model) {
        return Err(schema(
            format!("robot.effort_limits.{name}"),
            format!("`{name}` is not one of the motors' joints"),
        ));
    }
    let (thrusters, motors) = rc.actuators(&model);
    let disturbance_frame = match &sc.disturbance.frame {
        Some(f) => f.clone(),
        None => task
            .iter()
            .find_map(|c| match c {
                TaskCoordinate::Position { frame } => Some(frame.clone()),
                _ => None,
            })
            .ok_or_else(|| {
                schema(
                    "disturbance.frame",
                    "absent: name the frame the force acts on (the task has no position to \
                     default to)",
                )
            })?,
    };
    let robot = Robot::new(RobotSpec {
        model,
        thrusters,
        thruster_mode: rc.thrusters,
        motors,
        task: task.clone(),
        disturbance_frame: disturbance_frame.clone(),
        controller_model: None,
    })
    .map_err(|e| {
        let key = match &e {
            RobotError::UnknownFrame { name, .. } => sc
                .task
                .iter()
                .position(|t| t.frame.as_deref() == Some(name))
                .map_or("disturbance.frame".to_string(), |i| {
                    format!("task[{i}].frame")
                }),
            RobotError::BadJoint { name, .. } => sc
                .task
                .iter()
                .position(|t| t.joint.as_deref() == Some(name))
                .map_or("robot.motors".to_string(), |i| format!("task[{i}].joint")),
            RobotError::TaskSize { .. } => "task".into(),
            RobotError::BadThruster { index, .. } => format!("robot.thruster[{index}]"),
            RobotError::BadMotor { joint, .. } => {
                if rc.effort_limits.contains_key(joint) {
                    format!("robot.effort_limits.{joint}")
                } else {
                    "robot.motors".into()
                }
            }
            RobotError::Other(_) => "robot".into(),
        };
        schema(key, e.to_string())
    })?;
    let robot = match rc.bus.as_ref().and_then(|b| b.size) {
        Some(size) => robot.with_base_half_extents(size.map(|e| 0.5 * e)),
        None => robot,
    };
    // Trajectories and their tables.
    let mut trajectories = Vec::new();
    for (i, (t, c)) in sc.task.iter().zip(&task).enumerate() {
        let plan = t
            .trajectory
            .plan(shape(c, root), |file, columns| {
                read_table(&base.join(file), columns)
            })
            .map_err(|e| match e {
                PlanError::Invalid(e) => (format!("task[{i}].{}", e.key), invalid(&e)),
                PlanError::Table(source) => (format!("task[{i}].trajectory.file"), source),
            })?;
        trajectories.push(plan);
    }
    // The initial state.
    let (nq, nv) = (robot.model().nq(), robot.model().nv());
    let init = &sc.initial;
    let q0 = if q_given {
        if init.base_position.is_some() || init.base_rotation.is_some() || !init.joints.is_empty() {
            return Err(schema(
                "initial.q",
                "given with base_position, base_rotation or joints: give either the whole q or \
                 those",
            ));
        }
        if init.q.len() != nq {
            return Err(invalid_key(
                "initial.q",
                format!("{} numbers", init.q.len()),
                format!("{nq} numbers ({})", robot.model().q_layout()),
            ));
        }
        DVector::from_column_slice(&init.q)
    } else {
        initial_configuration(robot.model(), init)?
    };
    if let Err(e) = robot.model().check_configuration(q0.as_slice()) {
        return Err(schema("initial.q", e.to_string()));
    }
    let v0 = if qd_given {
        if init.qd.len() != nv {
            return Err(invalid_key(
                "initial.qd",
                format!("{} numbers", init.qd.len()),
                format!("{nv} numbers ({})", robot.model().v_layout()),
            ));
        }
        DVector::from_column_slice(&init.qd)
    } else {
        DVector::zeros(nv)
    };
    if let Some(k) = v0.iter().position(|x| !x.is_finite()) {
        return Err(invalid_key(
            format!("initial.qd[{k}]"),
            fmt_num(v0[k]),
            "finite numbers".into(),
        ));
    }
    check_at_start(&robot, &q0, &v0)?;
    Ok(ResolvedRobot {
        robot,
        trajectories,
        q0,
        v0,
        urdf,
        visuals,
    })
}

fn invalid(e: &spacemanip_sim::InvalidConfig) -> InputError {
    InputError::Invalid {
        path: Default::default(),
        key: e.key.clone(),
        line: None,
        value: e.value.clone(),
        expected: e.expected.clone(),
    }
}

fn invalid_key(key: impl Into<String>, value: String, expected: String) -> Located {
    let key = key.into();
    (
        key.clone(),
        InputError::Invalid {
            path: Default::default(),
            key,
            line: None,
            value,
            expected,
        },
    )
}

/// The neutral configuration with the base pose and joints of `[initial]`.
fn initial_configuration(
    model: &Multibody,
    init: &spacemanip_sim::InitialConfig,
) -> Result<DVector<f64>, Located> {
    let mut q = model.neutral();
    let root = model.root();
    let finite = |key: &str, v: &[f64]| -> Result<(), Located> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(k) => Err(invalid_key(
                format!("{key}[{k}]"),
                fmt_num(v[k]),
                "finite numbers".into(),
            )),
            None => Ok(()),
        }
    };
    if let Some(p) = init.base_position {
        finite("initial.base_position", &p)?;
        match root {
            RootJoint::FreeFlyer => q.as_mut_slice()[0..3].copy_from_slice(&p),
            RootJoint::Planar if p[2] == 0.0 => q.as_mut_slice()[0..2].copy_from_slice(&p[..2]),
            _ => {
                return Err(invalid_key(
                    "initial.base_position",
                    format!("{p:?}"),
                    match root {
                        RootJoint::Planar => "[x, y, 0]: a planar base moves in its plane".into(),
                        _ => "nothing: a fixed base does not move".into(),
                    },
                ));
            }
        }
    }
    if let Some(r) = init.base_rotation {
        finite("initial.base_rotation", &r)?;
        match root {
            RootJoint::FreeFlyer => {
                let quat = nalgebra::UnitQuaternion::from_rotation_matrix(&so3::exp(&r.into()));
                q.as_mut_slice()[3..7].copy_from_slice(quat.coords.as_slice());
            }
            RootJoint::Planar if r[0] == 0.0 && r[1] == 0.0 => q[2] = r[2],
            _ => {
                return Err(invalid_key(
                    "initial.base_rotation",
                    format!("{r:?}"),
                    match root {
                        RootJoint::Planar => "[0, 0, θ]: a planar base turns about z".into(),
                        _ => "nothing: a fixed base does not move".into(),
                    },
                ));
            }
        }
    }
    for (name, &value) in &init.joints {
        let key = format!("initial.joints.{name}");
        let Some(j) = model.joint(name) else {
            return Err(schema(
                key,
                spacemanip_model::names::not_a_moving_joint(model, name),
            ));
        };
        if !value.is_finite() {
            return Err(invalid_key(key, fmt_num(value), "a finite number".into()));
        }
        q[j.idx_q] = value;
    }
    Ok(q)
}

/// At `q(0)` the task Jacobian must be invertible and `B` of full row rank: else the law
/// (9) cannot be evaluated — a bad task or actuator layout, refused with the number.
fn check_at_start(robot: &Robot, q0: &DVector<f64>, v0: &DVector<f64>) -> Result<(), Located> {
    let nv = robot.model().nv();
    let p0 = robot.task_value(q0.as_slice());
    let reference = TaskReference::<Dyn> {
        p: p0,
        p_dot: DVector::zeros(nv),
        p_ddot: DVector::zeros(nv),
    };
    let mut ws = robot.workspace();
    robot.evaluate(q0, v0, &reference, &mut ws);
    let j = robot.task(&ws).jacobian.clone();
    let rows: f64 = (0..nv).map(|r| j.row(r).norm()).product();
    let det = j.clone().lu().determinant().abs();
    let ratio = if rows > 0.0 { det / rows } else { 0.0 };
    if !(ratio > 1e-10) {
        return Err(schema(
            "task",
            format!(
                "the task Jacobian J(q0) is singular: |det J| / (product of its row norms) = \
                 {ratio:.3e} at q(0): these coordinates do not determine every velocity \
                 there (choose other coordinates or another q(0))"
            ),
        ));
    }
    let b: DMatrix<f64> = robot.actuation_matrix(&ws);
    let g = &b * b.transpose();
    let eig = g.symmetric_eigenvalues();
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    });
    let ratio = if hi > 0.0 { lo / hi } else { 0.0 };
    if !(ratio > 1e-12) {
        return Err(schema(
            "robot.thruster",
            format!(
                "B(q0) has not full row rank (smallest/largest eigenvalue of B Bᵀ = \
                 {ratio:.3e}): the thrusters and motors cannot produce every generalised \
                 force; the allocation (9) needs them to"
            ),
        ));
    }
    Ok(())
}

/// Reads a trajectory table: header `t,…` with `columns` value columns, then rows of
/// finite numbers with strictly increasing `t`, two or more.
fn read_table(path: &Path, columns: usize) -> Result<Table, InputError> {
    let meta = std::fs::metadata(path).map_err(|e| InputError::io(path, &e))?;
    if meta.is_dir() {
        return Err(InputError::File {
            path: path.to_path_buf(),
            message: "is a directory; expected a CSV table".into(),
        });
    }
    if meta.len() > MAX_TABLE_BYTES {
        return Err(InputError::File {
            path: path.to_path_buf(),
            message: format!("{} bytes; at most {MAX_TABLE_BYTES} read", meta.len()),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
    let expected = format!(
        "a header `t,…` with {columns} value column{}, then rows of {} finite numbers with \
         strictly increasing t (two or more)",
        if columns == 1 { "" } else { "s" },
        columns + 1
    );
    let bad = |key: String, line: u64, value: String| InputError::Invalid {
        path: path.to_path_buf(),
        key,
        line: Some(line as usize),
        value,
        expected: expected.clone(),
    };
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| bad("header".into(), 1, e.to_string()))?
        .clone();
    if header.len() != columns + 1 || header.get(0) != Some("t") {
        let got = header.iter().collect::<Vec<_>>().join(",");
        return Err(bad("header".into(), 1, format!("{got:?}")));
    }
    let (mut t, mut cols) = (Vec::new(), vec![Vec::new(); columns]);
    for (k, rec) in r.records().enumerate() {
        let row = format!("row {}", k + 1);
        let rec = rec.map_err(|e| bad(row.clone(), k as u64 + 2, e.to_string()))?;
        let line = rec.position().map_or(k as u64 + 2, |p| p.line());
        if k >= MAX_TABLE_ROWS {
            return Err(bad(row, line, format!("more than {MAX_TABLE_ROWS} rows")));
        }
        if rec.len() != columns + 1 {
            return Err(bad(row, line, format!("{} fields", rec.len())));
        }
        let mut nums = Vec::with_capacity(columns + 1);
        for (c, field) in rec.iter().enumerate() {
            match field.parse::<f64>() {
                Ok(x) if x.is_finite() => nums.push(x),
                _ => {
                    return Err(bad(
                        format!("{row}, {}", &header[c]),
                        line,
                        format!("{field:?}"),
                    ));
                }
            }
        }
        if let Some(&prev) = t.last()
            && !(nums[0] > prev)
        {
            return Err(bad(
                row,
                line,
                format!("t = {} after t = {}", fmt_num(nums[0]), fmt_num(prev)),
            ));
        }
        t.push(nums[0]);
        for (c, col) in cols.iter_mut().enumerate() {
            col.push(nums[c + 1]);
        }
    }
    if t.len() < 2 {
        return Err(bad("rows".into(), 2, format!("{} data rows", t.len())));
    }
    Ok((t, cols))
}

/// The desired trajectory of a robot scenario from the initial configuration `q0`.
pub fn trajectory(r: &ResolvedRobot, q0: &DVector<f64>) -> TaskTrajectory {
    let robot = &r.robot;
    let p0 = robot.task_value(q0.as_slice());
    let mut blocks = Vec::new();
    for ((offset, dim), plan) in robot.task_layout().into_iter().zip(&r.trajectories) {
        for (o, b) in plan.blocks(&p0.as_slice()[offset..offset + dim]) {
            blocks.push((offset + o, b));
        }
    }
    TaskTrajectory::new(robot.model().nv(), blocks)
}

/// A shared, resolved robot kept beside a scenario (equal whatever it holds: the scenario's
/// fields decide equality).
#[derive(Debug, Clone, Default)]
pub struct Cache(pub Option<Arc<ResolvedRobot>>);

impl PartialEq for Cache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

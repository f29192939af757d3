//! The extended task of a URDF robot as configuration: a scenario's `[[task]]` list, each
//! coordinate with its desired trajectory ([`TaskTrajectory`]), validated here once.

use nalgebra::Vector3;
use spacemanip_model::robot::TaskCoordinate;
use spacemanip_model::so3;

use crate::config::InvalidConfig;
use crate::task_trajectory::{BlockTrajectory, Profile, Spline};
use crate::trajectory::PaperTrajectory;

/// What a task coordinate measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum TaskKind {
    /// A frame origin's position (`frame`).
    Position,
    /// A frame's orientation (`frame`).
    Orientation,
    /// The root frame's position and orientation.
    BasePose,
    /// A joint's coordinate (`joint`).
    Joint,
}

/// How a task coordinate's desired value moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum TrajectoryKind {
    /// Its initial value plus `offset` (default 0). The default.
    #[default]
    Hold,
    /// A fixed `value`.
    Constant,
    /// A minimum-jerk quintic from the held value to `to` (absolute) or by `by`
    /// (relative), from `start` over `duration`.
    Quintic,
    /// `amplitude · (sin(2π frequency t + phase) − sin phase)` about the held value.
    Sinusoid,
    /// The paper's (26), for a planar end-effector position or a planar base pose.
    Paper,
    /// A CSV table `t,v1,…` (`file`), interpolated by a natural cubic spline.
    Csv,
}

/// A coordinate's trajectory: `kind` and its keys (see [`TrajectoryKind`]). A 3-D
/// orientation moves about a fixed axis: its vectors are rotation vectors (axis × angle,
/// world frame) applied to the held orientation, and its table is the angle about `axis`.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct TrajectoryConfig {
    /// The kind (default `hold`).
    pub kind: TrajectoryKind,
    /// Added to the initial value (hold, quintic's start, sinusoid's centre).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub offset: Option<Vec<f64>>,
    /// The value of `constant`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub value: Option<Vec<f64>>,
    /// Quintic's absolute target.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub to: Option<Vec<f64>>,
    /// Quintic's change.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub by: Option<Vec<f64>>,
    /// Quintic's start `[s]` (default 0).
    pub start: f64,
    /// Quintic's duration `[s]`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub duration: Option<f64>,
    /// Sinusoid's amplitude.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub amplitude: Option<Vec<f64>>,
    /// Sinusoid's frequency `[Hz]`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub frequency: Option<f64>,
    /// Sinusoid's phase `[rad]` (default 0).
    pub phase: f64,
    /// The CSV table, relative to the scenario file.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub file: Option<std::path::PathBuf>,
    /// The fixed axis of a 3-D orientation's table (world frame, normalised).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub axis: Option<[f64; 3]>,
    /// The paper's trajectory parameters (`paper`; default the paper's).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub paper: Option<PaperTrajectory>,
}

/// One `[[task]]` entry.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct TaskConfig {
    /// What it measures.
    pub kind: TaskKind,
    /// The frame of a position or orientation (a link or joint name).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub frame: Option<String>,
    /// The joint of a joint coordinate.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub joint: Option<String>,
    /// Its desired trajectory (default: hold the initial value).
    #[cfg_attr(feature = "serde", serde(default))]
    pub trajectory: TrajectoryConfig,
}

fn invalid(key: &str, value: impl Into<String>, expected: impl Into<String>) -> InvalidConfig {
    InvalidConfig::new(key, value, expected)
}

fn list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

impl TaskConfig {
    /// The model's task coordinate.
    ///
    /// # Errors
    /// [`InvalidConfig`] (`frame` or `joint`) for a missing or superfluous name.
    pub fn coordinate(&self) -> Result<TaskCoordinate, InvalidConfig> {
        let need = |key: &str, v: &Option<String>| {
            v.clone().ok_or_else(|| {
                invalid(
                    key,
                    "absent",
                    format!("the {key} name a `{:?}` coordinate measures", self.kind)
                        .to_lowercase(),
                )
            })
        };
        let refuse = |key: &str, v: &Option<String>| match v {
            Some(name) => Err(invalid(
                key,
                format!("{name:?}"),
                format!("no `{key}` for this kind of coordinate"),
            )),
            None => Ok(()),
        };
        Ok(match self.kind {
            TaskKind::Position => {
                refuse("joint", &self.joint)?;
                TaskCoordinate::Position {
                    frame: need("frame", &self.frame)?,
                }
            }
            TaskKind::Orientation => {
                refuse("joint", &self.joint)?;
                TaskCoordinate::Orientation {
                    frame: need("frame", &self.frame)?,
                }
            }
            TaskKind::BasePose => {
                refuse("frame", &self.frame)?;
                refuse("joint", &self.joint)?;
                TaskCoordinate::BasePose
            }
            TaskKind::Joint => {
                refuse("frame", &self.frame)?;
                TaskCoordinate::Joint {
                    joint: need("joint", &self.joint)?,
                }
            }
        })
    }
}

/// The shape of a coordinate's entries: `dim` in all, of which the last three are a 3-D
/// rotation (vector) if `rotation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockShape {
    /// Entries.
    pub dim: usize,
    /// Whether the last three are a 3-D orientation.
    pub rotation: bool,
    /// Whether it is a planar position (2) or planar base pose (3) (what `paper` accepts).
    pub planar_paper: Option<bool>,
}

impl TrajectoryConfig {
    /// Checks the keys of the kind against the coordinate's `shape`: lengths, finiteness,
    /// a positive duration, which keys the kind takes. Keys are named `trajectory.<key>`.
    ///
    /// # Errors
    /// [`InvalidConfig`] for the first offending key.
    pub fn validate(&self, shape: BlockShape) -> Result<(), InvalidConfig> {
        self.checked(shape).map(drop)
    }

    /// The coordinate's [`TrajectoryPlan`] for `shape`: the keys checked as
    /// [`TrajectoryConfig::validate`] does, then, for a `csv` kind, its table read by
    /// `read_table(file, columns)` ([`TrajectoryConfig::csv_columns`] value columns after
    /// `t`).
    ///
    /// # Errors
    /// [`PlanError::Invalid`] for the first offending key, [`PlanError::Table`] for the
    /// table's.
    pub fn plan<E>(
        &self,
        shape: BlockShape,
        read_table: impl FnOnce(&std::path::Path, usize) -> Result<Table, E>,
    ) -> Result<TrajectoryPlan, PlanError<E>> {
        let motion = match self.checked(shape).map_err(PlanError::Invalid)? {
            Checked::Paper { trajectory, base } => {
                return Ok(TrajectoryPlan {
                    shape,
                    course: Course::Paper { trajectory, base },
                });
            }
            Checked::Ready(motion) => motion,
            Checked::Table { file, axis } => Motion::Table {
                axis,
                table: read_table(file, Self::csv_columns(shape)).map_err(PlanError::Table)?,
            },
        };
        let offset = self.offset.clone().unwrap_or_else(|| vec![0.0; shape.dim]);
        Ok(TrajectoryPlan {
            shape,
            course: Course::Blocks { offset, motion },
        })
    }

    /// The checks of [`TrajectoryConfig::validate`], keeping what they found.
    fn checked(&self, shape: BlockShape) -> Result<Checked<'_>, InvalidConfig> {
        let dim = shape.dim;
        let vec = |key: &str, v: &Option<Vec<f64>>, required: bool| -> Result<(), InvalidConfig> {
            match v {
                None if required => Err(invalid(
                    &format!("trajectory.{key}"),
                    "absent",
                    format!("{dim} numbers for `kind = \"{}\"`", kind_name(self.kind)),
                )),
                None => Ok(()),
                Some(x) if x.len() != dim || !x.iter().all(|v| v.is_finite()) => Err(invalid(
                    &format!("trajectory.{key}"),
                    list(x),
                    format!(
                        "{dim} finite numbers (one per entry of the coordinate{})",
                        if shape.rotation {
                            "; rotations as rotation vectors [rad]"
                        } else {
                            ""
                        }
                    ),
                )),
                Some(_) => Ok(()),
            }
        };
        let unused = |key: &str, present: bool| {
            if present {
                Err(invalid(
                    &format!("trajectory.{key}"),
                    "given",
                    format!("no `{key}` with `kind = \"{}\"`", kind_name(self.kind)),
                ))
            } else {
                Ok(())
            }
        };
        vec("offset", &self.offset, false)?;
        let k = self.kind;
        unused(
            "value",
            k != TrajectoryKind::Constant && self.value.is_some(),
        )?;
        unused("to", k != TrajectoryKind::Quintic && self.to.is_some())?;
        unused("by", k != TrajectoryKind::Quintic && self.by.is_some())?;
        unused(
            "duration",
            k != TrajectoryKind::Quintic && self.duration.is_some(),
        )?;
        unused(
            "amplitude",
            k != TrajectoryKind::Sinusoid && self.amplitude.is_some(),
        )?;
        unused(
            "frequency",
            k != TrajectoryKind::Sinusoid && self.frequency.is_some(),
        )?;
        unused("file", k != TrajectoryKind::Csv && self.file.is_some())?;
        unused("axis", k != TrajectoryKind::Csv && self.axis.is_some())?;
        unused("paper", k != TrajectoryKind::Paper && self.paper.is_some())?;
        if !self.start.is_finite() {
            return Err(invalid(
                "trajectory.start",
                format!("{}", self.start),
                "a finite time [s]",
            ));
        }
        if !self.phase.is_finite() {
            return Err(invalid(
                "trajectory.phase",
                format!("{}", self.phase),
                "a finite phase [rad]",
            ));
        }
        let ready = |motion| Ok(Checked::Ready(motion));
        match k {
            TrajectoryKind::Hold => ready(Motion::Hold),
            TrajectoryKind::Constant => {
                vec("value", &self.value, true)?;
                ready(Motion::Constant(self.value.clone().unwrap_or_default()))
            }
            TrajectoryKind::Quintic => {
                let target = match (&self.to, &self.by) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            "trajectory.by",
                            "given with `to`",
                            "either `to` (absolute) or `by` (relative)",
                        ));
                    }
                    (None, None) => {
                        return Err(invalid(
                            "trajectory.to",
                            "absent",
                            "a target: `to` (absolute) or `by` (relative)",
                        ));
                    }
                    (Some(to), None) => {
                        vec("to", &self.to, false)?;
                        Target::To(to.clone())
                    }
                    (None, Some(by)) => {
                        vec("by", &self.by, false)?;
                        Target::By(by.clone())
                    }
                };
                match self.duration {
                    Some(duration) if duration.is_finite() && duration > 0.0 => {
                        ready(Motion::Quintic {
                            target,
                            profile: Profile::Quintic {
                                start: self.start,
                                duration,
                            },
                        })
                    }
                    other => Err(invalid(
                        "trajectory.duration",
                        other.map_or("absent".into(), |d| format!("{d}")),
                        "a duration > 0 [s]",
                    )),
                }
            }
            TrajectoryKind::Sinusoid => {
                vec("amplitude", &self.amplitude, true)?;
                match self.frequency {
                    Some(frequency) if frequency.is_finite() && frequency >= 0.0 => {
                        ready(Motion::Sinusoid {
                            amplitude: self.amplitude.clone().unwrap_or_default(),
                            profile: Profile::Sinusoid {
                                frequency,
                                phase: self.phase,
                            },
                        })
                    }
                    other => Err(invalid(
                        "trajectory.frequency",
                        other.map_or("absent".into(), |d| format!("{d}")),
                        "a frequency >= 0 [Hz]",
                    )),
                }
            }
            TrajectoryKind::Paper => {
                let Some(base) = shape.planar_paper else {
                    return Err(invalid(
                        "trajectory.kind",
                        "\"paper\"",
                        "the paper's (26) on a planar robot's end-effector position or base \
                         pose",
                    ));
                };
                let trajectory = self.paper.unwrap_or_default();
                if let Err((name, v)) = trajectory.validate() {
                    return Err(invalid(
                        &format!("trajectory.paper.{name}"),
                        format!("{v}"),
                        "a finite number",
                    ));
                }
                Ok(Checked::Paper { trajectory, base })
            }
            TrajectoryKind::Csv => {
                let Some(file) = &self.file else {
                    return Err(invalid(
                        "trajectory.file",
                        "absent",
                        "a CSV file `t,v1,…` (relative to the scenario)",
                    ));
                };
                let axis = if shape.rotation {
                    match self.axis {
                        Some(a)
                            if a.iter().all(|x| x.is_finite())
                                && Vector3::from(a).norm() > 1e-12 =>
                        {
                            Vector3::from(a).normalize()
                        }
                        other => {
                            return Err(invalid(
                                "trajectory.axis",
                                other.map_or("absent".into(), |a| list(&a)),
                                "the non-zero axis [x, y, z] the tabulated angle turns about",
                            ));
                        }
                    }
                } else if self.axis.is_some() {
                    return Err(invalid(
                        "trajectory.axis",
                        "given",
                        "no `axis`: only a 3-D orientation's table is an angle about an axis",
                    ));
                } else {
                    Vector3::zeros()
                };
                Ok(Checked::Table { file, axis })
            }
        }
    }

    /// The number of value columns a CSV of this coordinate has (after `t`): one per entry,
    /// the rotation counted as one angle.
    pub fn csv_columns(shape: BlockShape) -> usize {
        if shape.rotation {
            shape.dim - 2
        } else {
            shape.dim
        }
    }
}

/// A tabulated trajectory: the times `[s]` and one column of values per
/// [`TrajectoryConfig::csv_columns`].
pub type Table = (Vec<f64>, Vec<Vec<f64>>);

/// Why [`TrajectoryConfig::plan`] refused a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanError<E> {
    /// A key's value (its key path `trajectory.<key>`).
    Invalid(InvalidConfig),
    /// The `csv` kind's table, as its reader said.
    Table(E),
}

/// A coordinate's desired trajectory checked against its shape, with exactly the values its
/// kind needs (and a `csv` kind's table): what [`TrajectoryPlan::blocks`] builds from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPlan {
    shape: BlockShape,
    course: Course,
}

/// The paper's trajectory of the whole coordinate, or a block per part of it.
#[derive(Debug, Clone, PartialEq)]
enum Course {
    /// The paper's (26).
    Paper {
        trajectory: PaperTrajectory,
        base: bool,
    },
    /// Its position-like part and its rotation, each moving from the held value.
    Blocks {
        /// Added to the initial value (`dim` entries; zeros by default).
        offset: Vec<f64>,
        motion: Motion,
    },
}

/// A trajectory's kind (but the paper's) with its values.
#[derive(Debug, Clone, PartialEq)]
enum Motion {
    /// The held value.
    Hold,
    /// A fixed value.
    Constant(Vec<f64>),
    /// A quintic from the held value to `target`.
    Quintic { target: Target, profile: Profile },
    /// A sinusoid of `amplitude` about the held value.
    Sinusoid {
        amplitude: Vec<f64>,
        profile: Profile,
    },
    /// A table; a 3-D rotation's angle turns about the unit `axis`.
    Table { axis: Vector3<f64>, table: Table },
}

/// A quintic's target.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// Absolute.
    To(Vec<f64>),
    /// Relative to the held value.
    By(Vec<f64>),
}

/// What [`TrajectoryConfig::checked`] found: the paper's trajectory, a motion, or a table
/// still to read.
enum Checked<'a> {
    Paper {
        trajectory: PaperTrajectory,
        base: bool,
    },
    Ready(Motion),
    Table {
        file: &'a std::path::Path,
        axis: Vector3<f64>,
    },
}

impl TrajectoryPlan {
    /// The trajectory blocks of the coordinate, starting from its initial value `p0` (dim
    /// entries; a rotation as the rotation vector of the initial orientation). Returns
    /// `(offset within the coordinate, block)`.
    pub fn blocks(&self, p0: &[f64]) -> Vec<(usize, BlockTrajectory)> {
        let shape = self.shape;
        let (offset, motion) = match &self.course {
            Course::Paper { trajectory, base } => {
                return vec![(
                    0,
                    BlockTrajectory::Paper {
                        trajectory: *trajectory,
                        base: *base,
                    },
                )];
            }
            Course::Blocks { offset, motion } => (offset, motion),
        };
        let n_lin = if shape.rotation {
            shape.dim - 3
        } else {
            shape.dim
        };
        let mut out = Vec::new();
        // The position-like entries.
        if n_lin > 0 {
            let held: Vec<f64> = (0..n_lin).map(|k| p0[k] + offset[k]).collect();
            let still = |from: Vec<f64>| BlockTrajectory::Linear {
                from,
                delta: vec![0.0; n_lin],
                profile: Profile::Hold,
            };
            let block = match motion {
                Motion::Hold => still(held),
                Motion::Constant(value) => still(value[..n_lin].to_vec()),
                Motion::Quintic { target, profile } => BlockTrajectory::Linear {
                    delta: match target {
                        Target::To(to) => (0..n_lin).map(|k| to[k] - held[k]).collect(),
                        Target::By(by) => by[..n_lin].to_vec(),
                    },
                    from: held,
                    profile: *profile,
                },
                Motion::Sinusoid { amplitude, profile } => BlockTrajectory::Linear {
                    from: held,
                    delta: amplitude[..n_lin].to_vec(),
                    profile: *profile,
                },
                Motion::Table {
                    table: (t, cols), ..
                } => BlockTrajectory::Table(
                    cols[..n_lin]
                        .iter()
                        .map(|c| Spline::new(t.clone(), c.clone()))
                        .collect(),
                ),
            };
            out.push((0, block));
        }
        if shape.rotation {
            let r = |v: &[f64]| Vector3::new(v[n_lin], v[n_lin + 1], v[n_lin + 2]);
            let r0 = so3::exp(&r(p0));
            let held = so3::exp(&r(offset)) * r0;
            let still = |start| BlockTrajectory::Rotation {
                start,
                rotation: Vector3::zeros(),
                profile: Profile::Hold,
            };
            let block = match motion {
                Motion::Hold => still(held),
                Motion::Constant(value) => still(so3::exp(&r(value))),
                Motion::Quintic { target, profile } => {
                    let target = match target {
                        Target::To(to) => so3::exp(&r(to)),
                        Target::By(by) => so3::exp(&r(by)) * held,
                    };
                    BlockTrajectory::Rotation {
                        start: held,
                        rotation: so3::log(&(target * held.inverse())),
                        profile: *profile,
                    }
                }
                Motion::Sinusoid { amplitude, profile } => BlockTrajectory::Rotation {
                    start: held,
                    rotation: r(amplitude),
                    profile: *profile,
                },
                Motion::Table {
                    axis,
                    table: (t, cols),
                } => BlockTrajectory::RotationTable {
                    start: held,
                    axis: *axis,
                    angle: Spline::new(t.clone(), cols[n_lin].clone()),
                },
            };
            out.push((n_lin, block));
        }
        out
    }
}
/// The scenario name of a kind.
fn kind_name(k: TrajectoryKind) -> &'static str {
    match k {
        TrajectoryKind::Hold => "hold",
        TrajectoryKind::Constant => "constant",
        TrajectoryKind::Quintic => "quintic",
        TrajectoryKind::Sinusoid => "sinusoid",
        TrajectoryKind::Paper => "paper",
        TrajectoryKind::Csv => "csv",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task_trajectory::TaskTrajectory;
    use crate::trajectory::Trajectory;
    use nalgebra::Rotation3;

    const POSITION: BlockShape = BlockShape {
        dim: 3,
        rotation: false,
        planar_paper: None,
    };
    /// A 3-D pose: a position and a rotation vector.
    const POSE: BlockShape = BlockShape {
        dim: 6,
        rotation: true,
        planar_paper: None,
    };
    const PLANAR_EE: BlockShape = BlockShape {
        dim: 2,
        rotation: false,
        planar_paper: Some(false),
    };

    fn of(kind: TrajectoryKind) -> TrajectoryConfig {
        TrajectoryConfig {
            kind,
            ..TrajectoryConfig::default()
        }
    }

    /// The blocks of a trajectory without a table.
    fn blocks(
        c: &TrajectoryConfig,
        shape: BlockShape,
        p0: &[f64],
    ) -> Vec<(usize, BlockTrajectory)> {
        let no_table = |_: &std::path::Path, _| -> Result<Table, ()> { panic!("no table") };
        c.plan(shape, no_table).unwrap().blocks(p0)
    }

    /// The blocks of a `csv` trajectory with `table`, whose reader is asked for `columns`.
    fn table_blocks(
        c: &TrajectoryConfig,
        shape: BlockShape,
        p0: &[f64],
        table: Table,
        columns: usize,
    ) -> Vec<(usize, BlockTrajectory)> {
        let read = |file: &std::path::Path, n| -> Result<Table, ()> {
            assert_eq!((file, n), (c.file.as_deref().unwrap(), columns));
            Ok(table)
        };
        c.plan(shape, read).unwrap().blocks(p0)
    }

    fn linear(from: &[f64], delta: &[f64], profile: Profile) -> Vec<(usize, BlockTrajectory)> {
        vec![(
            0,
            BlockTrajectory::Linear {
                from: from.to_vec(),
                delta: delta.to_vec(),
                profile,
            },
        )]
    }

    #[test]
    fn position_blocks_of_each_kind() {
        let p0 = [1.0, 2.0, 3.0];
        let hold = TrajectoryConfig {
            offset: Some(vec![0.5, 0.0, -1.0]),
            ..of(TrajectoryKind::Hold)
        };
        assert_eq!(
            blocks(&hold, POSITION, &p0),
            linear(&[1.5, 2.0, 2.0], &[0.0; 3], Profile::Hold)
        );
        let constant = TrajectoryConfig {
            value: Some(vec![4.0, 5.0, 6.0]),
            ..of(TrajectoryKind::Constant)
        };
        assert_eq!(
            blocks(&constant, POSITION, &p0),
            linear(&[4.0, 5.0, 6.0], &[0.0; 3], Profile::Hold)
        );
        let quintic = |to: Option<Vec<f64>>, by: Option<Vec<f64>>| TrajectoryConfig {
            offset: Some(vec![0.5, 0.0, 0.0]),
            to,
            by,
            start: 0.5,
            duration: Some(2.0),
            ..of(TrajectoryKind::Quintic)
        };
        let profile = Profile::Quintic {
            start: 0.5,
            duration: 2.0,
        };
        // `to` is absolute (from the held value, offset included), `by` relative.
        assert_eq!(
            blocks(&quintic(Some(vec![2.0, 2.0, 2.0]), None), POSITION, &p0),
            linear(&[1.5, 2.0, 3.0], &[0.5, 0.0, -1.0], profile)
        );
        assert_eq!(
            blocks(&quintic(None, Some(vec![0.25, -1.0, 0.0])), POSITION, &p0),
            linear(&[1.5, 2.0, 3.0], &[0.25, -1.0, 0.0], profile)
        );
        let sinusoid = TrajectoryConfig {
            amplitude: Some(vec![0.1, 0.2, 0.0]),
            frequency: Some(0.25),
            phase: 0.3,
            ..of(TrajectoryKind::Sinusoid)
        };
        assert_eq!(
            blocks(&sinusoid, POSITION, &p0),
            linear(
                &p0,
                &[0.1, 0.2, 0.0],
                Profile::Sinusoid {
                    frequency: 0.25,
                    phase: 0.3
                }
            )
        );
        // A table: a spline per column, through its knots.
        let csv = TrajectoryConfig {
            file: Some("path.csv".into()),
            ..of(TrajectoryKind::Csv)
        };
        let t = [0.0, 1.0, 3.0];
        let cols = [vec![1.0, 2.0, 0.0], vec![0.0; 3], vec![-1.0, 1.0, 4.0]];
        let table = (t.to_vec(), cols.to_vec());
        let trajectory = TaskTrajectory::new(3, table_blocks(&csv, POSITION, &p0, table, 3));
        for (k, &tk) in t.iter().enumerate() {
            let p = trajectory.sample(tk).p;
            assert_eq!(p.as_slice(), [cols[0][k], cols[1][k], cols[2][k]]);
        }
    }

    /// `paper` gives the paper's block; the other kinds on the same planar coordinate do not.
    #[test]
    fn paper_blocks_only_for_the_paper_kind() {
        let paper = blocks(&of(TrajectoryKind::Paper), PLANAR_EE, &[1.0, 2.0]);
        assert_eq!(
            paper,
            vec![(
                0,
                BlockTrajectory::Paper {
                    trajectory: PaperTrajectory::default(),
                    base: false,
                }
            )]
        );
        assert_eq!(
            blocks(&of(TrajectoryKind::Hold), PLANAR_EE, &[1.0, 2.0]),
            linear(&[1.0, 2.0], &[0.0; 2], Profile::Hold)
        );
        // Not on a coordinate that is neither a planar position nor a planar base pose.
        let err = of(TrajectoryKind::Paper).validate(POSITION).unwrap_err();
        assert_eq!(err.key, "trajectory.kind");
    }

    /// The orientation block of a pose: held (offset composed in the world frame), moved
    /// `to` an absolute or `by` a relative rotation, and a table's angle about its axis.
    #[test]
    fn orientation_blocks_reach_their_targets() {
        let z = |a: f64| Vector3::new(0.0, 0.0, a);
        // Position (1, 0, 0), orientation 0.3 rad about z; the offset turns it by 0.2 more.
        let p0 = [1.0, 0.0, 0.0, 0.0, 0.0, 0.3];
        let offset = Some(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.2]);
        let at =
            |c: &TrajectoryConfig, t: f64| TaskTrajectory::new(6, blocks(c, POSE, &p0)).sample(t).p;
        let hold = TrajectoryConfig {
            offset: offset.clone(),
            ..of(TrajectoryKind::Hold)
        };
        let p = at(&hold, 7.0);
        assert!(
            (p - nalgebra::DVector::from_row_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.5])).amax() < 1e-15
        );
        let quintic = |to, by| TrajectoryConfig {
            offset: offset.clone(),
            to,
            by,
            duration: Some(2.0),
            ..of(TrajectoryKind::Quintic)
        };
        // To 1.0 rad about z (and the position to the origin); by 0.25 rad about z.
        let to = quintic(Some(vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), None);
        let by = quintic(None, Some(vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.25]));
        for (c, want) in [(&to, [0.0, 0.0, 0.0, 1.0]), (&by, [1.0, 1.0, 0.0, 0.75])] {
            let start = at(c, 0.0);
            assert!((start.fixed_rows::<3>(3) - z(0.5)).amax() < 1e-15);
            let end = at(c, 2.0);
            assert!(
                (end.fixed_rows::<3>(0) - Vector3::new(want[0], want[1], want[2])).amax() < 1e-15
            );
            assert!(
                (end.fixed_rows::<3>(3) - z(want[3])).amax() < 1e-12,
                "{end}"
            );
        }
        // The table turns about its (normalised) axis from the held orientation.
        let csv = TrajectoryConfig {
            offset: offset.clone(),
            file: Some("angle.csv".into()),
            axis: Some([0.0, 0.0, 2.0]),
            ..of(TrajectoryKind::Csv)
        };
        let t = [0.0, 1.0];
        let cols = [vec![0.0; 2], vec![0.0; 2], vec![0.0; 2], vec![0.0, 0.4]];
        let table = (t.to_vec(), cols.to_vec());
        let trajectory = TaskTrajectory::new(6, table_blocks(&csv, POSE, &p0, table, 4));
        let end = trajectory.sample(1.0).p;
        assert!((end.fixed_rows::<3>(3) - z(0.9)).amax() < 1e-12, "{end}");
        // A constant orientation is absolute; a sinusoid's amplitude is its rotation.
        let constant = TrajectoryConfig {
            value: Some(vec![0.0, 0.0, 0.0, 0.1, 0.0, 0.0]),
            ..of(TrajectoryKind::Constant)
        };
        let rotation = &blocks(&constant, POSE, &p0)[1];
        assert_eq!(
            rotation,
            &(
                3,
                BlockTrajectory::Rotation {
                    start: Rotation3::new(Vector3::new(0.1, 0.0, 0.0)),
                    rotation: Vector3::zeros(),
                    profile: Profile::Hold,
                }
            )
        );
        let sinusoid = TrajectoryConfig {
            amplitude: Some(vec![0.0, 0.0, 0.0, 0.0, 0.1, 0.0]),
            frequency: Some(1.0),
            ..of(TrajectoryKind::Sinusoid)
        };
        match &blocks(&sinusoid, POSE, &p0)[1] {
            (3, BlockTrajectory::Rotation { rotation, .. }) => {
                assert_eq!(rotation, &Vector3::new(0.0, 0.1, 0.0));
            }
            other => panic!("{other:?}"),
        }
    }

    /// Each refusal names its key.
    #[test]
    fn trajectory_keys_are_validated_by_name() {
        let refused = |c: TrajectoryConfig, shape: BlockShape, key: &str| {
            let err = c.validate(shape).expect_err(key);
            assert_eq!(err.key, key, "{err:?}");
        };
        let three = Some(vec![1.0, 2.0, 3.0]);
        // Lengths and finiteness.
        refused(
            TrajectoryConfig {
                offset: Some(vec![1.0, 2.0]),
                ..of(TrajectoryKind::Hold)
            },
            POSITION,
            "trajectory.offset",
        );
        refused(
            TrajectoryConfig {
                value: Some(vec![1.0, f64::NAN, 3.0]),
                ..of(TrajectoryKind::Constant)
            },
            POSITION,
            "trajectory.value",
        );
        refused(of(TrajectoryKind::Constant), POSITION, "trajectory.value");
        // The value is shown as written.
        let err = TrajectoryConfig {
            offset: Some(vec![1.5, -2.0]),
            ..of(TrajectoryKind::Hold)
        }
        .validate(POSITION)
        .unwrap_err();
        assert_eq!(err.value, "[1.5, -2]");
        // A key the kind does not take names the kind.
        let err = TrajectoryConfig {
            to: three.clone(),
            ..of(TrajectoryKind::Sinusoid)
        }
        .validate(POSITION)
        .unwrap_err();
        assert_eq!(err.expected, "no `to` with `kind = \"sinusoid\"`");
        // Keys the kind does not take.
        for (c, key) in [
            (
                TrajectoryConfig {
                    value: three.clone(),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.value",
            ),
            (
                TrajectoryConfig {
                    to: three.clone(),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.to",
            ),
            (
                TrajectoryConfig {
                    by: three.clone(),
                    ..of(TrajectoryKind::Sinusoid)
                },
                "trajectory.by",
            ),
            (
                TrajectoryConfig {
                    duration: Some(1.0),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.duration",
            ),
            (
                TrajectoryConfig {
                    amplitude: three.clone(),
                    ..of(TrajectoryKind::Quintic)
                },
                "trajectory.amplitude",
            ),
            (
                TrajectoryConfig {
                    frequency: Some(1.0),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.frequency",
            ),
            (
                TrajectoryConfig {
                    file: Some("x.csv".into()),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.file",
            ),
            (
                TrajectoryConfig {
                    axis: Some([0.0, 0.0, 1.0]),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.axis",
            ),
            (
                TrajectoryConfig {
                    paper: Some(PaperTrajectory::default()),
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.paper",
            ),
            (
                TrajectoryConfig {
                    start: f64::INFINITY,
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.start",
            ),
            (
                TrajectoryConfig {
                    phase: f64::NAN,
                    ..of(TrajectoryKind::Hold)
                },
                "trajectory.phase",
            ),
        ] {
            refused(c, POSITION, key);
        }
        // A quintic needs exactly one target and a positive duration.
        let quintic = |to, by, duration| TrajectoryConfig {
            to,
            by,
            duration,
            ..of(TrajectoryKind::Quintic)
        };
        refused(quintic(None, None, Some(1.0)), POSITION, "trajectory.to");
        refused(
            quintic(three.clone(), three.clone(), Some(1.0)),
            POSITION,
            "trajectory.by",
        );
        refused(
            quintic(Some(vec![1.0]), None, Some(1.0)),
            POSITION,
            "trajectory.to",
        );
        refused(
            quintic(None, Some(vec![1.0]), Some(1.0)),
            POSITION,
            "trajectory.by",
        );
        for d in [None, Some(0.0), Some(-1.0), Some(f64::NAN)] {
            refused(
                quintic(three.clone(), None, d),
                POSITION,
                "trajectory.duration",
            );
        }
        assert_eq!(
            quintic(three.clone(), None, Some(1e-3)).validate(POSITION),
            Ok(())
        );
        // A sinusoid needs its amplitude and a frequency ≥ 0.
        let sinusoid = |amplitude, frequency| TrajectoryConfig {
            amplitude,
            frequency,
            ..of(TrajectoryKind::Sinusoid)
        };
        refused(sinusoid(None, Some(1.0)), POSITION, "trajectory.amplitude");
        for f in [None, Some(-1e-9), Some(f64::INFINITY)] {
            refused(sinusoid(three.clone(), f), POSITION, "trajectory.frequency");
        }
        assert_eq!(
            sinusoid(three.clone(), Some(0.0)).validate(POSITION),
            Ok(())
        );
        // The paper's parameters are finite.
        let paper = PaperTrajectory {
            amp: f64::NAN,
            ..PaperTrajectory::default()
        };
        refused(
            TrajectoryConfig {
                paper: Some(paper),
                ..of(TrajectoryKind::Paper)
            },
            PLANAR_EE,
            "trajectory.paper.amp",
        );
        // A table needs its file; an orientation's table its axis, a position's none.
        let csv = |axis| TrajectoryConfig {
            file: Some("t.csv".into()),
            axis,
            ..of(TrajectoryKind::Csv)
        };
        refused(of(TrajectoryKind::Csv), POSITION, "trajectory.file");
        refused(csv(Some([0.0, 0.0, 1.0])), POSITION, "trajectory.axis");
        for axis in [None, Some([0.0; 3]), Some([f64::NAN, 0.0, 1.0])] {
            refused(csv(axis), POSE, "trajectory.axis");
        }
        assert_eq!(csv(Some([1e-6, 0.0, 0.0])).validate(POSE), Ok(()));
        assert_eq!(csv(None).validate(POSITION), Ok(()));
    }

    #[test]
    fn task_coordinates_need_their_one_name() {
        let task = |kind, frame: Option<&str>, joint: Option<&str>| TaskConfig {
            kind,
            frame: frame.map(Into::into),
            joint: joint.map(Into::into),
            trajectory: TrajectoryConfig::default(),
        };
        let ee = Some("ee");
        assert_eq!(
            task(TaskKind::Position, ee, None).coordinate(),
            Ok(TaskCoordinate::Position { frame: "ee".into() })
        );
        assert_eq!(
            task(TaskKind::Orientation, ee, None).coordinate(),
            Ok(TaskCoordinate::Orientation { frame: "ee".into() })
        );
        assert_eq!(
            task(TaskKind::BasePose, None, None).coordinate(),
            Ok(TaskCoordinate::BasePose)
        );
        assert_eq!(
            task(TaskKind::Joint, None, Some("elbow")).coordinate(),
            Ok(TaskCoordinate::Joint {
                joint: "elbow".into()
            })
        );
        let key = |t: TaskConfig| t.coordinate().unwrap_err().key;
        assert_eq!(key(task(TaskKind::Position, None, None)), "frame");
        assert_eq!(key(task(TaskKind::Position, ee, Some("j"))), "joint");
        assert_eq!(key(task(TaskKind::Orientation, None, None)), "frame");
        assert_eq!(key(task(TaskKind::Orientation, ee, Some("j"))), "joint");
        assert_eq!(key(task(TaskKind::BasePose, ee, None)), "frame");
        assert_eq!(key(task(TaskKind::BasePose, None, Some("j"))), "joint");
        assert_eq!(key(task(TaskKind::Joint, None, None)), "joint");
        assert_eq!(key(task(TaskKind::Joint, ee, Some("j"))), "frame");
    }

    /// A 3-D orientation alone is one rotation block, with no empty position block before it.
    #[test]
    fn an_orientation_alone_is_one_block() {
        let shape = BlockShape {
            dim: 3,
            rotation: true,
            planar_paper: None,
        };
        let b = blocks(&of(TrajectoryKind::Hold), shape, &[0.0, 0.0, 0.3]);
        assert_eq!(
            b,
            vec![(
                0,
                BlockTrajectory::Rotation {
                    start: Rotation3::new(Vector3::new(0.0, 0.0, 0.3)),
                    rotation: Vector3::zeros(),
                    profile: Profile::Hold,
                }
            )]
        );
    }

    #[test]
    fn csv_columns_count_a_rotation_as_one_angle() {
        assert_eq!(TrajectoryConfig::csv_columns(POSITION), 3);
        assert_eq!(TrajectoryConfig::csv_columns(POSE), 4);
        assert_eq!(
            TrajectoryConfig::csv_columns(BlockShape {
                dim: 3,
                rotation: true,
                planar_paper: None
            }),
            1
        );
    }

    /// A `csv` trajectory's table is read only once its keys passed, and its reader's error
    /// comes back as [`PlanError::Table`].
    #[test]
    fn a_table_is_read_after_the_keys_pass() {
        let csv = TrajectoryConfig {
            file: Some("t.csv".into()),
            ..of(TrajectoryKind::Csv)
        };
        let refuse = |_: &std::path::Path, _| -> Result<Table, &str> { Err("unreadable") };
        assert_eq!(
            csv.plan(POSITION, refuse),
            Err(PlanError::Table("unreadable"))
        );
        // A bad key first: the reader is not asked.
        let bad = TrajectoryConfig {
            phase: f64::NAN,
            ..csv.clone()
        };
        let never = |_: &std::path::Path, _| -> Result<Table, &str> { panic!("read") };
        match bad.plan(POSITION, never) {
            Err(PlanError::Invalid(e)) => assert_eq!(e.key, "trajectory.phase"),
            other => panic!("{other:?}"),
        }
        // On a 3-D rotation the table has one angle column for the rotation's three entries.
        let turning = TrajectoryConfig {
            axis: Some([0.0, 1.0, 0.0]),
            ..csv
        };
        let columns = |_: &std::path::Path, n| -> Result<Table, usize> { Err(n) };
        assert_eq!(turning.plan(POSE, columns), Err(PlanError::Table(4)));
    }
}

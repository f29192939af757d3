//! What a URDF robot is declared with: its thrusters, motors and task coordinates
//! ([`RobotSpec`]), the scenario's `[robot]` section ([`RobotConfig`]) and what building it
//! can refuse ([`RobotError`]).

use crate::ThrusterMode;
use crate::multibody::{Model as Multibody, RootJoint};

/// A thruster on the root body.
#[derive(Debug, Clone, PartialEq)]
pub struct Thruster {
    /// Its name (columns and figures).
    pub name: String,
    /// Where it acts, in the root body's frame `[m]`.
    pub position: [f64; 3],
    /// The unit direction it pushes along, root body frame.
    pub direction: [f64; 3],
    /// The largest applied force `[N]` (`None`: unlimited).
    pub max_force: Option<f64>,
}

/// A motor on a one-degree-of-freedom joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    /// The joint's URDF name.
    pub joint: String,
    /// The largest applied torque `[N·m]` (force `[N]` for a prismatic joint), `None`:
    /// unlimited.
    pub max_effort: Option<f64>,
}

/// One block of the extended task.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskCoordinate {
    /// A frame origin's position (3; planar 2).
    Position {
        /// Link or joint name.
        frame: String,
    },
    /// A frame's orientation (3; planar 1).
    Orientation {
        /// Link or joint name.
        frame: String,
    },
    /// The root frame's pose (6; planar 3): position then orientation.
    BasePose,
    /// One joint's coordinate (1).
    Joint {
        /// The joint's URDF name.
        joint: String,
    },
}

impl TaskCoordinate {
    /// Its number of task entries on a robot whose root is `root`.
    pub fn dim(&self, root: RootJoint) -> usize {
        let planar = root == RootJoint::Planar;
        match self {
            Self::Position { .. } => {
                if planar {
                    2
                } else {
                    3
                }
            }
            Self::Orientation { .. } => {
                if planar {
                    1
                } else {
                    3
                }
            }
            Self::BasePose => {
                if planar {
                    3
                } else {
                    6
                }
            }
            Self::Joint { .. } => 1,
        }
    }

    /// `position(ee)`, `orientation(ee)`, `base-pose`, `joint(j4)`.
    pub fn label(&self) -> String {
        match self {
            Self::Position { frame } => format!("position({frame})"),
            Self::Orientation { frame } => format!("orientation({frame})"),
            Self::BasePose => "base-pose".into(),
            Self::Joint { joint } => format!("joint({joint})"),
        }
    }

    /// One label per task entry on a robot whose root is `root`: [`TaskCoordinate::label`]
    /// and the entry's axis, `position(ee).x`, `orientation(ee).rz` (a 3-D orientation's
    /// rotation-vector components), `base-pose.θ` (planar), `joint(j4)`.
    pub fn entry_labels(&self, root: RootJoint) -> Vec<String> {
        let planar = root == RootJoint::Planar;
        let axes: &[&str] = match (self, planar) {
            (Self::Position { .. }, true) => &["x", "y"],
            (Self::Position { .. }, false) => &["x", "y", "z"],
            (Self::Orientation { .. }, true) => &["θ"],
            (Self::Orientation { .. }, false) => &["rx", "ry", "rz"],
            (Self::BasePose, true) => &["x", "y", "θ"],
            (Self::BasePose, false) => &["x", "y", "z", "rx", "ry", "rz"],
            (Self::Joint { .. }, _) => return vec![self.label()],
        };
        let label = self.label();
        axes.iter().map(|a| format!("{label}.{a}")).collect()
    }

    /// Whether its entries (all or some) are a 3-D orientation error (for trajectories:
    /// those move about a fixed axis).
    pub fn rotation_block(&self, root: RootJoint) -> Option<usize> {
        match (self, root) {
            (Self::Orientation { .. }, r) if r != RootJoint::Planar => Some(0),
            (Self::BasePose, r) if r != RootJoint::Planar => Some(3),
            _ => None,
        }
    }
}

/// What a robot is made of (see the module documentation).
#[derive(Debug, Clone)]
pub struct RobotSpec {
    /// The multibody model (its root joint included).
    pub model: Multibody,
    /// Thrusters on the root body.
    pub thrusters: Vec<Thruster>,
    /// How commanded thrusts become applied ones.
    pub thruster_mode: ThrusterMode,
    /// Joint motors, in input order (`None`: one on every moving joint, unlimited).
    pub motors: Option<Vec<Motor>>,
    /// The extended task, `nv` entries in all.
    pub task: Vec<TaskCoordinate>,
    /// The frame the disturbance force acts on (a link or joint name).
    pub disturbance_frame: String,
    /// The controller's model of the robot, if it differs (e.g. scaled link inertias), for
    /// model-based laws: [`Plant::model_mass_matrix`](crate::Plant::model_mass_matrix).
    pub controller_model: Option<Multibody>,
}

/// Why a [`RobotSpec`] does not make a robot: each names the element and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// A frame name the URDF does not have.
    #[error("unknown frame `{name}` ({known})")]
    UnknownFrame {
        /// The name.
        name: String,
        /// The frames of the URDF's links and joints, or the nearest ones
        /// ([`crate::names::not_a_frame`]).
        known: String,
    },
    /// A joint name the URDF does not have, or one that cannot carry a motor or a task.
    #[error("joint `{name}`: {message}")]
    BadJoint {
        /// The name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// The task's entries do not add up to nv.
    #[error(
        "the task has {got} coordinates ({list}), the robot nv = {nv}: the extended task \
         space is square, so the task needs {nv}"
    )]
    TaskSize {
        /// Entries declared.
        got: usize,
        /// Generalised velocities.
        nv: usize,
        /// The coordinates with their sizes.
        list: String,
    },
    /// A thruster's setting is invalid.
    #[error("thruster {index} (`{name}`): {message}")]
    BadThruster {
        /// 0-based index.
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong, with the value.
        message: String,
    },
    /// A motor's setting is invalid.
    #[error("motor on joint `{joint}`: {message}")]
    BadMotor {
        /// The joint.
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// A fixed-base robot has no thrusters to carry; the rest is fine.
    #[error("{0}")]
    Other(String),
}

/// A thruster of a scenario's `[[robot.thruster]]` (the `[robot]` section).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ThrusterConfig {
    /// Its name (default `thrusterN`, 1-based).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub name: Option<String>,
    /// The body it is mounted on: the root link (absent: the root). A thruster on any other
    /// body is refused: thrusters are modelled as forces on the root body only.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub body: Option<String>,
    /// Where it acts in the root body's frame `[m]`.
    pub position: [f64; 3],
    /// The unit direction it pushes along (root body frame).
    pub direction: [f64; 3],
    /// The largest applied force `[N]` (absent: unlimited).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub max_force: Option<f64>,
}

/// A scenario's `[robot]` section: a URDF robot with its thrusters and motors.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct RobotConfig {
    /// The URDF file, relative to the scenario file.
    pub urdf: std::path::PathBuf,
    /// How the root link moves: `free-flyer` (the default), `planar` or `fixed`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub root: RootJoint,
    /// How commanded thrusts become applied ones (default `clip-and-double`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub thrusters: ThrusterMode,
    /// The thrusters on the root body.
    #[cfg_attr(feature = "serde", serde(default))]
    pub thruster: Vec<ThrusterConfig>,
    /// The joints with motors, in input order (absent: every moving joint).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub motors: Option<Vec<String>>,
    /// A torque (force) limit for every motor `[N·m]` (absent: unlimited).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub max_effort: Option<f64>,
    /// Per-joint limits, overriding `max_effort`.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")
    )]
    pub effort_limits: std::collections::BTreeMap<String, f64>,
    /// A spacecraft bus to mount the URDF's root link on ([`crate::bus`]); absent: the URDF's
    /// root link is the root body.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub bus: Option<crate::bus::BusConfig>,
}

impl RobotConfig {
    /// The thrusters and motors of the configuration.
    pub fn actuators(&self, model: &Multibody) -> (Vec<Thruster>, Option<Vec<Motor>>) {
        let thrusters = self
            .thruster
            .iter()
            .enumerate()
            .map(|(k, t)| Thruster {
                name: t
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("thruster{}", k + 1)),
                position: t.position,
                direction: t.direction,
                max_force: t.max_force,
            })
            .collect();
        let names: Option<Vec<String>> = match (
            &self.motors,
            self.max_effort.is_some() || !self.effort_limits.is_empty(),
        ) {
            (Some(m), _) => Some(m.clone()),
            (None, true) => Some(model.joints().iter().map(|j| j.name.clone()).collect()),
            (None, false) => None,
        };
        let motors = names.map(|names| {
            names
                .into_iter()
                .map(|joint| Motor {
                    max_effort: self.effort_limits.get(&joint).copied().or(self.max_effort),
                    joint,
                })
                .collect()
        });
        (thrusters, motors)
    }

    /// The `effort_limits` naming joints outside `motors` (a typo the motors would ignore).
    pub fn stray_limit(&self, model: &Multibody) -> Option<&str> {
        let motors: Vec<&str> = match &self.motors {
            Some(m) => m.iter().map(String::as_str).collect(),
            None => model.joints().iter().map(|j| j.name.as_str()).collect(),
        };
        self.effort_limits
            .keys()
            .find(|k| !motors.contains(&k.as_str()))
            .map(String::as_str)
    }
}

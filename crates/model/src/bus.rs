//! A spacecraft bus under a vendor arm: the `[robot.bus]` section of a scenario.
//!
//! Vendor URDFs (UR5, Kinova, Unitree Z1, …) describe an arm on a fixed base: their root
//! link is massless (`world`, `base`) or a light flange. To fly one, the bus becomes the
//! robot's root body — it carries the thrusters and moves as the free-flyer (or planar)
//! root — and the URDF's root link is attached to it by a fixed joint at the mount pose. The
//! URDF file is not touched: [`BusConfig::mount`] adds the bus link and the joint to the
//! parsed robot, exactly as if they were written into the file by hand, and the model is then
//! built as usual (fixed joints merged into their parent, a massless `world` link included).

use nalgebra::Matrix3;

use crate::multibody::spatial::{Inertia, Placement, Vec3, symmetric_eigenvalues3};
use crate::multibody::urdf::{Limits, UrdfJoint, UrdfJointType, UrdfLink, UrdfRobot};

/// The rotational inertia of the bus about its centre of mass, bus axes `[kg·m²]`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(untagged)
)]
pub enum BusInertia {
    /// Principal moments `(Ixx, Iyy, Izz)`, the bus axes principal.
    Principal([f64; 3]),
    /// The full symmetric matrix, rows.
    Matrix([[f64; 3]; 3]),
}

impl BusInertia {
    /// The matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        match self {
            Self::Principal([a, b, c]) => Matrix3::from_diagonal(&Vec3::new(*a, *b, *c)),
            Self::Matrix(rows) => Matrix3::from_fn(|r, c| rows[r][c]),
        }
    }
}

/// Where the URDF's root link sits on the bus: its frame in the bus frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct Mount {
    /// Position of the root link's frame in the bus frame `[m]`. By default the origin.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw of the root link's frame in the bus frame `[rad]` (URDF's `rpy`).
    /// By default 0.
    pub rpy: [f64; 3],
}

/// A spacecraft bus: a rigid body that becomes the robot's root, the URDF's root link
/// attached to it by a fixed joint.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct BusConfig {
    /// Mass `[kg]`, > 0.
    pub mass: f64,
    /// Rotational inertia about the bus's centre of mass, bus axes `[kg·m²]`: three principal
    /// moments or a 3 × 3 symmetric positive-definite matrix.
    pub inertia: BusInertia,
    /// Centre of mass in the bus frame `[m]`. By default the origin.
    #[cfg_attr(feature = "serde", serde(default))]
    pub com: [f64; 3],
    /// Edge lengths of the box drawn for the bus `[m]` (absent: sized from the thrusters).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub size: Option<[f64; 3]>,
    /// The pose of the URDF's root link in the bus frame. By default the identity.
    #[cfg_attr(feature = "serde", serde(default))]
    pub mount: Mount,
}

/// The name of the bus link added to the robot.
pub const BUS_LINK: &str = "bus";
/// The name of the fixed joint from the bus to the URDF's root link.
pub const BUS_JOINT: &str = "bus_mount";

/// A bad `[robot.bus]` value: the key below `robot.bus` and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct BusError {
    /// The key below `robot.bus`, e.g. `inertia` or `mount.xyz`.
    pub key: String,
    /// What is wrong, with the value.
    pub message: String,
}

fn bus_error(key: &str, message: String) -> BusError {
    BusError {
        key: key.into(),
        message,
    }
}

fn finite(key: &str, values: &[f64]) -> Result<(), BusError> {
    match values.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(bus_error(key, format!("{x} is not a finite number"))),
        None => Ok(()),
    }
}

impl BusConfig {
    /// Checks every value: a finite positive mass; a finite, symmetric, positive-definite
    /// inertia whose principal moments satisfy the triangle inequality (a real body's do);
    /// a finite centre of mass and mount; positive box edges.
    ///
    /// # Errors
    /// The first bad key with its value.
    pub fn validate(&self) -> Result<(), BusError> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(bus_error(
                "mass",
                format!(
                    "{} is not a mass: expected a finite number > 0 [kg]",
                    self.mass
                ),
            ));
        }
        let i = self.inertia.matrix();
        finite("inertia", i.as_slice())?;
        let scale = i.abs().max();
        if (i - i.transpose()).abs().max() > 1e-12 * scale {
            return Err(bus_error(
                "inertia",
                format!("{i:?} is not symmetric: expected a symmetric 3 × 3 matrix [kg m²]"),
            ));
        }
        let [a, b, c] = symmetric_eigenvalues3(&i);
        if !(a > 0.0) {
            return Err(bus_error(
                "inertia",
                format!(
                    "principal moments ({a:e}, {b:e}, {c:e}) are not all > 0: expected a \
                     positive-definite inertia [kg m²]"
                ),
            ));
        }
        // Every rigid body's principal moments: each at most the sum of the other two.
        if c > (a + b) * (1.0 + 1e-12) {
            return Err(bus_error(
                "inertia",
                format!(
                    "principal moments ({a:e}, {b:e}, {c:e}) break the triangle inequality \
                     ({c:e} > {a:e} + {b:e}): no rigid body has them"
                ),
            ));
        }
        finite("com", &self.com)?;
        finite("mount.xyz", &self.mount.xyz)?;
        finite("mount.rpy", &self.mount.rpy)?;
        if let Some(size) = self.size
            && let Some(x) = size.iter().find(|x| !(x.is_finite() && **x > 0.0))
        {
            return Err(bus_error(
                "size",
                format!("{x} is not an edge length: expected three numbers > 0 [m]"),
            ));
        }
        Ok(())
    }

    /// The bus's inertia in its own frame.
    pub fn body_inertia(&self) -> Inertia {
        Inertia {
            mass: self.mass,
            com: Vec3::from(self.com),
            rotational: self.inertia.matrix(),
        }
    }

    /// Adds the bus to `robot`: a link [`BUS_LINK`] with the bus's inertia and a fixed
    /// joint [`BUS_JOINT`] from it to the robot's root link at the mount pose. The bus is
    /// then the root of the tree.
    ///
    /// # Errors
    /// A robot that already has a link `bus` or a joint `bus_mount`, or whose links have no
    /// single root (the model's own checks name the rest).
    pub fn mount(&self, robot: &mut UrdfRobot) -> Result<(), BusError> {
        self.validate()?;
        if let Some(l) = robot.links.iter().find(|l| l.name == BUS_LINK) {
            return Err(bus_error(
                "",
                format!(
                    "the URDF already has a link named `{BUS_LINK}` (line {}): the bus cannot \
                     be added under that name",
                    l.line
                ),
            ));
        }
        if let Some(j) = robot.joints.iter().find(|j| j.name == BUS_JOINT) {
            return Err(bus_error(
                "",
                format!(
                    "the URDF already has a joint named `{BUS_JOINT}` (line {})",
                    j.line
                ),
            ));
        }
        let roots: Vec<&UrdfLink> = robot
            .links
            .iter()
            .filter(|l| robot.joints.iter().all(|j| j.child != l.name))
            .collect();
        let [root] = roots.as_slice() else {
            return Err(bus_error(
                "",
                format!(
                    "the URDF has {} root links ({}): the bus is attached to the one root",
                    roots.len(),
                    roots
                        .iter()
                        .map(|l| format!("`{}`", l.name))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        let child = root.name.clone();
        robot.links.insert(
            0,
            UrdfLink {
                name: BUS_LINK.into(),
                line: robot.line,
                inertia: self.body_inertia(),
                inertial_line: robot.line,
                visuals: Vec::new(),
            },
        );
        robot.joints.insert(
            0,
            UrdfJoint {
                name: BUS_JOINT.into(),
                line: robot.line,
                kind: UrdfJointType::Fixed,
                parent: BUS_LINK.into(),
                child,
                origin: Placement::from_xyz_rpy(self.mount.xyz, self.mount.rpy),
                axis: Vec3::new(1.0, 0.0, 0.0),
                limits: Limits::UNBOUNDED,
            },
        );
        Ok(())
    }
}

//! The immutable multibody [`Model`] built from a URDF tree, and its preallocated [`Data`].

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{DMatrix, DVector, Matrix3};

use super::crba::{Composite, ForcePair, LocalJoint};
use super::spatial::{ArticulatedInertia, Force, Inertia, Motion, Placement, Vec3, WorldInertia};
use super::urdf::{self, Limits, UrdfJointType, UrdfRobot};
use crate::Error;

/// The largest number of degrees of freedom (nv) accepted from a file.
pub const MAX_NV: usize = 256;

/// How the robot's root link is attached to the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum RootJoint {
    /// A free-flying base (Pinocchio's `JointModelFreeFlyer`): `q = (x, y, z, qx, qy, qz,
    /// qw)` — the base frame's origin in the world `[m]` and its orientation as a unit
    /// quaternion; `v = (linear velocity, angular velocity)` of the base, both in the base
    /// frame `[m/s, rad/s]`. nq = 7, nv = 6.
    #[default]
    FreeFlyer,
    /// A planar base moving in the world's x–y plane (Pinocchio's composite `PX, PY, RZ`):
    /// `q = (x, y, θ)` `[m, m, rad]`, `v` their world-frame rates. nq = nv = 3.
    Planar,
    /// The root link welded to the world (nq = nv = 0).
    Fixed,
}

impl RootJoint {
    /// `free-flyer`, `planar` or `fixed`.
    ///
    /// # Errors
    /// [`Error::UnknownRoot`] for any other name.
    pub fn from_name(name: &str) -> Result<Self, Error> {
        match name {
            "free-flyer" => Ok(Self::FreeFlyer),
            "planar" => Ok(Self::Planar),
            "fixed" => Ok(Self::Fixed),
            _ => Err(Error::UnknownRoot {
                name: name.to_string(),
            }),
        }
    }

    /// The CLI name: `free-flyer`, `planar` or `fixed`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::FreeFlyer => "free-flyer",
            Self::Planar => "planar",
            Self::Fixed => "fixed",
        }
    }

    /// Configuration entries of the root joint.
    pub fn nq(&self) -> usize {
        match self {
            Self::FreeFlyer => 7,
            Self::Planar => 3,
            Self::Fixed => 0,
        }
    }

    /// Velocity entries of the root joint.
    pub fn nv(&self) -> usize {
        match self {
            Self::FreeFlyer => 6,
            Self::Planar => 3,
            Self::Fixed => 0,
        }
    }
}

/// The motion of a one-degree-of-freedom joint about or along a unit axis of its frame.
/// Axis-aligned joints have their own variants (the fast paths of Pinocchio's `RX, RY,
/// RZ, PX, PY, PZ`); the algorithms dispatch on this closed set once per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointAxis {
    /// Rotation about the joint frame's x axis.
    RevoluteX,
    /// Rotation about y.
    RevoluteY,
    /// Rotation about z.
    RevoluteZ,
    /// Rotation about a unit axis.
    Revolute(Vec3),
    /// Translation along x.
    PrismaticX,
    /// Translation along y.
    PrismaticY,
    /// Translation along z.
    PrismaticZ,
    /// Translation along a unit axis.
    Prismatic(Vec3),
}

impl JointAxis {
    fn new(revolute: bool, axis: Vec3) -> Self {
        let exact = |e: Vec3| axis == e;
        match (
            revolute,
            exact(Vec3::x()),
            exact(Vec3::y()),
            exact(Vec3::z()),
        ) {
            (true, true, _, _) => Self::RevoluteX,
            (true, _, true, _) => Self::RevoluteY,
            (true, _, _, true) => Self::RevoluteZ,
            (true, _, _, _) => Self::Revolute(axis),
            (false, true, _, _) => Self::PrismaticX,
            (false, _, true, _) => Self::PrismaticY,
            (false, _, _, true) => Self::PrismaticZ,
            (false, _, _, _) => Self::Prismatic(axis),
        }
    }

    /// The unit axis in the joint frame.
    pub fn axis(&self) -> Vec3 {
        match *self {
            Self::RevoluteX | Self::PrismaticX => Vec3::x(),
            Self::RevoluteY | Self::PrismaticY => Vec3::y(),
            Self::RevoluteZ | Self::PrismaticZ => Vec3::z(),
            Self::Revolute(a) | Self::Prismatic(a) => a,
        }
    }

    /// Whether the joint rotates (else it slides).
    pub fn is_revolute(&self) -> bool {
        matches!(
            self,
            Self::RevoluteX | Self::RevoluteY | Self::RevoluteZ | Self::Revolute(_)
        )
    }

    /// The joint's own motion `X_J(q)` (child frame in the joint's parent-side frame).
    #[inline]
    pub fn placement(&self, q: f64) -> Placement {
        match *self {
            Self::RevoluteX => {
                let (s, c) = q.sin_cos();
                Placement::new(
                    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
                    Vec3::zeros(),
                )
            }
            Self::RevoluteY => {
                let (s, c) = q.sin_cos();
                Placement::new(
                    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
                    Vec3::zeros(),
                )
            }
            Self::RevoluteZ => {
                let (s, c) = q.sin_cos();
                Placement::new(
                    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
                    Vec3::zeros(),
                )
            }
            Self::Revolute(a) => {
                let (s, c) = q.sin_cos();
                Placement::new(super::spatial::rotation_about(&a, s, c), Vec3::zeros())
            }
            Self::PrismaticX => Placement::new(Matrix3::identity(), Vec3::new(q, 0.0, 0.0)),
            Self::PrismaticY => Placement::new(Matrix3::identity(), Vec3::new(0.0, q, 0.0)),
            Self::PrismaticZ => Placement::new(Matrix3::identity(), Vec3::new(0.0, 0.0, q)),
            Self::Prismatic(a) => Placement::new(Matrix3::identity(), a * q),
        }
    }
}

/// A moving (one-degree-of-freedom) joint of the tree, as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// The URDF joint name.
    pub name: String,
    /// The URDF type (revolute, continuous or prismatic).
    pub kind: UrdfJointType,
    /// Its motion (axis in the joint frame).
    pub axis: JointAxis,
    /// Index of its angle `[rad]` or displacement `[m]` in `q`.
    pub idx_q: usize,
    /// Index of its rate in `v` (and of its force in `τ`).
    pub idx_v: usize,
    /// The limits of `<limit>` (unbounded where absent, and for continuous joints).
    pub limits: Limits,
    /// The child link it moves.
    pub child_link: String,
    /// 1-based line of `<joint>` in the file.
    pub line: u32,
}

/// What a frame marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// A link's frame (Pinocchio `BODY`).
    Link,
    /// A moving joint's frame (Pinocchio `JOINT`; it coincides with its child link's).
    Joint,
    /// A fixed joint's frame (Pinocchio `FIXED_JOINT`; it coincides with its child link's).
    FixedJoint,
}

/// A named frame rigidly attached to a body.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The link or joint name.
    pub name: String,
    /// What it marks.
    pub kind: FrameKind,
    /// The body it is attached to (0 = the root link's body; `i ≥ 1` = moved by tree joint
    /// `i − 1`).
    pub body: usize,
    /// Its placement in the body's frame.
    pub placement: Placement,
}

/// A URDF link and where it ended up (fixed joints merge links into one body).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInfo {
    /// The URDF name.
    pub name: String,
    /// The body it belongs to (0 = root body).
    pub body: usize,
    /// The link frame in the body frame.
    pub placement: Placement,
    /// The link's own inertia, in the link frame (as read, or as replaced by
    /// [`Model::with_link_inertias`]).
    pub inertia: Inertia,
    /// 1-based line of `<link>`.
    pub line: u32,
}

/// A free-flying (or planar, or fixed-base) multibody robot: the tree of rigid bodies, its
/// joints, inertias and frames. Immutable: algorithms take it by reference with a [`Data`]
/// workspace (Pinocchio's Model/Data split), so one model serves any number of threads.
///
/// Bodies are numbered `0..n_bodies`: body 0 is the root link (welded to the world for
/// [`RootJoint::Fixed`]), body `i ≥ 1` is moved by tree joint `i − 1`, in Pinocchio's joint
/// order (depth-first from the root, the children of a link in the byte order of their
/// joints' names, as urdfdom stores them), so that `q` and `v` compare entry by entry with
/// Pinocchio's for the same URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub(crate) name: String,
    pub(crate) root: RootJoint,
    pub(crate) nq: usize,
    pub(crate) nv: usize,
    /// Parent body of each body (`parent[0] = usize::MAX`).
    pub(crate) parent: Vec<usize>,
    /// The joint frame of body `i` in its parent body's frame, `X_tree` (Featherstone §4.2).
    pub(crate) tree_placement: Vec<Placement>,
    /// Whether `X_tree`'s rotation is the identity (a fast path of forward kinematics).
    pub(crate) tree_rotation_identity: Vec<bool>,
    /// The axis of body `i`'s joint (`axes[0]` unused).
    pub(crate) axes: Vec<JointAxis>,
    /// Each body's inertia (its links merged) in the body frame.
    pub(crate) inertias: Vec<Inertia>,
    /// For each body, the velocity indices of all joints from the root to it (its support),
    /// root dofs excluded: `support[i]` is the bodies `j ≥ 1` on the path, root side first.
    pub(crate) support: Vec<Vec<usize>>,
    /// The end of each body's subtree: body `i`'s descendants are `i + 1 .. subtree_end[i]`
    /// (the numbering is depth-first, so a subtree is a contiguous range).
    pub(crate) subtree_end: Vec<usize>,
    /// Each body's inertia about its frame's origin, in its axes (`inertias` in the ten
    /// numbers of [`WorldInertia`]; the start of CRBA's composite inertias).
    pub(crate) origin_inertias: Vec<Composite>,
    /// How CRBA crosses each body's joint and reads `Sᵀ F` off a force: body `i` at
    /// `i − 1`.
    pub(crate) local_joints: Vec<LocalJoint>,
    /// The expanded parent array of the velocity indices (Featherstone §6.5): the dof
    /// before each in the path to the root (`usize::MAX` for none).
    pub(crate) dof_parent: Vec<usize>,
    /// For each velocity index `i`, the lowest index of the run `run_start[i] ..= i` of
    /// consecutive indices that are all ancestors of `i` (or `i` itself): the path to the
    /// root is a few such contiguous runs, so the factorisation works on slices.
    pub(crate) run_start: Vec<usize>,
    pub(crate) gravity: Vec3,
    pub(crate) joints: Vec<JointInfo>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) links: Vec<LinkInfo>,
    pub(crate) frame_index: HashMap<String, usize>,
    pub(crate) root_link: String,
    pub(crate) warnings: Vec<String>,
}

impl Model {
    /// Reads a URDF file and builds the model with the given root.
    ///
    /// # Errors
    /// Everything [`urdf::read`] and [`Model::from_urdf`] report.
    pub fn from_urdf_file(path: &Path, root: RootJoint) -> Result<Self, Error> {
        Self::from_urdf(&urdf::read(path)?, root)
    }

    /// Parses URDF text and builds the model.
    ///
    /// # Errors
    /// Everything [`urdf::parse`] and [`Model::from_urdf`] report.
    pub fn from_urdf_str(text: &str, root: RootJoint) -> Result<Self, Error> {
        Self::from_urdf(&urdf::parse(text)?, root)
    }

    /// Builds the model of a parsed URDF: checks the tree (unique names, existing links,
    /// one parent per link, one root, no cycle), merges fixed joints into their parent
    /// bodies (keeping their frames), orders the joints as Pinocchio does, and checks that
    /// every moving joint carries mass and that the mass matrix is positive definite at
    /// the neutral configuration. Gravity is zero ([`Model::set_gravity`]).
    ///
    /// # Errors
    /// [`Error::NoLinks`], [`Error::DuplicateName`], [`Error::UnknownLink`],
    /// [`Error::TwoParents`], [`Error::MultipleRoots`], [`Error::Cycle`],
    /// [`Error::TooManyDofs`], [`Error::MasslessSubtree`], [`Error::SingularMassMatrix`].
    pub fn from_urdf(robot: &UrdfRobot, root: RootJoint) -> Result<Self, Error> {
        if robot.links.is_empty() {
            return Err(Error::NoLinks {
                robot: robot.name.clone(),
                line: robot.line,
            });
        }
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (k, l) in robot.links.iter().enumerate() {
            if let Some(&first) = link_index.get(l.name.as_str()) {
                return Err(Error::DuplicateName {
                    what: "link",
                    name: l.name.clone(),
                    line: l.line,
                    first_line: robot.links[first].line,
                });
            }
            link_index.insert(&l.name, k);
        }
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        for (k, j) in robot.joints.iter().enumerate() {
            if let Some(&first) = joint_names.get(j.name.as_str()) {
                return Err(Error::DuplicateName {
                    what: "joint",
                    name: j.name.clone(),
                    line: j.line,
                    first_line: robot.joints[first].line,
                });
            }
            joint_names.insert(&j.name, k);
        }
        // Parent joint of each link; children (joint indices) of each link.
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        for (k, j) in robot.joints.iter().enumerate() {
            let find = |name: &str, role: &'static str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| Error::UnknownLink {
                        joint: j.name.clone(),
                        line: j.line,
                        role,
                        link: name.to_string(),
                    })
            };
            let p = find(&j.parent, "parent")?;
            let c = find(&j.child, "child")?;
            if p == c {
                return Err(Error::Cycle {
                    joint: j.name.clone(),
                    line: j.line,
                    link: j.child.clone(),
                });
            }
            if let Some(other) = parent_joint[c] {
                let o = &robot.joints[other];
                return Err(Error::TwoParents {
                    joint: j.name.clone(),
                    line: j.line,
                    link: j.child.clone(),
                    other: o.name.clone(),
                    other_line: o.line,
                });
            }
            parent_joint[c] = Some(k);
            children[p].push(k);
        }
        // urdfdom keeps the joints in a std::map: each link's children in name order.
        for c in &mut children {
            c.sort_by(|&a, &b| {
                robot.joints[a]
                    .name
                    .as_bytes()
                    .cmp(robot.joints[b].name.as_bytes())
            });
        }
        let roots: Vec<usize> = (0..robot.links.len())
            .filter(|&l| parent_joint[l].is_none())
            .collect();
        let root_link = match roots.as_slice() {
            [r] => *r,
            [] => {
                // Every link has a parent: the joints form at least one cycle.
                let j = &robot.joints[0];
                return Err(Error::Cycle {
                    joint: j.name.clone(),
                    line: j.line,
                    link: j.child.clone(),
                });
            }
            [a, b, ..] => {
                let (la, lb) = (&robot.links[*a], &robot.links[*b]);
                return Err(Error::MultipleRoots {
                    count: roots.len(),
                    first: la.name.clone(),
                    first_line: la.line,
                    second: lb.name.clone(),
                    second_line: lb.line,
                });
            }
        };

        let mut model = Model {
            name: robot.name.clone(),
            root,
            nq: root.nq(),
            nv: root.nv(),
            parent: vec![usize::MAX],
            tree_placement: vec![Placement::IDENTITY],
            tree_rotation_identity: vec![true],
            axes: vec![JointAxis::RevoluteZ],
            inertias: vec![Inertia::ZERO],
            support: vec![Vec::new()],
            subtree_end: Vec::new(),
            origin_inertias: Vec::new(),
            local_joints: Vec::new(),
            dof_parent: Vec::new(),
            run_start: Vec::new(),
            gravity: Vec3::zeros(),
            joints: Vec::new(),
            frames: Vec::new(),
            links: Vec::new(),
            frame_index: HashMap::new(),
            root_link: robot.links[root_link].name.clone(),
            warnings: robot.warnings.clone(),
        };
        // Depth-first, preorder, with an explicit stack (a long chain of fixed joints must
        // not overflow the call stack); children are pushed in reverse so that the first in
        // name order is visited first, and a moving joint's body is numbered when its child
        // link is visited, which is Pinocchio's numbering.
        enum Via {
            Root,
            Fixed {
                joint: usize,
                body: usize,
                frame: Placement,
            },
            Moving {
                joint: usize,
                parent: usize,
                frame: Placement,
            },
        }
        let mut visited = vec![false; robot.links.len()];
        let mut stack: Vec<(usize, Via)> = vec![(root_link, Via::Root)];
        while let Some((l, via)) = stack.pop() {
            if visited[l] {
                let k = parent_joint[l].expect("a visited child has a parent joint");
                let j = &robot.joints[k];
                return Err(Error::Cycle {
                    joint: j.name.clone(),
                    line: j.line,
                    link: j.child.clone(),
                });
            }
            visited[l] = true;
            let (body, in_body) = match via {
                Via::Root => (0, Placement::IDENTITY),
                Via::Fixed { joint, body, frame } => {
                    model.frames.push(Frame {
                        name: robot.joints[joint].name.clone(),
                        kind: FrameKind::FixedJoint,
                        body,
                        placement: frame,
                    });
                    (body, frame)
                }
                Via::Moving {
                    joint,
                    parent,
                    frame,
                } => {
                    let j = &robot.joints[joint];
                    let b = model.parent.len();
                    let revolute = j.kind != UrdfJointType::Prismatic;
                    if model.nv + 1 > MAX_NV {
                        return Err(Error::TooManyDofs {
                            joint: j.name.clone(),
                            line: j.line,
                            nv: model.nv + 1,
                            limit: MAX_NV,
                        });
                    }
                    model.parent.push(parent);
                    model.tree_placement.push(frame);
                    model
                        .tree_rotation_identity
                        .push(frame.rotation == Matrix3::identity());
                    model.axes.push(JointAxis::new(revolute, j.axis));
                    model.inertias.push(Inertia::ZERO);
                    let mut support = model.support[parent].clone();
                    support.push(b);
                    model.support.push(support);
                    model.joints.push(JointInfo {
                        name: j.name.clone(),
                        kind: j.kind,
                        axis: JointAxis::new(revolute, j.axis),
                        idx_q: model.nq,
                        idx_v: model.nv,
                        limits: j.limits,
                        child_link: j.child.clone(),
                        line: j.line,
                    });
                    model.nq += 1;
                    model.nv += 1;
                    model.frames.push(Frame {
                        name: j.name.clone(),
                        kind: FrameKind::Joint,
                        body: b,
                        placement: Placement::IDENTITY,
                    });
                    (b, Placement::IDENTITY)
                }
            };
            let link = &robot.links[l];
            model.inertias[body] = model.inertias[body].merged(&link.inertia.transformed(&in_body));
            model.links.push(LinkInfo {
                name: link.name.clone(),
                body,
                placement: in_body,
                inertia: link.inertia,
                line: link.line,
            });
            model.frames.push(Frame {
                name: link.name.clone(),
                kind: FrameKind::Link,
                body,
                placement: in_body,
            });
            for &k in children[l].iter().rev() {
                let j = &robot.joints[k];
                let c = link_index[j.child.as_str()];
                let frame = in_body.compose(&j.origin);
                let via = match j.kind {
                    UrdfJointType::Fixed => Via::Fixed {
                        joint: k,
                        body,
                        frame,
                    },
                    _ => Via::Moving {
                        joint: k,
                        parent: body,
                        frame,
                    },
                };
                stack.push((c, via));
            }
        }
        if let Some(l) = (0..robot.links.len()).find(|&l| !visited[l]) {
            // Unreached with one root and one parent per link: the link is on a cycle.
            let j = &robot.joints[parent_joint[l].expect("non-root link")];
            return Err(Error::Cycle {
                joint: j.name.clone(),
                line: j.line,
                link: robot.links[l].name.clone(),
            });
        }
        model.finish()?;
        Ok(model)
    }

    /// Checks what the mass matrix needs: every moving joint carries mass (a slider) or
    /// mass or rotational inertia (a hinge) in its subtree, the root carries mass, and the
    /// mass matrix is positive definite at the neutral configuration.
    fn finish(&mut self) -> Result<(), Error> {
        let n = self.parent.len();
        let mut mass = vec![0.0; n];
        let mut rot = vec![0.0; n];
        for i in (0..n).rev() {
            mass[i] += self.inertias[i].mass;
            rot[i] += self.inertias[i].rotational.trace();
            if i > 0 {
                let p = self.parent[i];
                mass[p] += mass[i];
                rot[p] += rot[i];
            }
        }
        for i in 1..n {
            let j = &self.joints[i - 1];
            let revolute = self.axes[i].is_revolute();
            let carries = if revolute {
                mass[i] > 0.0 || rot[i] > 0.0
            } else {
                mass[i] > 0.0
            };
            if !carries {
                return Err(Error::MasslessSubtree {
                    joint: j.name.clone(),
                    line: j.line,
                    missing: if revolute { "mass or inertia" } else { "mass" },
                });
            }
        }
        if self.root != RootJoint::Fixed && !(mass[0] > 0.0) {
            return Err(Error::SingularMassMatrix {
                index: 0,
                dof: self.describe_velocity_index(0),
                pivot: 0.0,
            });
        }
        self.subtree_end = (1..=n).collect();
        for i in (1..n).rev() {
            let p = self.parent[i];
            self.subtree_end[p] = self.subtree_end[p].max(self.subtree_end[i]);
        }
        self.origin_inertias = self.inertias.iter().map(Composite::about_origin).collect();
        self.local_joints = (1..n).map(|i| LocalJoint::new(self, i)).collect();
        let nvr = self.root.nv();
        self.dof_parent = (0..self.nv)
            .map(|k| {
                if k < nvr {
                    k.wrapping_sub(1)
                } else {
                    let p = self.parent[k - nvr + 1];
                    if p >= 1 {
                        nvr + p - 1
                    } else {
                        nvr.wrapping_sub(1)
                    }
                }
            })
            .collect();
        self.run_start = (0..self.nv).collect();
        for i in 1..self.nv {
            if self.dof_parent[i] == i - 1 {
                self.run_start[i] = self.run_start[i - 1];
            }
        }
        self.frame_index.clear();
        // Links first, then joints: a name used by both finds the link.
        for pass in [FrameKind::Link, FrameKind::Joint] {
            for (k, f) in self.frames.iter().enumerate() {
                let matches = match pass {
                    FrameKind::Link => f.kind == FrameKind::Link,
                    _ => f.kind != FrameKind::Link,
                };
                if matches {
                    self.frame_index.entry(f.name.clone()).or_insert(k);
                }
            }
        }
        let mut data = Data::new(self);
        let q = self.neutral();
        super::algorithms::crba(self, &mut data, q.as_slice());
        if let Err((index, pivot)) = super::linalg::ltdl_factor(self, &mut data) {
            return Err(Error::SingularMassMatrix {
                index,
                dof: self.describe_velocity_index(index),
                pivot,
            });
        }
        Ok(())
    }

    /// `"joint \"elbow\" (line 30)"` or `"the free-flyer root (v[4])"`.
    pub fn describe_velocity_index(&self, index: usize) -> String {
        if index < self.root.nv() {
            let line = self.links.first().map_or(0, |l| l.line);
            return format!(
                "the {} root of link \"{}\" (v[{index}], line {line})",
                self.root.name(),
                self.root_link
            );
        }
        match self.joints.get(index - self.root.nv()) {
            Some(j) => format!("joint \"{}\" (line {})", j.name, j.line),
            None => format!("v[{index}]"),
        }
    }

    /// The robot's name (`<robot name>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The root joint.
    pub fn root(&self) -> RootJoint {
        self.root
    }

    /// The name of the root link (the body whose frame the root joint moves; where a
    /// spacecraft's thrusters are mounted).
    pub fn root_link(&self) -> &str {
        &self.root_link
    }

    /// The frame of the root link (body 0): where a spacecraft's thrusters are mounted.
    pub fn root_frame(&self) -> usize {
        self.frame_index[self.root_link.as_str()]
    }

    /// Configuration size `nq` (7 + joints for a free-flyer, 3 + joints planar, joints fixed).
    pub fn nq(&self) -> usize {
        self.nq
    }

    /// Velocity size `nv` (6 + joints, 3 + joints, joints).
    pub fn nv(&self) -> usize {
        self.nv
    }

    /// The parent body of body `body` (body 0, the root, is its own).
    pub fn parent_body(&self, body: usize) -> usize {
        if body == 0 { 0 } else { self.parent[body] }
    }

    /// Number of bodies, the root body included (one per moving joint, plus one).
    pub fn n_bodies(&self) -> usize {
        self.parent.len()
    }

    /// The moving joints of the tree, in `q`/`v` order (the root joint is not among them).
    pub fn joints(&self) -> &[JointInfo] {
        &self.joints
    }

    /// A moving joint by name.
    pub fn joint(&self, name: &str) -> Option<&JointInfo> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// The frames: every link's and every joint's, in Pinocchio's order.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The URDF links, each with its body, placement in it and inertia.
    pub fn links(&self) -> &[LinkInfo] {
        &self.links
    }

    /// Each body's inertia (its links merged), in the body frame; body 0 is the root link's.
    pub fn body_inertias(&self) -> &[Inertia] {
        &self.inertias
    }

    /// The index of the frame called `name` (a link's, else a joint's).
    ///
    /// # Errors
    /// [`Error::UnknownFrame`] naming every frame, or the nearest ones.
    pub fn frame_id(&self, name: &str) -> Result<usize, Error> {
        self.frame_index
            .get(name)
            .copied()
            .ok_or_else(|| Error::UnknownFrame {
                name: name.to_string(),
                examples: crate::names::not_a_frame(self, name),
            })
    }

    /// Gravity in the world frame `[m/s²]` (zero unless set).
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// Sets gravity in the world frame `[m/s²]`, e.g. `(0, 0, −9.81)` on the ground.
    pub fn set_gravity(&mut self, g: Vec3) {
        self.gravity = g;
    }

    /// Non-fatal findings while reading the URDF (e.g. inertias breaking the triangle
    /// inequality, which Pinocchio loads as well).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The total mass of all links, the root's included `[kg]`.
    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().map(|i| i.mass).sum()
    }

    /// The neutral configuration: the base at the origin, identity orientation, all joints
    /// at zero.
    pub fn neutral(&self) -> DVector<f64> {
        let mut q = DVector::zeros(self.nq);
        if self.root == RootJoint::FreeFlyer {
            q[6] = 1.0;
        }
        q
    }

    /// The layout of `q` in words, for messages.
    pub fn q_layout(&self) -> String {
        let joints = self.joints.len();
        match self.root {
            RootJoint::FreeFlyer => format!("x, y, z, qx, qy, qz, qw, then {joints} joints"),
            RootJoint::Planar => format!("x, y, theta, then {joints} joints"),
            RootJoint::Fixed => format!("{joints} joints"),
        }
    }

    /// The layout of `v` in words, for messages.
    pub fn v_layout(&self) -> String {
        let joints = self.joints.len();
        match self.root {
            RootJoint::FreeFlyer => format!(
                "base linear and angular velocity in the base frame, then {joints} joint rates"
            ),
            RootJoint::Planar => format!("xdot, ydot, thetadot, then {joints} joint rates"),
            RootJoint::Fixed => format!("{joints} joint rates"),
        }
    }

    /// Checks a configuration: length nq, finite, and for a free-flyer a unit quaternion
    /// within `1e-9`.
    ///
    /// # Errors
    /// [`Error::WrongLength`], [`Error::NonFinite`], [`Error::QuaternionNotNormalized`].
    pub fn check_configuration(&self, q: &[f64]) -> Result<(), Error> {
        check_vector("q", q, self.nq, || self.q_layout())?;
        if self.root == RootJoint::FreeFlyer {
            let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
            const TOL: f64 = 1e-9;
            if !((norm - 1.0).abs() <= TOL) {
                return Err(Error::QuaternionNotNormalized {
                    norm,
                    tolerance: TOL,
                });
            }
        }
        Ok(())
    }

    /// Checks a velocity (or acceleration): length nv, finite.
    ///
    /// # Errors
    /// [`Error::WrongLength`], [`Error::NonFinite`].
    pub fn check_velocity(&self, what: &'static str, v: &[f64]) -> Result<(), Error> {
        check_vector(what, v, self.nv, || self.v_layout())
    }

    /// A copy of the model with each link's inertia replaced by `f(link)` (e.g. scaled,
    /// for the controller's model of a robot whose URDF masses are uncertain); the bodies
    /// are merged again and checked as in [`Model::from_urdf`].
    ///
    /// # Errors
    /// [`Error::InvalidInertia`] for a negative or non-finite mass or a rotational inertia
    /// that is not symmetric positive semi-definite; [`Error::MasslessSubtree`] and
    /// [`Error::SingularMassMatrix`] as when loading.
    pub fn with_link_inertias(
        &self,
        mut f: impl FnMut(&LinkInfo) -> Inertia,
    ) -> Result<Model, Error> {
        let mut out = self.clone();
        for b in &mut out.inertias {
            *b = Inertia::ZERO;
        }
        for link in &mut out.links {
            let new = f(link);
            let bad = |message: String| Error::InvalidInertia {
                link: link.name.clone(),
                message,
            };
            if !(new.mass.is_finite() && new.mass >= 0.0) {
                return Err(bad(format!(
                    "mass {} kg, expected finite and >= 0",
                    new.mass
                )));
            }
            if !new
                .com
                .iter()
                .chain(new.rotational.iter())
                .all(|x| x.is_finite())
            {
                return Err(bad("non-finite centre of mass or inertia".to_string()));
            }
            if (new.rotational - new.rotational.transpose()).amax()
                > 1e-12 * new.rotational.amax().max(1e-300)
            {
                return Err(bad("rotational inertia not symmetric".to_string()));
            }
            let min = super::spatial::symmetric_eigenvalues3(&new.rotational)[0];
            if !(min >= -1e-9 * new.rotational.amax()) {
                return Err(bad(format!(
                    "rotational inertia not positive semi-definite (eigenvalue {min:e})"
                )));
            }
            link.inertia = new;
            out.inertias[link.body] =
                out.inertias[link.body].merged(&new.transformed(&link.placement));
        }
        out.finish()?;
        Ok(out)
    }
}

fn check_vector(
    what: &'static str,
    x: &[f64],
    n: usize,
    layout: impl Fn() -> String,
) -> Result<(), Error> {
    if x.len() != n {
        return Err(Error::WrongLength {
            what,
            got: x.len(),
            expected: n,
            layout: layout(),
        });
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::NonFinite { what, index, value });
    }
    Ok(())
}

/// The workspace of the algorithms for one [`Model`]: every buffer they need, allocated
/// once ([`Data::new`]); no algorithm allocates. One per thread. The algorithms index it
/// by the model's sizes: a `Data` made for another model makes them panic (or, for one of
/// the same sizes, hold that model's results until recomputed).
#[derive(Debug, Clone)]
#[allow(non_snake_case)] // M is the standard name of the mass matrix.
pub struct Data {
    /// Body placements in the world (`oMi`).
    pub(crate) o_m: Vec<Placement>,
    /// `(sin, cos)` of each tree joint's coordinate.
    pub(crate) sin_cos: Vec<(f64, f64)>,
    /// Body spatial velocities, world frame, about the world origin.
    pub(crate) o_v: Vec<Motion>,
    /// Body spatial accelerations, world frame, about the world origin.
    pub(crate) o_a: Vec<Motion>,
    /// Motion subspace column of each tree joint, world frame (index 0 unused).
    pub(crate) o_s: Vec<Motion>,
    /// Motion subspace columns of the root joint, world frame.
    pub(crate) root_s: [Motion; 6],
    /// Velocity-product accelerations `c_i = v_i × S_i q̇_i` (root: its own).
    pub(crate) o_c: Vec<Motion>,
    /// Body forces (RNEA), world frame.
    pub(crate) o_f: Vec<Force>,
    /// Body inertias, world frame.
    pub(crate) o_i: Vec<WorldInertia>,
    /// Composite inertias (CRBA), each about its body's origin in its body's axes.
    pub(crate) ycrb: Vec<Composite>,
    /// CRBA's force set: `Ic_i S_i` of each body's joint, in the frame of the body the
    /// backward pass has carried it to, bodies `2b` and `2b + 1` in pair `b` (body 0's
    /// lane unused).
    pub(crate) crba_f: Vec<ForcePair>,
    /// Articulated inertias (ABA), world frame.
    pub(crate) ia: Vec<ArticulatedInertia>,
    /// Articulated bias forces (ABA).
    pub(crate) pa: Vec<Force>,
    /// `U_i = IA_i S_i` (ABA).
    pub(crate) u: Vec<Force>,
    /// `1 / D_i` (ABA).
    pub(crate) d_inv: Vec<f64>,
    /// `u_i = τ_i − S_iᵀ p_i` (ABA).
    pub(crate) u_tau: Vec<f64>,
    /// The joint-space mass matrix (CRBA) `[kg, kg·m, kg·m²]`.
    pub(crate) M: DMatrix<f64>,
    /// Its `Lᵀ D L` factors (Featherstone §6.5).
    pub(crate) ltdl: DMatrix<f64>,
    /// Generalised forces (RNEA, nle).
    pub(crate) tau: DVector<f64>,
    /// Generalised accelerations (ABA, solves).
    pub(crate) ddq: DVector<f64>,
    /// A frame Jacobian, 6 × nv.
    pub(crate) frame_jacobian: DMatrix<f64>,
    /// Runge–Kutta–Munthe-Kaas stages: `[k1, k2, k3, k4]` of 2 nv each, and a stage state.
    pub(crate) rk_k: [DVector<f64>; 4],
    pub(crate) rk_q: DVector<f64>,
    pub(crate) rk_v: DVector<f64>,
    pub(crate) rk_theta: DVector<f64>,
    /// The buffers and results of [`super::rnea_derivatives`] and
    /// [`super::aba_derivatives`].
    pub(crate) derivatives: super::derivatives::Workspace,
}

impl Data {
    /// Allocates the workspace of `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_bodies();
        let nv = model.nv;
        Data {
            o_m: vec![Placement::IDENTITY; n],
            sin_cos: vec![(0.0, 1.0); n],
            o_v: vec![Motion::ZERO; n],
            o_a: vec![Motion::ZERO; n],
            o_s: vec![Motion::ZERO; n],
            root_s: [Motion::ZERO; 6],
            o_c: vec![Motion::ZERO; n],
            o_f: vec![Force::ZERO; n],
            o_i: vec![WorldInertia::ZERO; n],
            ycrb: vec![Composite::default(); n],
            crba_f: vec![ForcePair::default(); n.div_ceil(2)],
            ia: vec![ArticulatedInertia::zeros(); n],
            pa: vec![Force::ZERO; n],
            u: vec![Force::ZERO; n],
            d_inv: vec![0.0; n],
            u_tau: vec![0.0; n],
            M: DMatrix::zeros(nv, nv),
            ltdl: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            frame_jacobian: DMatrix::zeros(6, nv),
            rk_k: std::array::from_fn(|_| DVector::zeros(2 * nv)),
            rk_q: DVector::zeros(model.nq),
            rk_v: DVector::zeros(nv),
            rk_theta: DVector::zeros(2 * nv),
            derivatives: super::derivatives::Workspace::new(model),
        }
    }

    /// The mass matrix of the last [`super::crba`] `[kg, kg·m, kg·m²]` (nv × nv, symmetric).
    #[allow(non_snake_case)] // M is the standard name.
    pub fn M(&self) -> &DMatrix<f64> {
        &self.M
    }

    /// The generalised forces of the last [`super::rnea`] or [`super::nle`].
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The accelerations of the last [`super::aba`] or solve.
    pub fn ddq(&self) -> &DVector<f64> {
        &self.ddq
    }

    /// Body `i`'s placement in the world after [`super::forward_kinematics`].
    pub fn body_placement(&self, body: usize) -> &Placement {
        &self.o_m[body]
    }

    /// Body `i`'s spatial velocity (world frame, about the world origin) after
    /// [`super::forward_kinematics_velocity`].
    pub fn body_velocity(&self, body: usize) -> &Motion {
        &self.o_v[body]
    }
}

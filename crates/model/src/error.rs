//! Errors of the model crate.

use spacemanip_settings::InvalidConfig;

/// What can go wrong when building a [`crate::Model`] or a [`crate::multibody::Model`]
/// from a URDF file, or when checking a state against a model. Every variant that comes
/// from a file names the element and its 1-based line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter of the paper's robot is non-finite or outside its admissible range,
    /// named by its key in [`crate::Params`], e.g. `l[1]` or `m0`.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidConfig),
    /// The URDF file cannot be read.
    #[error("{path}: cannot read: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        message: String,
    },
    /// The URDF file is larger than the limit.
    #[error("{path}: {size} bytes is too large for a URDF file (limit {limit} bytes)")]
    FileTooLarge {
        /// The file.
        path: String,
        /// Its size `[bytes]`.
        size: u64,
        /// The limit [`crate::multibody::urdf::MAX_FILE_BYTES`].
        limit: u64,
    },
    /// The text is not well-formed XML (or exceeds the XML node limit).
    #[error("line {line}, column {column}: not valid XML: {message}")]
    Xml {
        /// 1-based line.
        line: u32,
        /// 1-based column (0 if unknown).
        column: u32,
        /// What the XML parser says.
        message: String,
    },
    /// A document type or entity declaration: refused, never expanded or read.
    #[error(
        "line {line}: <!{declaration} …> refused: URDF needs no document type or entity \
         declarations, and entities are never expanded or read (entity-expansion and \
         external-entity attacks)"
    )]
    DtdRefused {
        /// 1-based line of the declaration.
        line: u32,
        /// `DOCTYPE` or `ENTITY`.
        declaration: String,
    },
    /// The root element is not `<robot>`.
    #[error("line {line}: the root element is <{found}>, expected <robot>")]
    NoRobot {
        /// The root element's tag.
        found: String,
        /// Its line.
        line: u32,
    },
    /// A required attribute is missing.
    #[error("line {line}: {element}: missing attribute `{attribute}`")]
    MissingAttribute {
        /// The element, e.g. `<joint name="elbow"> <axis>`.
        element: String,
        /// The attribute.
        attribute: &'static str,
        /// Its line.
        line: u32,
    },
    /// A required child element is missing.
    #[error("line {line}: {element}: missing <{child}>")]
    MissingElement {
        /// The element.
        element: String,
        /// The missing child's tag.
        child: &'static str,
        /// The element's line.
        line: u32,
    },
    /// An attribute's value cannot be used.
    #[error("line {line}: {element}: `{attribute}` = \"{value}\" is invalid: expected {expected}")]
    InvalidValue {
        /// The element.
        element: String,
        /// The attribute.
        attribute: &'static str,
        /// Its line.
        line: u32,
        /// The text found (at most 80 characters).
        value: String,
        /// What is admissible.
        expected: &'static str,
    },
    /// A link's mass is negative.
    #[error("line {line}: link \"{link}\": mass {value} kg is negative, expected >= 0")]
    NegativeMass {
        /// The link.
        link: String,
        /// The line of its `<inertial>`.
        line: u32,
        /// The mass.
        value: f64,
    },
    /// A link's rotational inertia is not positive semi-definite.
    #[error(
        "line {line}: link \"{link}\": the inertia tensor is not positive semi-definite \
         (smallest eigenvalue {eigenvalue:e} kg·m²)"
    )]
    InertiaNotPositive {
        /// The link.
        link: String,
        /// The line of its `<inertia>`.
        line: u32,
        /// The smallest eigenvalue.
        eigenvalue: f64,
    },
    /// A moving joint's axis is zero.
    #[error("line {line}: joint \"{joint}\": the axis is zero, expected a non-zero vector")]
    ZeroAxis {
        /// The joint.
        joint: String,
        /// The line of its `<axis>`.
        line: u32,
    },
    /// A joint type that the model does not support inside the tree.
    #[error(
        "line {line}: joint \"{joint}\": type \"{kind}\" is unsupported inside the tree \
         (supported: revolute, continuous, prismatic, fixed; a free-flying or planar base \
         is chosen with the root, not in the file)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its line.
        line: u32,
        /// Its type.
        kind: String,
    },
    /// A `<mimic>` joint (its coupling is not modelled, and it is never made independent).
    #[error(
        "line {line}: joint \"{joint}\": <mimic joint=\"{leader}\"> is not supported (a \
         mimic joint is neither modelled nor silently made independent)"
    )]
    MimicJoint {
        /// The joint.
        joint: String,
        /// The line of `<mimic>`.
        line: u32,
        /// The joint it mimics.
        leader: String,
    },
    /// Two links or two joints share a name.
    #[error("line {line}: {what} \"{name}\" is defined twice (first at line {first_line})")]
    DuplicateName {
        /// `link` or `joint`.
        what: &'static str,
        /// The name.
        name: String,
        /// The line of the second definition.
        line: u32,
        /// The line of the first.
        first_line: u32,
    },
    /// A joint names a link that does not exist.
    #[error("line {line}: joint \"{joint}\": {role} link \"{link}\" does not exist")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// Its line.
        line: u32,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    #[error(
        "line {line}: joint \"{joint}\": link \"{link}\" already has a parent (joint \
         \"{other}\", line {other_line}); a link has one parent in a tree"
    )]
    TwoParents {
        /// The second joint.
        joint: String,
        /// Its line.
        line: u32,
        /// The link.
        link: String,
        /// The first joint.
        other: String,
        /// Its line.
        other_line: u32,
    },
    /// The joints form a cycle.
    #[error(
        "line {line}: joint \"{joint}\" closes a cycle (link \"{link}\" is its own \
         ancestor); URDF describes trees"
    )]
    Cycle {
        /// A joint on the cycle.
        joint: String,
        /// Its line.
        line: u32,
        /// A link on the cycle.
        link: String,
    },
    /// More than one link has no parent.
    #[error(
        "{} links have no parent joint (\"{}\" at line {}, \"{}\" at line {}): expected \
         exactly one root link",
        count,
        first,
        first_line,
        second,
        second_line
    )]
    MultipleRoots {
        /// How many roots.
        count: usize,
        /// The first root.
        first: String,
        /// Its line.
        first_line: u32,
        /// The second root.
        second: String,
        /// Its line.
        second_line: u32,
    },
    /// The robot has no links.
    #[error("line {line}: <robot name=\"{robot}\"> has no <link>")]
    NoLinks {
        /// The robot's name.
        robot: String,
        /// The line of `<robot>`.
        line: u32,
    },
    /// A moving joint carries nothing: its whole subtree has no mass (or, for a revolute
    /// joint, neither mass nor rotational inertia), so the mass matrix is singular.
    #[error(
        "line {line}: joint \"{joint}\": its whole subtree has no {missing} (mass matrix \
         singular); give a link below it an <inertial>"
    )]
    MasslessSubtree {
        /// The joint.
        joint: String,
        /// Its line.
        line: u32,
        /// `mass` or `mass or inertia`.
        missing: &'static str,
    },
    /// The mass matrix is not positive definite at the neutral configuration.
    #[error(
        "the mass matrix is singular at the neutral configuration (pivot {pivot:e} at \
         velocity index {index}, {dof}): the bodies cannot resist that motion"
    )]
    SingularMassMatrix {
        /// The velocity index.
        index: usize,
        /// What that index is (joint name and line, or the root).
        dof: String,
        /// The failing pivot.
        pivot: f64,
    },
    /// More degrees of freedom than the limit.
    #[error(
        "line {line}: joint \"{joint}\": the robot has more than {limit} degrees of freedom \
         (this joint would be number {nv}), the limit of this tool"
    )]
    TooManyDofs {
        /// The joint past the limit.
        joint: String,
        /// Its line.
        line: u32,
        /// The robot's nv so far.
        nv: usize,
        /// The limit [`crate::multibody::MAX_NV`].
        limit: usize,
    },
    /// A frame name that the model does not have.
    #[error("no frame named \"{name}\" (frames are the link and joint names; {examples})")]
    UnknownFrame {
        /// The name asked for.
        name: String,
        /// Every frame, or the nearest ones ([`crate::names::not_a_frame`]).
        examples: String,
    },
    /// A root joint name that is not one of the three.
    #[error("root \"{name}\" is unknown: expected free-flyer, planar or fixed")]
    UnknownRoot {
        /// The name given.
        name: String,
    },
    /// A configuration, velocity or force vector of the wrong length.
    #[error("{what} has {got} entries, expected {expected} ({layout})")]
    WrongLength {
        /// `q`, `v` or `tau`.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The model's nq or nv.
        expected: usize,
        /// The layout, e.g. `x, y, z, qx, qy, qz, qw, then 3 joints`.
        layout: String,
    },
    /// A non-finite entry.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// `q`, `v` or `tau`.
        what: &'static str,
        /// The index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The free-flyer's quaternion is not of unit norm.
    #[error(
        "q[3..7] (qx, qy, qz, qw) has norm {norm}, expected 1 within {tolerance:e} \
         (a unit quaternion)"
    )]
    QuaternionNotNormalized {
        /// Its norm.
        norm: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// A scaled or replaced link inertia is invalid.
    #[error("link \"{link}\": {message}")]
    InvalidInertia {
        /// The link.
        link: String,
        /// What is wrong.
        message: String,
    },
}

//! Reading URDF files: the elements that affect the dynamics, with their line numbers.
//!
//! The XML layer is [`roxmltree`] with its default options, which refuse a document type
//! declaration (`<!DOCTYPE … [ <!ENTITY … > ]>`) and never read a file or a URL; before
//! it, the text is scanned for `<!DOCTYPE` and `<!ENTITY` and refused outright, so neither
//! an entity-expansion bomb nor an external entity (`SYSTEM "file:///…"`) is ever expanded
//! or opened. The file is bounded ([`MAX_FILE_BYTES`]) and so is the XML tree
//! ([`MAX_XML_NODES`]).
//!
//! Read: `<robot>`, `<link name>` with `<inertial>` (`<origin xyz rpy>`, `<mass value>`,
//! `<inertia ixx ixy ixz iyy iyz izz>`), `<joint name type>` with `<parent link>`,
//! `<child link>`, `<origin>`, `<axis xyz>` (default `1 0 0`), `<limit lower upper effort
//! velocity>` and `<mimic>` (refused), and for drawing only, each link's `<visual>`
//! elements ([`Visual`]: `<origin>`, `<geometry>` with one `<box size>`, `<cylinder radius
//! length>`, `<sphere radius>` or `<mesh filename scale>`, and `<material>` with its `<color
//! rgba>` or the name of a material defined elsewhere in the file). A mesh's file name is
//! kept as written and never opened here: the runner resolves and reads it for the report.
//! Everything else — collisions, textures, transmissions, gazebo tags, comments — is
//! ignored.

use std::path::Path;

use nalgebra::Matrix3;

use super::spatial::{Inertia, Placement, Vec3};
use crate::Error;

/// The largest URDF file accepted `[bytes]` (8 MiB; real robots' files are below 1 MiB).
pub const MAX_FILE_BYTES: u64 = 8 * 1024 * 1024;
/// The largest XML tree accepted (nodes, including text and comments).
pub const MAX_XML_NODES: u32 = 1_000_000;

/// The type of a URDF joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrdfJointType {
    /// `revolute`: a hinge with limits.
    Revolute,
    /// `continuous`: a hinge without position limits (one angle here, nq = nv = 1).
    Continuous,
    /// `prismatic`: a slider.
    Prismatic,
    /// `fixed`: no motion; the child is merged into the parent body.
    Fixed,
}

/// Joint limits from `<limit>`; absent values are unbounded (`±∞`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lower position limit `[rad]` or `[m]` (`−∞` if none).
    pub lower: f64,
    /// Upper position limit `[rad]` or `[m]` (`+∞` if none).
    pub upper: f64,
    /// Largest effort `[N·m]` or `[N]` (`+∞` if none).
    pub effort: f64,
    /// Largest speed `[rad/s]` or `[m/s]` (`+∞` if none).
    pub velocity: f64,
}

impl Limits {
    /// No limits at all.
    pub const UNBOUNDED: Limits = Limits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        effort: f64::INFINITY,
        velocity: f64::INFINITY,
    };
}

/// A `<link>`.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfLink {
    /// Its name.
    pub name: String,
    /// 1-based line of `<link>`.
    pub line: u32,
    /// The inertia in the link frame (zero without `<inertial>`).
    pub inertia: Inertia,
    /// 1-based line of `<inertial>` (that of `<link>` without one).
    pub inertial_line: u32,
    /// Its `<visual>` elements, in file order (drawing only; no effect on the dynamics).
    pub visuals: Vec<Visual>,
}

/// The shape of a `<visual>`, in the visual's frame `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// `<box size>`: edge lengths, centred on the origin.
    Box {
        /// Edge lengths along x, y, z `[m]`.
        size: [f64; 3],
    },
    /// `<cylinder radius length>`: its axis along z, centred on the origin.
    Cylinder {
        /// Radius `[m]`.
        radius: f64,
        /// Length along z `[m]`.
        length: f64,
    },
    /// `<sphere radius>`, centred on the origin.
    Sphere {
        /// Radius `[m]`.
        radius: f64,
    },
    /// `<mesh filename scale>`: a mesh file, its coordinates scaled per axis.
    Mesh {
        /// The file name as written (`package://…`, `file://…` or a path).
        filename: String,
        /// Scale along x, y, z (default `1 1 1`).
        scale: [f64; 3],
    },
}

/// A link's `<visual>`: what it looks like (drawing only).
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    /// The visual's frame in the link frame (`<origin>`).
    pub origin: Placement,
    /// Its shape.
    pub geometry: Geometry,
    /// Its colour, red, green, blue, alpha in `[0, 1]` (`<material>`'s `<color rgba>`, or
    /// that of the material it names); `None` without one.
    pub color: Option<[f64; 4]>,
    /// 1-based line of `<visual>`.
    pub line: u32,
}

/// A `<joint>`.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    /// Its name.
    pub name: String,
    /// 1-based line of `<joint>`.
    pub line: u32,
    /// Its type.
    pub kind: UrdfJointType,
    /// The parent link's name.
    pub parent: String,
    /// The child link's name.
    pub child: String,
    /// The joint frame in the parent link's frame (`<origin>`).
    pub origin: Placement,
    /// The unit axis in the joint frame (`<axis>`, normalised).
    pub axis: Vec3,
    /// `<limit>` (unbounded for continuous and fixed joints).
    pub limits: Limits,
}

/// A parsed URDF: the links and joints in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfRobot {
    /// `<robot name>`.
    pub name: String,
    /// 1-based line of `<robot>`.
    pub line: u32,
    /// The links, in file order.
    pub links: Vec<UrdfLink>,
    /// The joints, in file order.
    pub joints: Vec<UrdfJoint>,
    /// Non-fatal findings (inertias that break the triangle inequality, …).
    pub warnings: Vec<String>,
}

/// Reads and parses a URDF file.
///
/// # Errors
/// [`Error::Io`] if it cannot be read, [`Error::FileTooLarge`] beyond [`MAX_FILE_BYTES`],
/// and everything [`parse`] reports.
pub fn read(path: &Path) -> Result<UrdfRobot, Error> {
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    use crate::files::{BoundedReadError, read_bounded};
    let too_large = |size| Error::FileTooLarge {
        path: path.display().to_string(),
        size,
        limit: MAX_FILE_BYTES,
    };
    let bytes = read_bounded(path, MAX_FILE_BYTES).map_err(|e| match e {
        BoundedReadError::Io(e) => io(e),
        BoundedReadError::NotAFile => Error::Io {
            path: path.display().to_string(),
            message: "not a regular file".to_string(),
        },
        BoundedReadError::TooLarge(size) => too_large(size),
    })?;
    let text = String::from_utf8(bytes).map_err(|e| Error::Xml {
        line: line_of_offset_bytes(e.as_bytes(), e.utf8_error().valid_up_to()),
        column: 0,
        message: "the file is not UTF-8 text".to_string(),
    })?;
    parse(&text)
}

fn line_of_offset_bytes(bytes: &[u8], offset: usize) -> u32 {
    1 + bytes[..offset.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u32
}

/// Parses URDF text.
///
/// # Errors
/// [`Error::FileTooLarge`] beyond [`MAX_FILE_BYTES`], [`Error::DtdRefused`] for any document
/// type or entity declaration, [`Error::Xml`] for malformed XML, [`Error::NoRobot`] without
/// a `<robot>` root, and the element errors ([`Error::MissingAttribute`],
/// [`Error::InvalidValue`], [`Error::NegativeMass`], [`Error::InertiaNotPositive`],
/// [`Error::ZeroAxis`], [`Error::UnsupportedJoint`], [`Error::MimicJoint`]), each with the
/// element's line.
pub fn parse(text: &str) -> Result<UrdfRobot, Error> {
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(Error::FileTooLarge {
            path: "<text>".to_string(),
            size: text.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    for marker in ["<!DOCTYPE", "<!ENTITY"] {
        if let Some(pos) = text.find(marker) {
            return Err(Error::DtdRefused {
                line: line_of_offset_bytes(text.as_bytes(), pos),
                declaration: marker[2..].to_string(),
            });
        }
    }
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_XML_NODES,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|e| match e {
        // roxmltree has no position for these: the end of the text is where it shows.
        roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => {
            Error::Xml {
                line: 1 + text.matches('\n').count() as u32,
                column: 0,
                message: "the text ends inside an element that is never closed".to_string(),
            }
        }
        _ => {
            let pos = e.pos();
            Error::Xml {
                line: pos.row,
                column: pos.col,
                message: e.to_string(),
            }
        }
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(Error::NoRobot {
            found: root.tag_name().name().to_string(),
            line: line(&doc, root),
        });
    }
    let mut robot = UrdfRobot {
        name: root.attribute("name").unwrap_or("").to_string(),
        line: line(&doc, root),
        links: Vec::new(),
        joints: Vec::new(),
        warnings: Vec::new(),
    };
    // Named colours: `<material name>` with a `<color>` at the top level or inside any
    // visual (urdfdom registers both for the whole file).
    let mut colors: Vec<(String, [f64; 4])> = Vec::new();
    for m in root
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "material")
    {
        if let (Some(name), Some(c)) = (m.attribute("name"), child(m, "color")) {
            colors.push((name.to_string(), rgba(&doc, c)?));
        }
    }
    for node in root.children().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "link" => {
                let link = parse_link(&doc, node, &colors, &mut robot.warnings)?;
                robot.links.push(link);
            }
            "joint" => robot.joints.push(parse_joint(&doc, node)?),
            _ => {}
        }
    }
    Ok(robot)
}

/// `<color rgba>`: four numbers in `[0, 1]`.
fn rgba(doc: &roxmltree::Document, c: roxmltree::Node) -> Result<[f64; 4], Error> {
    let text = required(doc, c, "rgba", "<material> ")?;
    let v = numbers::<4>(doc, c, "rgba", text, "<material> ")?;
    if v.iter().any(|x| !(0.0..=1.0).contains(x)) {
        return Err(Error::InvalidValue {
            element: "<material> <color>".into(),
            attribute: "rgba",
            line: line(doc, c),
            value: text.chars().take(80).collect(),
            expected: "four numbers in [0, 1]",
        });
    }
    Ok(v)
}

/// A length attribute: a finite number ≥ 0 `[m]`.
fn length(
    doc: &roxmltree::Document,
    node: roxmltree::Node,
    attr: &'static str,
    ctx: &str,
) -> Result<f64, Error> {
    let t = required(doc, node, attr, ctx)?;
    let v = numbers::<1>(doc, node, attr, t, ctx)?[0];
    if v < 0.0 {
        return Err(Error::InvalidValue {
            element: format!("{ctx}{}", describe(node)),
            attribute: attr,
            line: line(doc, node),
            value: t.chars().take(80).collect(),
            expected: "a length >= 0",
        });
    }
    Ok(v)
}

/// A `<visual>`; `None` (with a warning) for a geometry this reader does not know.
fn parse_visual(
    doc: &roxmltree::Document,
    node: roxmltree::Node,
    ctx: &str,
    colors: &[(String, [f64; 4])],
    warnings: &mut Vec<String>,
) -> Result<Option<Visual>, Error> {
    let visual_line = line(doc, node);
    let ctx = format!("{ctx}<visual> ");
    let g = child(node, "geometry").ok_or_else(|| Error::MissingElement {
        element: ctx.trim_end().to_string(),
        child: "geometry",
        line: visual_line,
    })?;
    let Some(shape) = g.children().find(|n| n.is_element()) else {
        return Err(Error::MissingElement {
            element: format!("{ctx}<geometry>"),
            child: "box, cylinder, sphere or mesh",
            line: line(doc, g),
        });
    };
    let geometry = match shape.tag_name().name() {
        "box" => {
            let t = required(doc, shape, "size", &ctx)?;
            let size = numbers::<3>(doc, shape, "size", t, &ctx)?;
            if size.iter().any(|&x| x < 0.0) {
                return Err(Error::InvalidValue {
                    element: format!("{ctx}<box>"),
                    attribute: "size",
                    line: line(doc, shape),
                    value: t.chars().take(80).collect(),
                    expected: "three lengths >= 0",
                });
            }
            Geometry::Box { size }
        }
        "cylinder" => Geometry::Cylinder {
            radius: length(doc, shape, "radius", &ctx)?,
            length: length(doc, shape, "length", &ctx)?,
        },
        "sphere" => Geometry::Sphere {
            radius: length(doc, shape, "radius", &ctx)?,
        },
        "mesh" => {
            let filename = required(doc, shape, "filename", &ctx)?.to_string();
            let scale = optional_numbers::<3>(doc, shape, "scale", [1.0; 3], &ctx)?;
            Geometry::Mesh { filename, scale }
        }
        other => {
            warnings.push(format!(
                "line {}: {ctx}<{other}>: not a URDF geometry (box, cylinder, sphere, mesh);                  this visual is not drawn",
                line(doc, shape)
            ));
            return Ok(None);
        }
    };
    let color = match child(node, "material") {
        None => None,
        Some(m) => match child(m, "color") {
            Some(c) => Some(rgba(doc, c)?),
            None => {
                let name = m.attribute("name").unwrap_or("");
                let found = colors.iter().find(|(n, _)| n == name).map(|(_, c)| *c);
                if found.is_none() && child(m, "texture").is_none() {
                    warnings.push(format!(
                        "line {}: {ctx}<material name=\"{name}\">: no colour of that name in \
                         the file; drawn in the default colour",
                        line(doc, m)
                    ));
                }
                found
            }
        },
    };
    Ok(Some(Visual {
        origin: origin(doc, node, &ctx)?,
        geometry,
        color,
        line: visual_line,
    }))
}

fn line(doc: &roxmltree::Document, node: roxmltree::Node) -> u32 {
    doc.text_pos_at(node.range().start).row
}

/// `<tag name="…">` as `link "name"` for messages.
fn describe(node: roxmltree::Node) -> String {
    match node.attribute("name") {
        Some(n) => format!("<{} name=\"{}\">", node.tag_name().name(), n),
        None => format!("<{}>", node.tag_name().name()),
    }
}

fn required<'a>(
    doc: &roxmltree::Document,
    node: roxmltree::Node<'a, 'a>,
    attr: &'static str,
    context: &str,
) -> Result<&'a str, Error> {
    node.attribute(attr).ok_or_else(|| Error::MissingAttribute {
        element: format!("{context}{}", describe(node)),
        attribute: attr,
        line: line(doc, node),
    })
}

fn numbers<const K: usize>(
    doc: &roxmltree::Document,
    node: roxmltree::Node,
    attr: &'static str,
    text: &str,
    context: &str,
) -> Result<[f64; K], Error> {
    let bad = || Error::InvalidValue {
        element: format!("{context}{}", describe(node)),
        attribute: attr,
        line: line(doc, node),
        value: text.chars().take(80).collect(),
        expected: match K {
            1 => "a finite number",
            4 => "four finite numbers separated by spaces",
            _ => "three finite numbers separated by spaces",
        },
    };
    let mut out = [0.0; K];
    let mut count = 0;
    for tok in text.split_whitespace() {
        if count == K {
            return Err(bad());
        }
        let v: f64 = tok.parse().map_err(|_| bad())?;
        if !v.is_finite() {
            return Err(bad());
        }
        out[count] = v;
        count += 1;
    }
    if count != K {
        return Err(bad());
    }
    Ok(out)
}

fn optional_numbers<const K: usize>(
    doc: &roxmltree::Document,
    node: roxmltree::Node,
    attr: &'static str,
    default: [f64; K],
    context: &str,
) -> Result<[f64; K], Error> {
    match node.attribute(attr) {
        Some(t) => numbers::<K>(doc, node, attr, t, context),
        None => Ok(default),
    }
}

fn child<'a>(node: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    node.children()
        .find(|n| n.is_element() && n.tag_name().name() == tag)
}

fn origin(
    doc: &roxmltree::Document,
    parent: roxmltree::Node,
    context: &str,
) -> Result<Placement, Error> {
    match child(parent, "origin") {
        None => Ok(Placement::IDENTITY),
        Some(o) => {
            let xyz = optional_numbers::<3>(doc, o, "xyz", [0.0; 3], context)?;
            let rpy = optional_numbers::<3>(doc, o, "rpy", [0.0; 3], context)?;
            Ok(Placement::from_xyz_rpy(xyz, rpy))
        }
    }
}

fn parse_link(
    doc: &roxmltree::Document,
    node: roxmltree::Node,
    colors: &[(String, [f64; 4])],
    warnings: &mut Vec<String>,
) -> Result<UrdfLink, Error> {
    let name = required(doc, node, "name", "")?.to_string();
    let link_line = line(doc, node);
    let ctx = format!("{} ", describe(node));
    let mut visuals = Vec::new();
    for v in node
        .children()
        .filter(|n| n.is_element() && n.tag_name().name() == "visual")
    {
        visuals.extend(parse_visual(doc, v, &ctx, colors, warnings)?);
    }
    let Some(inertial) = child(node, "inertial") else {
        return Ok(UrdfLink {
            name,
            line: link_line,
            inertia: Inertia::ZERO,
            inertial_line: link_line,
            visuals,
        });
    };
    let inertial_line = line(doc, inertial);
    let frame = origin(doc, inertial, &ctx)?;
    let mass = match child(inertial, "mass") {
        Some(m) => {
            let t = required(doc, m, "value", &ctx)?;
            numbers::<1>(doc, m, "value", t, &ctx)?[0]
        }
        None => 0.0,
    };
    if mass < 0.0 {
        return Err(Error::NegativeMass {
            link: name,
            line: inertial_line,
            value: mass,
        });
    }
    let (i, i_line) = match child(inertial, "inertia") {
        Some(n) => {
            let mut v = [0.0; 6];
            for (k, attr) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
                .into_iter()
                .enumerate()
            {
                let t = required(doc, n, attr, &ctx)?;
                v[k] = numbers::<1>(doc, n, attr, t, &ctx)?[0];
            }
            (v, line(doc, n))
        }
        None => ([0.0; 6], inertial_line),
    };
    let rot = Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5]);
    // Positive semi-definite, up to rounding of the printed digits.
    let eig = super::spatial::symmetric_eigenvalues3(&rot);
    let scale = eig.iter().fold(0.0f64, |a, &e| a.max(e.abs()));
    let min = eig[0];
    if !(min >= -1e-9 * scale) {
        return Err(Error::InertiaNotPositive {
            link: name,
            line: i_line,
            eigenvalue: min,
        });
    }
    // Principal moments must satisfy the triangle inequality for a real body; many
    // published URDFs break it slightly (Pinocchio loads them): a warning.
    let mut e = [eig[0].max(0.0), eig[1].max(0.0), eig[2].max(0.0)];
    e.sort_by(f64::total_cmp);
    if e[0] + e[1] < e[2] * (1.0 - 1e-9) {
        warnings.push(format!(
            "line {i_line}: link \"{name}\": the principal moments of inertia ({:.6e}, {:.6e}, \
             {:.6e}) kg·m² break the triangle inequality (no real body has them); loaded anyway",
            e[0], e[1], e[2]
        ));
    }
    let body = Inertia {
        mass,
        com: Vec3::zeros(),
        rotational: rot,
    };
    Ok(UrdfLink {
        name,
        line: link_line,
        inertia: body.transformed(&frame),
        inertial_line,
        visuals,
    })
}

fn parse_joint(doc: &roxmltree::Document, node: roxmltree::Node) -> Result<UrdfJoint, Error> {
    let name = required(doc, node, "name", "")?.to_string();
    let joint_line = line(doc, node);
    let ctx = format!("{} ", describe(node));
    let type_name = required(doc, node, "type", "")?;
    let kind = match type_name {
        "revolute" => UrdfJointType::Revolute,
        "continuous" => UrdfJointType::Continuous,
        "prismatic" => UrdfJointType::Prismatic,
        "fixed" => UrdfJointType::Fixed,
        "floating" | "planar" => {
            return Err(Error::UnsupportedJoint {
                joint: name,
                line: joint_line,
                kind: type_name.to_string(),
            });
        }
        other => {
            return Err(Error::InvalidValue {
                element: describe(node),
                attribute: "type",
                line: joint_line,
                value: other.chars().take(80).collect(),
                expected: "revolute, continuous, prismatic or fixed",
            });
        }
    };
    if let Some(m) = child(node, "mimic") {
        return Err(Error::MimicJoint {
            joint: name,
            line: line(doc, m),
            leader: m.attribute("joint").unwrap_or("").to_string(),
        });
    }
    let link_of = |tag: &'static str| -> Result<String, Error> {
        let n = child(node, tag).ok_or_else(|| Error::MissingElement {
            element: describe(node),
            child: tag,
            line: joint_line,
        })?;
        Ok(required(doc, n, "link", &ctx)?.to_string())
    };
    let parent = link_of("parent")?;
    let child_link = link_of("child")?;
    let origin = origin(doc, node, &ctx)?;
    let mut axis = Vec3::x();
    if let Some(a) = child(node, "axis") {
        let v = optional_numbers::<3>(doc, a, "xyz", [1.0, 0.0, 0.0], &ctx)?;
        axis = Vec3::new(v[0], v[1], v[2]);
        let n = axis.norm();
        if kind != UrdfJointType::Fixed {
            if !(n > 1e-12) {
                return Err(Error::ZeroAxis {
                    joint: name,
                    line: line(doc, a),
                });
            }
            axis /= n;
        }
    }
    let mut limits = Limits::UNBOUNDED;
    if let Some(l) = child(node, "limit") {
        let get = |attr: &'static str, default: f64| -> Result<f64, Error> {
            Ok(optional_numbers::<1>(doc, l, attr, [default], &ctx)?[0])
        };
        if matches!(kind, UrdfJointType::Revolute | UrdfJointType::Prismatic) {
            limits.lower = get("lower", 0.0)?;
            limits.upper = get("upper", 0.0)?;
            if limits.lower > limits.upper {
                return Err(Error::InvalidValue {
                    element: format!("{ctx}<limit>"),
                    attribute: "upper",
                    line: line(doc, l),
                    value: format!("{} (lower {})", limits.upper, limits.lower),
                    expected: "upper >= lower",
                });
            }
        }
        if kind != UrdfJointType::Fixed {
            limits.effort = get("effort", f64::INFINITY)?;
            limits.velocity = get("velocity", f64::INFINITY)?;
        }
    }
    Ok(UrdfJoint {
        name,
        line: joint_line,
        kind,
        parent,
        child: child_link,
        origin,
        axis,
        limits,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Refusals found before the XML parser name the line they are on.
    #[test]
    fn refusals_before_parsing_name_their_line() {
        let text =
            "<?xml version=\"1.0\"?>\n<!-- a robot -->\n<!DOCTYPE robot>\n<robot name=\"r\"/>";
        match parse(text) {
            Err(Error::DtdRefused { line, declaration }) => {
                assert_eq!((line, declaration.as_str()), (3, "DOCTYPE"));
            }
            other => panic!("{other:?}"),
        }
        // A negative mass, at its `<inertial>`'s line; zero is a massless link.
        let link = |mass: &str| {
            format!(
                "<robot name=\"r\">\n  <link name=\"a\">\n    <inertial>\n      <mass value=\"{mass}\"/>\n      <inertia ixx=\"1\" iyy=\"1\" izz=\"1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/>\n    </inertial>\n  </link>\n</robot>\n"
            )
        };
        match parse(&link("-0.5")) {
            Err(Error::NegativeMass { link, line, value }) => {
                assert_eq!((link.as_str(), line, value), ("a", 3, -0.5));
            }
            other => panic!("{other:?}"),
        }
        assert!(parse(&link("0")).is_ok());
        // More XML nodes than `MAX_XML_NODES` (in 4 MB, under the size limit) are refused
        // by the parser, before any is read as URDF.
        let mut big = String::from("<robot name=\"r\">\n  <link name=\"a\"/>\n");
        big.push_str(&"<x/>".repeat(MAX_XML_NODES as usize));
        big.push_str("\n</robot>\n");
        assert!((big.len() as u64) < MAX_FILE_BYTES);
        match parse(&big) {
            Err(Error::Xml { message, .. }) => assert!(message.contains("nodes"), "{message}"),
            other => panic!("{other:?}"),
        }
        // A byte that is not UTF-8 on the fourth line of a file.
        let path =
            std::env::temp_dir().join(format!("spacemanip-urdf-{}.urdf", std::process::id()));
        std::fs::write(
            &path,
            b"<robot name=\"r\">\n  <link name=\"a\"/>\n\n  <link name=\"\xff\"/>\n</robot>\n",
        )
        .unwrap();
        let result = read(&path);
        std::fs::remove_file(&path).unwrap();
        match result {
            Err(Error::Xml { line, .. }) => assert_eq!(line, 4),
            other => panic!("{other:?}"),
        }
    }

    /// Each `<visual>` shape with its origin and colour; named materials resolved; an
    /// unknown shape a warning; bad values refused at their line.
    #[test]
    fn visuals_are_read_with_their_origins_and_colours() {
        let text = r#"<robot name="r">
  <material name="blue"><color rgba="0 0 0.8 1"/></material>
  <link name="a">
    <visual><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>
      <geometry><box size="0.2 0.3 0.4"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="red"><color rgba="1 0 0 0.5"/></material></visual>
    <visual><geometry><sphere radius="0.07"/></geometry></visual>
    <visual><geometry><mesh filename="package://p/m.stl" scale="0.001 0.001 0.001"/></geometry></visual>
    <visual><geometry><capsule radius="1" length="2"/></geometry></visual>
  </link>
</robot>"#;
        let r = parse(text).unwrap();
        let v = &r.links[0].visuals;
        assert_eq!(v.len(), 4);
        assert_eq!(
            v[0].geometry,
            Geometry::Box {
                size: [0.2, 0.3, 0.4]
            }
        );
        assert_eq!(v[0].color, Some([0.0, 0.0, 0.8, 1.0]));
        assert_eq!(v[0].line, 4);
        assert_eq!(v[0].origin.translation, Vec3::new(0.1, 0.0, 0.0));
        // A quarter turn about z: the visual's x axis is the link's y.
        assert!((v[0].origin.rotation * Vec3::x() - Vec3::y()).norm() < 1e-15);
        assert_eq!(
            v[1].geometry,
            Geometry::Cylinder {
                radius: 0.05,
                length: 0.5
            }
        );
        assert_eq!(v[1].color, Some([1.0, 0.0, 0.0, 0.5]));
        assert_eq!(v[2].geometry, Geometry::Sphere { radius: 0.07 });
        assert_eq!(v[2].color, None);
        assert_eq!(
            v[3].geometry,
            Geometry::Mesh {
                filename: "package://p/m.stl".into(),
                scale: [0.001; 3]
            }
        );
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains("line 10") && w.contains("capsule")),
            "{:?}",
            r.warnings
        );
        // Refused, at their line.
        let bad = |visual: &str| {
            parse(&format!(
                "<robot name=\"r\">\n<link name=\"a\">\n{visual}\n</link>\n</robot>"
            ))
        };
        match bad("<visual><geometry><sphere radius=\"-1\"/></geometry></visual>") {
            Err(Error::InvalidValue {
                attribute, line, ..
            }) => {
                assert_eq!((attribute, line), ("radius", 3));
            }
            other => panic!("{other:?}"),
        }
        match bad("<visual><geometry><box size=\"1 1\"/></geometry></visual>") {
            Err(Error::InvalidValue { attribute, .. }) => assert_eq!(attribute, "size"),
            other => panic!("{other:?}"),
        }
        match bad("<visual><geometry><mesh/></geometry></visual>") {
            Err(Error::MissingAttribute { attribute, .. }) => assert_eq!(attribute, "filename"),
            other => panic!("{other:?}"),
        }
        match bad("<visual><origin xyz=\"0 0 0\"/></visual>") {
            Err(Error::MissingElement { child, line, .. }) => {
                assert_eq!((child, line), ("geometry", 3));
            }
            other => panic!("{other:?}"),
        }
        match bad(
            "<visual><geometry><sphere radius=\"1\"/></geometry>\n<material name=\"m\"><color rgba=\"2 0 0 1\"/></material></visual>",
        ) {
            Err(Error::InvalidValue {
                attribute, line, ..
            }) => {
                assert_eq!((attribute, line), ("rgba", 4));
            }
            other => panic!("{other:?}"),
        }
    }
}

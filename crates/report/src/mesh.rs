//! A URDF's visual meshes for the report: where their files are, reading them within bounds,
//! and decimating them to the page's size budget.
//!
//! **What may be read.** A mesh is read only where a `<visual>`'s `<mesh filename>` points,
//! and only if the name ends in `.stl`, `.obj` or `.dae` (any case), the file is a regular
//! file of at most [`MAX_FILE_BYTES`], and it is one of at most [`MAX_FILES`] per robot.
//! `package://PKG/PATH` is looked for as `ROOT/PKG/PATH` (or `ROOT/PATH` when `ROOT` is
//! itself named `PKG`) under each root, in this order: the `--package-path` directories, the
//! `ROS_PACKAGE_PATH` entries, then the URDF's folder and each folder above it; `PATH` may
//! not contain `..`. `file:///ABS` is the absolute path `ABS`; any other name is relative to
//! the URDF's folder. Nothing a mesh refers to is followed: an OBJ's `mtllib` is not read,
//! a COLLADA file with a document type declaration or a reference outside itself (a `url`,
//! `source` or `target` not starting with `#`) is refused, and textures are never read.
//!
//! **Formats.** STL (binary and ASCII), Wavefront OBJ and COLLADA are parsed by
//! [`mesh_loader`] (the parser of urdf-viz and openrr), after checks of our own that name
//! what is wrong: a binary STL whose size is not `84 + 50 n` bytes is truncated, one whose
//! header counts more triangles than the file holds is refused; an OBJ must be UTF-8; a
//! COLLADA document is parsed by [`roxmltree`] first with a node limit. A file of more
//! than [`MAX_SOURCE_TRIANGLES`] triangles is refused before decimation.
//!
//! **Budget.** [`fit_budget`] decimates every mesh of the robot by vertex clustering (Rossignac
//! and Borrel, 1993: vertices snapped to a cubic grid and merged per cell, triangles that
//! collapse dropped) until the encoded meshes take at most [`BUDGET_BYTES`] of the page.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

/// The largest mesh file read `[bytes]` (32 MiB).
pub const MAX_FILE_BYTES: u64 = 32 * 1024 * 1024;
/// The most mesh files read for one robot.
pub const MAX_FILES: usize = 256;
/// The most triangles in one mesh file, before decimation.
pub const MAX_SOURCE_TRIANGLES: usize = 2_000_000;
/// The most XML nodes in a COLLADA file.
pub const MAX_XML_NODES: u32 = 4_000_000;
/// The most bytes the encoded meshes take in a page (base64 text, 2 MB).
pub const BUDGET_BYTES: usize = 2_000_000;
/// The most triangles a page starts decimating to, before the byte budget is applied.
pub const BUDGET_TRIANGLES: usize = 100_000;

/// Why a mesh is not drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The file name's extension is none of `.stl`, `.obj`, `.dae`.
    #[error("`{filename}`: not a mesh file this reader reads (.stl, .obj, .dae)")]
    Extension {
        /// The file name as in the URDF.
        filename: String,
    },
    /// A `package://` path with `..`, or a URL scheme other than `package://` and `file://`.
    #[error("`{filename}`: {reason}")]
    BadName {
        /// The file name as in the URDF.
        filename: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// No file at any of the places looked in.
    #[error("`{filename}`: not found (looked for {})", tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NotFound {
        /// The file name as in the URDF.
        filename: String,
        /// The paths looked at.
        tried: Vec<PathBuf>,
    },
    /// More mesh files than [`MAX_FILES`].
    #[error("`{filename}`: more than {limit} mesh files; the rest are not read")]
    TooManyFiles {
        /// The file name as in the URDF.
        filename: String,
        /// [`MAX_FILES`].
        limit: usize,
    },
    /// Cannot be read, or is not a regular file.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// Larger than [`MAX_FILE_BYTES`].
    #[error("{}: {size} bytes, more than the {limit} bytes a mesh may have", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size `[bytes]`.
        size: u64,
        /// [`MAX_FILE_BYTES`].
        limit: u64,
    },
    /// A binary STL whose size is not `84 + 50 n` bytes.
    #[error("{}: truncated binary STL: {size} bytes is not 84 + 50 n (a triangle is cut off)", path.display())]
    StlTruncated {
        /// The file.
        path: PathBuf,
        /// Its size `[bytes]`.
        size: u64,
    },
    /// A binary STL whose header counts other than the triangles it holds.
    #[error("{}: binary STL header counts {count} triangles, the file holds {held}", path.display())]
    StlCount {
        /// The file.
        path: PathBuf,
        /// The header's count.
        count: u64,
        /// The triangles in the file.
        held: u64,
    },
    /// Text that is not UTF-8 (OBJ, COLLADA, ASCII STL).
    #[error("{}: line {line}: not UTF-8 text", path.display())]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// 1-based line of the first bad byte.
        line: usize,
    },
    /// A document type or entity declaration in a COLLADA file.
    #[error("{}: line {line}: document type and entity declarations are refused", path.display())]
    DtdRefused {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
    },
    /// A COLLADA reference outside the file.
    #[error("{}: line {line}: `{reference}` refers outside the file; external references are not followed", path.display())]
    ExternalReference {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The reference.
        reference: String,
    },
    /// More triangles than [`MAX_SOURCE_TRIANGLES`].
    #[error("{}: {count} triangles, more than the {limit} a mesh may have", path.display())]
    TooManyTriangles {
        /// The file.
        path: PathBuf,
        /// Its triangles.
        count: usize,
        /// [`MAX_SOURCE_TRIANGLES`].
        limit: usize,
    },
    /// The format parser refused it, or it holds no triangle, or a coordinate is not finite.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
}

/// Where `package://` names are looked for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackagePaths {
    /// Roots, in the order they are searched (before the URDF's folder and its parents).
    pub roots: Vec<PathBuf>,
}

impl PackagePaths {
    /// `dirs` (`--package-path`), then the entries of `ROS_PACKAGE_PATH`.
    pub fn with_environment(dirs: &[PathBuf]) -> Self {
        let mut roots = dirs.to_vec();
        if let Some(v) = std::env::var_os("ROS_PACKAGE_PATH") {
            roots.extend(std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()));
        }
        PackagePaths { roots }
    }
}

/// The path of mesh `filename` of the URDF in folder `urdf_dir`.
///
/// # Errors
/// [`MeshError::Extension`], [`MeshError::BadName`], [`MeshError::NotFound`].
pub fn resolve(
    filename: &str,
    urdf_dir: &Path,
    packages: &PackagePaths,
) -> Result<PathBuf, MeshError> {
    let ext = Path::new(filename)
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("stl" | "obj" | "dae")) {
        return Err(MeshError::Extension {
            filename: filename.into(),
        });
    }
    let bad = |reason| MeshError::BadName {
        filename: filename.into(),
        reason,
    };
    let mut tried = Vec::new();
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, path) = rest
            .split_once('/')
            .ok_or_else(|| bad("no path after the package name"))?;
        let path = Path::new(path);
        if pkg.is_empty()
            || path
                .components()
                .any(|c| !matches!(c, Component::Normal(_)))
        {
            return Err(bad(
                "a package:// path must be PACKAGE/PATH with neither `..` nor a root in PATH",
            ));
        }
        let mut roots: Vec<PathBuf> = packages.roots.clone();
        roots.extend(urdf_dir.ancestors().map(Path::to_path_buf));
        for root in roots {
            let mut candidates = vec![root.join(pkg).join(path)];
            if root.file_name().is_some_and(|n| n == pkg) {
                candidates.push(root.join(path));
            }
            for c in candidates {
                if c.is_file() {
                    return Ok(c);
                }
                tried.push(c);
            }
        }
    } else {
        let path = match filename.strip_prefix("file://") {
            Some(abs) => PathBuf::from(abs),
            None if filename.contains("://") => {
                return Err(bad("only package:// and file:// names are read"));
            }
            None => urdf_dir.join(filename),
        };
        if path.is_file() {
            return Ok(path);
        }
        tried.push(path);
    }
    Err(MeshError::NotFound {
        filename: filename.into(),
        tried,
    })
}

/// A triangle mesh: one colour, vertices in the mesh file's frame `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles, indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Its material's diffuse colour (red, green, blue, alpha in `[0, 1]`), if the file has one.
    pub color: Option<[f32; 4]>,
}

impl Part {
    /// The corners `(min, max)` of its bounding box.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    }
}

fn line_at(bytes: &[u8], offset: usize) -> usize {
    1 + bytes[..offset.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

fn utf8<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a str, MeshError> {
    std::str::from_utf8(bytes).map_err(|e| MeshError::NotUtf8 {
        path: path.into(),
        line: line_at(bytes, e.valid_up_to()),
    })
}

/// Reads at most [`MAX_FILE_BYTES`] of a regular file.
fn read_bounded(path: &Path) -> Result<Vec<u8>, MeshError> {
    use spacemanip_model::files::BoundedReadError;
    spacemanip_model::files::read_bounded(path, MAX_FILE_BYTES).map_err(|e| match e {
        BoundedReadError::Io(e) => MeshError::Io {
            path: path.into(),
            message: e.to_string(),
        },
        BoundedReadError::NotAFile => MeshError::Io {
            path: path.into(),
            message: "not a regular file".into(),
        },
        BoundedReadError::TooLarge(size) => MeshError::TooLarge {
            path: path.into(),
            size,
            limit: MAX_FILE_BYTES,
        },
    })
}

/// Reads and parses the mesh file at `path` (its format from its extension).
///
/// # Errors
/// Every [`MeshError`] about a file.
pub fn load(path: &Path) -> Result<Vec<Part>, MeshError> {
    let bytes = read_bounded(path)?;
    parse(path, &bytes)
}

/// Parses mesh file `bytes`, named `path` (its format from its extension).
///
/// # Errors
/// Every [`MeshError`] about a file's content.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Vec<Part>, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let failed = |e: std::io::Error| MeshError::Parse {
        path: path.into(),
        message: e.to_string(),
    };
    let scene = match ext.as_deref() {
        Some("stl") => {
            check_stl(path, bytes)?;
            mesh_loader::stl::from_slice(bytes).map_err(failed)?
        }
        Some("obj") => {
            let text = utf8(path, bytes)?;
            // The reader refuses every file: `mtllib` is an external reference.
            mesh_loader::obj::from_slice(
                text.as_bytes(),
                Some(path),
                |_: &Path| -> std::io::Result<Vec<u8>> {
                    Err(std::io::Error::other("not followed"))
                },
            )
            .map_err(failed)?
        }
        Some("dae") => {
            let text = utf8(path, bytes)?;
            // `mesh_loader` scales the vertices by `<unit meter>` but not the nodes'
            // translations; the document is parsed in its own units (`meter="1"`) and
            // everything scaled to metres here.
            let (unit, up) = check_collada(path, text)?;
            let mut scene = match unit {
                Some((range, meter)) => {
                    let mut own = String::with_capacity(text.len());
                    own += &text[..range.start];
                    own.push('1');
                    own += &text[range.end..];
                    let mut scene = mesh_loader::collada::from_str(&own).map_err(failed)?;
                    for m in &mut scene.meshes {
                        for v in &mut m.vertices {
                            *v = v.map(|x| x * meter);
                        }
                    }
                    scene
                }
                None => mesh_loader::collada::from_str(text).map_err(failed)?,
            };
            // `<up_axis>`: the document's up turned to the URDF's z (rviz's reading).
            for m in &mut scene.meshes {
                for v in &mut m.vertices {
                    *v = up.to_z_up(*v);
                }
            }
            scene
        }
        _ => {
            return Err(MeshError::Extension {
                filename: path.display().to_string(),
            });
        }
    };
    let mut parts = Vec::new();
    let mut count = 0;
    for (k, m) in scene.meshes.into_iter().enumerate() {
        count += m.faces.len();
        if count > MAX_SOURCE_TRIANGLES {
            return Err(MeshError::TooManyTriangles {
                path: path.into(),
                count,
                limit: MAX_SOURCE_TRIANGLES,
            });
        }
        let n = m.vertices.len() as u32;
        if m.vertices.iter().flatten().any(|x| !x.is_finite()) {
            return Err(MeshError::Parse {
                path: path.into(),
                message: "a vertex coordinate is not finite".into(),
            });
        }
        if m.faces.iter().flatten().any(|&i| i >= n) {
            return Err(MeshError::Parse {
                path: path.into(),
                message: "a face refers to a vertex that does not exist".into(),
            });
        }
        if m.faces.is_empty() {
            continue;
        }
        let color = scene
            .materials
            .get(k)
            .and_then(|mat| mat.color.diffuse)
            .filter(|c| c.iter().all(|x| x.is_finite()));
        parts.push(weld(Part {
            positions: m.vertices,
            triangles: m.faces,
            color,
        }));
    }
    if parts.is_empty() {
        return Err(MeshError::Parse {
            path: path.into(),
            message: "no triangle".into(),
        });
    }
    Ok(parts)
}

/// A binary STL (one not starting with `solid`, or whose count matches its size) must be
/// `84 + 50 n` bytes with `n` in its header.
fn check_stl(path: &Path, bytes: &[u8]) -> Result<(), MeshError> {
    let size = bytes.len() as u64;
    let count = bytes
        .get(80..84)
        .map(|c| u64::from(u32::from_le_bytes(c.try_into().expect("4 bytes"))));
    let ascii = bytes.trim_ascii_start().starts_with(b"solid");
    if let Some(n) = count
        && 84 + 50 * n == size
    {
        return Ok(());
    }
    if ascii {
        // ASCII STL: text, parsed as such.
        utf8(path, bytes)?;
        return Ok(());
    }
    let Some(count) = count else {
        return Err(MeshError::StlTruncated {
            path: path.into(),
            size,
        });
    };
    if !(size - 84).is_multiple_of(50) {
        return Err(MeshError::StlTruncated {
            path: path.into(),
            size,
        });
    }
    Err(MeshError::StlCount {
        path: path.into(),
        count,
        held: (size - 84) / 50,
    })
}

/// A COLLADA document's `<asset><up_axis>`: which of its axes points up (`Y_UP` by the
/// specification's default, `Z_UP` in every URDF package we have seen).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum UpAxis {
    X,
    Y,
    Z,
}

impl UpAxis {
    /// A point of the document in the URDF's frame, whose up is `z`: a quarter turn about
    /// `y` for `X_UP` (`x → z`), about `x` for `Y_UP` (`y → z`).
    fn to_z_up(self, [x, y, z]: [f32; 3]) -> [f32; 3] {
        match self {
            Self::X => [-z, y, x],
            Self::Y => [x, -z, y],
            Self::Z => [x, y, z],
        }
    }
}

/// The `<asset>` of a COLLADA document: where the value of its `<unit meter>` is and the
/// value, if it has one, and its up axis.
type ColladaAsset = (Option<(std::ops::Range<usize>, f32)>, UpAxis);

/// A COLLADA document: no DTD, within the node limit, no reference outside the file.
/// Returns its [`ColladaAsset`].
fn check_collada(path: &Path, text: &str) -> Result<ColladaAsset, MeshError> {
    for marker in ["<!DOCTYPE", "<!ENTITY"] {
        if let Some(pos) = text.find(marker) {
            return Err(MeshError::DtdRefused {
                path: path.into(),
                line: line_at(text.as_bytes(), pos),
            });
        }
    }
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_XML_NODES,
        ..roxmltree::ParsingOptions::default()
    };
    let doc =
        roxmltree::Document::parse_with_options(text, options).map_err(|e| MeshError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
    for n in doc.descendants().filter(|n| n.is_element()) {
        for a in n.attributes() {
            if matches!(a.name(), "url" | "source" | "target") && !a.value().starts_with('#') {
                return Err(MeshError::ExternalReference {
                    path: path.into(),
                    line: doc.text_pos_at(n.range().start).row as usize,
                    reference: a.value().chars().take(120).collect(),
                });
            }
        }
    }
    let asset = doc
        .root_element()
        .children()
        .find(|n| n.has_tag_name("asset"));
    let up = match asset
        .and_then(|a| a.children().find(|n| n.has_tag_name("up_axis")))
        .map(|u| u.text().unwrap_or("").trim())
    {
        None | Some("Y_UP") => UpAxis::Y,
        Some("Z_UP") => UpAxis::Z,
        Some("X_UP") => UpAxis::X,
        Some(other) => {
            return Err(MeshError::Parse {
                path: path.into(),
                message: format!(
                    "<up_axis>{}</up_axis>: expected X_UP, Y_UP or Z_UP",
                    other.chars().take(40).collect::<String>()
                ),
            });
        }
    };
    let unit = asset
        .and_then(|a| a.children().find(|n| n.has_tag_name("unit")))
        .and_then(|u| u.attribute_node("meter"));
    let unit = match unit {
        None => None,
        Some(a) => match a.value().trim().parse::<f32>() {
            Ok(m) if m.is_finite() && m > 0.0 => Some((a.range_value(), m)),
            _ => {
                return Err(MeshError::Parse {
                    path: path.into(),
                    message: format!("<unit meter=\"{}\">: not a length > 0", a.value()),
                });
            }
        },
    };
    Ok((unit, up))
}

/// `part` with its vertices snapped to a grid of `cell` `[m]` and merged per cell (at their
/// mean), triangles that collapse to a line or a point dropped, duplicates dropped.
pub fn cluster(part: &Part, cell: f32) -> Part {
    let (lo, _) = part.bounds();
    let mut cells: HashMap<[i32; 3], u32> = HashMap::new();
    let mut sums: Vec<([f64; 3], u32)> = Vec::new();
    let map: Vec<u32> = part
        .positions
        .iter()
        .map(|p| {
            let key = std::array::from_fn(|k| ((p[k] - lo[k]) / cell).floor() as i32);
            let id = *cells.entry(key).or_insert_with(|| {
                sums.push(([0.0; 3], 0));
                sums.len() as u32 - 1
            });
            let s = &mut sums[id as usize];
            for k in 0..3 {
                s.0[k] += f64::from(p[k]);
            }
            s.1 += 1;
            id
        })
        .collect();
    let positions: Vec<[f32; 3]> = sums
        .iter()
        .map(|(s, n)| std::array::from_fn(|k| (s[k] / f64::from(*n)) as f32))
        .collect();
    let mut seen = std::collections::HashSet::new();
    let triangles = part
        .triangles
        .iter()
        .map(|t| t.map(|i| map[i as usize]))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .filter(|t| {
            // One orientation-preserving rotation of the indices as the key.
            let r = (0..3).min_by_key(|&k| t[k]).expect("3");
            seen.insert([t[r], t[(r + 1) % 3], t[(r + 2) % 3]])
        })
        .collect();
    compact(Part {
        positions,
        triangles,
        color: part.color,
    })
}

/// Merges vertices at exactly the same position (STL and COLLADA repeat a vertex per
/// triangle corner); nothing moves, so nothing drawn changes under flat shading.
pub fn weld(part: Part) -> Part {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let map: Vec<u32> = part
        .positions
        .iter()
        .map(|p| {
            *ids.entry(p.map(f32::to_bits)).or_insert_with(|| {
                positions.push(*p);
                positions.len() as u32 - 1
            })
        })
        .collect();
    Part {
        positions,
        triangles: part
            .triangles
            .iter()
            .map(|t| t.map(|i| map[i as usize]))
            .collect(),
        color: part.color,
    }
}

/// Drops the vertices no triangle uses.
fn compact(part: Part) -> Part {
    let mut new = vec![u32::MAX; part.positions.len()];
    let mut positions = Vec::new();
    let triangles = part
        .triangles
        .iter()
        .map(|t| {
            t.map(|i| {
                let n = &mut new[i as usize];
                if *n == u32::MAX {
                    *n = positions.len() as u32;
                    positions.push(part.positions[i as usize]);
                }
                *n
            })
        })
        .collect();
    Part {
        positions,
        triangles,
        color: part.color,
    }
}

/// The largest grid cell at which `part` keeps at most `target` triangles, by bisection
/// over the cell size (as a fraction of the bounding box's diagonal), and the result.
pub fn decimate(part: &Part, target: usize) -> Part {
    if part.triangles.len() <= target {
        return part.clone();
    }
    let (lo, hi) = part.bounds();
    let diag = (0..3)
        .map(|k| (hi[k] - lo[k]).powi(2))
        .sum::<f32>()
        .sqrt()
        .max(1e-9);
    // Triangles fall as the cell grows; bisect the exponent of the cell between diag/2^16
    // (finer than any visual detail) and diag (a point).
    let (mut fine, mut coarse) = (-16.0f32, 0.0f32);
    let mut best = cluster(part, diag);
    for _ in 0..14 {
        let mid = 0.5 * (fine + coarse);
        let c = cluster(part, diag * mid.exp2());
        if c.triangles.len() <= target {
            coarse = mid;
            best = c;
        } else {
            fine = mid;
        }
    }
    best
}

/// The size of `part` in the page (base64 of f32 positions and u16/u32 indices) `[bytes]`.
pub fn encoded_bytes(part: &Part) -> usize {
    let index = if part.positions.len() <= 1 << 16 {
        2
    } else {
        4
    };
    let raw = |n: usize| n.div_ceil(3) * 4;
    raw(12 * part.positions.len()) + raw(3 * index * part.triangles.len())
}

/// Decimates `parts` (all meshes of a robot) so that they take at most `budget` bytes in
/// the page: each is given a share of a triangle target in proportion to its triangles,
/// starting at [`BUDGET_TRIANGLES`] and shrinking by 30 % until the encoding fits. Returns
/// the triangles kept over those read.
pub fn fit_budget(parts: &mut [Part], budget: usize) -> (usize, usize) {
    let total: usize = parts.iter().map(|p| p.triangles.len()).sum();
    let original: Vec<Part> = parts.to_vec();
    let mut target = BUDGET_TRIANGLES.min(total).max(1);
    loop {
        for (p, o) in parts.iter_mut().zip(&original) {
            // Integer arithmetic: a mesh keeps all of its triangles when they all fit.
            let share =
                (o.triangles.len() as u128 * target as u128 / total.max(1) as u128) as usize;
            *p = decimate(o, share.max(4));
        }
        let bytes: usize = parts.iter().map(encoded_bytes).sum();
        if bytes <= budget || target <= 4 * parts.len() {
            break;
        }
        target = target * 7 / 10;
    }
    if parts.iter().map(encoded_bytes).sum::<usize>() > budget {
        // Even four triangles each do not fit (thousands of parts): none is drawn.
        for p in parts.iter_mut() {
            p.positions.clear();
            p.triangles.clear();
        }
    }
    (parts.iter().map(|p| p.triangles.len()).sum(), total)
}

/// Base64 (RFC 4648, with padding) of `bytes`.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A link's drawn shape in its visual's frame `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Edge lengths, centred.
    Box([f64; 3]),
    /// Radius and length, the axis along z, centred.
    Cylinder(f64, f64),
    /// Radius, centred.
    Sphere(f64),
    /// Triangles, the URDF's `scale` applied.
    Mesh(Part),
}

/// One drawn shape of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Index into [`RobotVisuals::links`].
    pub link: usize,
    /// The visual's frame in the link frame: rotation rows, then translation `[m]`.
    pub origin: ([[f64; 3]; 3], [f64; 3]),
    /// The shape.
    pub shape: Shape,
    /// Red, green, blue, alpha in `[0, 1]`.
    pub color: [f32; 4],
}

/// What a report draws of a robot's `<visual>` elements.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotVisuals {
    /// The links that carry a drawn shape, by URDF name.
    pub links: Vec<String>,
    /// The shapes.
    pub items: Vec<Item>,
    /// A line per mesh not drawn, naming it and why.
    pub warnings: Vec<String>,
    /// Mesh triangles drawn and read (after and before decimation).
    pub triangles: (usize, usize),
}

/// The colour of a visual without one: light grey.
pub const DEFAULT_COLOR: [f32; 4] = [0.72, 0.74, 0.78, 1.0];

/// Reads the meshes of `visuals` (each link's, by name) for the URDF in `urdf_dir`, fitted
/// to [`BUDGET_BYTES`]. A mesh that cannot be drawn is left out with a warning (the link
/// is still drawn as the stick figure).
pub fn robot_visuals(
    visuals: &[(String, Vec<spacemanip_model::multibody::urdf::Visual>)],
    urdf_dir: &Path,
    packages: &PackagePaths,
) -> RobotVisuals {
    use spacemanip_model::multibody::urdf::Geometry;
    let mut out = RobotVisuals::default();
    let mut files: HashMap<PathBuf, Result<Vec<Part>, MeshError>> = HashMap::new();
    let mut mesh_items = Vec::new();
    for (name, list) in visuals {
        for v in list {
            let color = v.color.map(|c| c.map(|x| x as f32));
            let shape = match &v.geometry {
                Geometry::Box { size } => Some(Shape::Box(*size)),
                Geometry::Cylinder { radius, length } => Some(Shape::Cylinder(*radius, *length)),
                Geometry::Sphere { radius } => Some(Shape::Sphere(*radius)),
                Geometry::Mesh { filename, scale } => {
                    let loaded = resolve(filename, urdf_dir, packages).and_then(|path| {
                        if !files.contains_key(&path) && files.len() >= MAX_FILES {
                            return Err(MeshError::TooManyFiles {
                                filename: filename.clone(),
                                limit: MAX_FILES,
                            });
                        }
                        files
                            .entry(path.clone())
                            .or_insert_with(|| load(&path))
                            .clone()
                    });
                    match loaded {
                        Ok(parts) => {
                            for p in parts {
                                let s = scale.map(|x| x as f32);
                                let part = Part {
                                    positions: p
                                        .positions
                                        .iter()
                                        .map(|q| std::array::from_fn(|k| q[k] * s[k]))
                                        .collect(),
                                    triangles: p.triangles,
                                    color: p.color,
                                };
                                let c = part.color.or(color).unwrap_or(DEFAULT_COLOR);
                                mesh_items.push((name.clone(), v.origin, part, c));
                            }
                        }
                        Err(e) => out.warnings.push(format!(
                            "link `{name}`, <visual> at line {}: mesh not drawn: {e}",
                            v.line
                        )),
                    }
                    None
                }
            };
            if let Some(shape) = shape {
                push_item(
                    &mut out,
                    name,
                    &v.origin,
                    shape,
                    color.unwrap_or(DEFAULT_COLOR),
                );
            }
        }
    }
    let mut parts: Vec<Part> = mesh_items.iter().map(|m| m.2.clone()).collect();
    out.triangles = fit_budget(&mut parts, BUDGET_BYTES);
    for ((name, origin, _, color), part) in mesh_items.into_iter().zip(parts) {
        if !part.triangles.is_empty() {
            push_item(&mut out, &name, &origin, Shape::Mesh(part), color);
        }
    }
    out
}

fn push_item(
    out: &mut RobotVisuals,
    link: &str,
    origin: &spacemanip_model::multibody::spatial::Placement,
    shape: Shape,
    color: [f32; 4],
) {
    let index = match out.links.iter().position(|l| l == link) {
        Some(i) => i,
        None => {
            out.links.push(link.to_string());
            out.links.len() - 1
        }
    };
    let r = origin.rotation;
    let t = origin.translation;
    out.items.push(Item {
        link: index,
        origin: (
            std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
            [t.x, t.y, t.z],
        ),
        shape,
        color,
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Part {
        // A unit cube: 8 vertices, 12 triangles.
        let positions = (0..8)
            .map(|k| [(k & 1) as f32, (k >> 1 & 1) as f32, (k >> 2 & 1) as f32])
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Part {
            positions,
            triangles,
            color: None,
        }
    }

    /// The unit square in the plane z = 0 as 2 n² triangles.
    fn fine_square(n: u32) -> Part {
        let positions: Vec<[f32; 3]> = (0..=n)
            .flat_map(|i| (0..=n).map(move |j| [i as f32 / n as f32, j as f32 / n as f32, 0.0]))
            .collect();
        let at = |i: u32, j: u32| i * (n + 1) + j;
        let triangles: Vec<[u32; 3]> = (0..n)
            .flat_map(|i| {
                (0..n).flat_map(move |j| {
                    [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ]
                })
            })
            .collect();
        Part {
            positions,
            triangles,
            color: None,
        }
    }

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn clustering_keeps_a_coarse_mesh_and_collapses_a_fine_one() {
        let c = cube();
        // Cells smaller than the cube's edge keep every vertex and triangle (renumbered).
        let kept = cluster(&c, 0.5);
        assert_eq!(kept.triangles.len(), 12);
        let corners = |p: &Part| {
            let mut v: Vec<[u32; 3]> = p.positions.iter().map(|x| x.map(f32::to_bits)).collect();
            v.sort_unstable();
            v
        };
        assert_eq!(corners(&kept), corners(&c));
        let as_points = |p: &Part| {
            let mut t: Vec<Vec<[u32; 3]>> = p
                .triangles
                .iter()
                .map(|t| {
                    let mut v: Vec<[u32; 3]> = t
                        .iter()
                        .map(|&i| p.positions[i as usize].map(f32::to_bits))
                        .collect();
                    v.sort_unstable();
                    v
                })
                .collect();
            t.sort_unstable();
            t
        };
        assert_eq!(as_points(&kept), as_points(&c));
        // One cell for the whole cube: every triangle collapses.
        assert!(cluster(&c, 10.0).triangles.is_empty());
        // A finely subdivided square (2 × 64² triangles) decimated to ≤ 200 triangles
        // stays a square: the same bounds within a cell.
        let d = decimate(&fine_square(64), 200);
        assert!(
            (50..=200).contains(&d.triangles.len()),
            "{}",
            d.triangles.len()
        );
        let (lo, hi) = d.bounds();
        assert!(
            lo[0] < 0.1 && lo[1] < 0.1 && hi[0] > 0.9 && hi[1] > 0.9,
            "{lo:?} {hi:?}"
        );
    }

    #[test]
    fn the_budget_bounds_the_encoded_size() {
        // 50 cubes take 50 × (128 + 96) bytes: within 12 kB, kept whole.
        assert_eq!(encoded_bytes(&cube()), 128 + 96);
        let mut parts = vec![cube(); 50];
        assert_eq!(fit_budget(&mut parts, 12_000), (600, 600));
        assert!(parts.iter().all(|p| *p == cube()));
        // In 2 kB they do not fit even decimated to nothing: none is drawn.
        let mut parts = vec![cube(); 50];
        assert_eq!(fit_budget(&mut parts, 2_000), (0, 600));
        // A fine square of 8192 triangles in 20 kB: decimated until it fits.
        let mut parts = vec![fine_square(64)];
        let (kept, read) = fit_budget(&mut parts, 20_000);
        assert_eq!(read, 8192);
        assert!(kept > 100 && encoded_bytes(&parts[0]) <= 20_000, "{kept}");
    }

    #[test]
    fn package_names_resolve_under_the_roots_and_never_outside_a_package() {
        let dir = tempfile::tempdir().unwrap();
        let pkg = dir.path().join("share/arm_description");
        std::fs::create_dir_all(pkg.join("meshes")).unwrap();
        std::fs::create_dir_all(pkg.join("urdf")).unwrap();
        std::fs::write(pkg.join("meshes/a.stl"), b"x").unwrap();
        let urdf_dir = pkg.join("urdf");
        let none = PackagePaths::default();
        // Found from the URDF's folder upwards.
        assert_eq!(
            resolve("package://arm_description/meshes/a.stl", &urdf_dir, &none).unwrap(),
            pkg.join("meshes/a.stl")
        );
        // Relative to the URDF's folder, and by a root named as the package.
        assert_eq!(
            resolve("../meshes/a.stl", &urdf_dir, &none).unwrap(),
            urdf_dir.join("../meshes/a.stl")
        );
        let other = tempfile::tempdir().unwrap();
        let roots = PackagePaths {
            roots: vec![pkg.clone()],
        };
        assert_eq!(
            resolve(
                "package://arm_description/meshes/a.stl",
                other.path(),
                &roots
            )
            .unwrap(),
            pkg.join("meshes/a.stl")
        );
        assert!(matches!(
            resolve("package://arm_description/meshes/b.stl", &urdf_dir, &none),
            Err(MeshError::NotFound { .. })
        ));
        for name in [
            "package://arm_description/../arm_description/meshes/a.stl",
            "package://arm_description//etc/a.stl",
            "http://example.invalid/a.stl",
        ] {
            assert!(
                matches!(
                    resolve(name, &urdf_dir, &none),
                    Err(MeshError::BadName { .. })
                ),
                "{name}"
            );
        }
        assert!(matches!(
            resolve(
                "package://arm_description/urdf/robot.urdf",
                &urdf_dir,
                &none
            ),
            Err(MeshError::Extension { .. })
        ));
    }

    /// A file of the workspace's mesh corpus (`tests/meshes`, shared with the CLI tests).
    fn corpus(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/meshes")
            .join(name)
    }

    /// The hand-made box (0.2 × 0.1 × 0.1 m, 8 corners, 12 triangles) in every format: the
    /// triangles and the corners the files hold; the COLLADA one in centimetres, moved
    /// 10 cm along x by its node, red.
    #[test]
    fn hand_made_meshes_parse_to_their_known_triangles() {
        for (name, shift, color) in [
            ("good/box_binary.stl", 0.0, None),
            ("good/box_ascii.stl", 0.0, None),
            ("good/box.obj", 0.0, None),
            ("good/box.dae", 0.1, Some([0.8f32, 0.1, 0.1, 1.0])),
        ] {
            let parts = load(&corpus(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(parts.len(), 1, "{name}");
            let p = &parts[0];
            assert_eq!(p.triangles.len(), 12, "{name}");
            // The corners, once each (welded).
            assert_eq!(p.positions.len(), 8, "{name}");
            let (lo, hi) = p.bounds();
            let expect_lo = [shift - 0.1, -0.05, -0.05];
            let expect_hi = [shift + 0.1, 0.05, 0.05];
            for k in 0..3 {
                assert!(
                    (f64::from(lo[k]) - expect_lo[k]).abs() < 1e-6
                        && (f64::from(hi[k]) - expect_hi[k]).abs() < 1e-6,
                    "{name}: {lo:?} {hi:?}"
                );
            }
            // Every triangle is a half face of the box: its area is half a face's.
            let area: f64 = p
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| p.positions[i as usize].map(f64::from));
                    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                    let n = [
                        u[1] * v[2] - u[2] * v[1],
                        u[2] * v[0] - u[0] * v[2],
                        u[0] * v[1] - u[1] * v[0],
                    ];
                    0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
                })
                .sum();
            let surface = 2.0 * (0.2 * 0.1 + 0.2 * 0.1 + 0.1 * 0.1);
            assert!((area - surface).abs() < 1e-6, "{name}: area {area}");
            if let Some(c) = color {
                let got = p.color.expect("the DAE's diffuse colour");
                assert!((0..4).all(|k| (got[k] - c[k]).abs() < 1e-6), "{got:?}");
            }
        }
    }

    /// `<up_axis>`: the box of `good/box.dae` written Y-up and moved 10 cm along its y
    /// (the document's up) stands 10 cm up the URDF's z; X-up, along its x.
    #[test]
    fn collada_up_axis_turns_to_z_up() {
        let text = std::fs::read_to_string(corpus("good/box.dae")).unwrap();
        for (up, translate, centre) in [
            ("Y_UP", "0 10 0", [0.0, 0.0, 0.1]),
            ("X_UP", "10 0 0", [0.0, 0.0, 0.1]),
            ("Z_UP", "0 10 0", [0.0, 0.1, 0.0]),
        ] {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("box.dae");
            let doc = text
                .replace(
                    "<up_axis>Z_UP</up_axis>",
                    &format!("<up_axis>{up}</up_axis>"),
                )
                .replace(
                    "<translate>10 0 0</translate>",
                    &format!("<translate>{translate}</translate>"),
                );
            std::fs::write(&path, doc).unwrap();
            let parts = load(&path).unwrap_or_else(|e| panic!("{up}: {e}"));
            let (lo, hi) = parts[0].bounds();
            for k in 0..3 {
                let mid = 0.5 * f64::from(lo[k] + hi[k]);
                assert!((mid - centre[k]).abs() < 1e-6, "{up}: {lo:?} {hi:?}");
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("box.dae");
        std::fs::write(&path, text.replace("Z_UP</up_axis>", "W_UP</up_axis>")).unwrap();
        assert!(load(&path).unwrap_err().to_string().contains("W_UP"));
    }

    /// The bad corpus: each file refused by what is wrong with it.
    #[test]
    fn bad_meshes_are_refused_by_name() {
        let err = |name: &str| load(&corpus(name)).expect_err(name);
        assert!(matches!(
            err("bad/truncated.stl"),
            MeshError::StlTruncated { size: 354, .. }
        ));
        assert!(matches!(
            err("bad/count_too_large.stl"),
            MeshError::StlCount {
                count: 1000,
                held: 12,
                ..
            }
        ));
        assert!(matches!(
            err("bad/latin1.obj"),
            MeshError::NotUtf8 { line: 1, .. }
        ));
        match err("bad/external.dae") {
            MeshError::ExternalReference { reference, .. } => {
                assert_eq!(reference, "other.dae#box");
            }
            e => panic!("{e:?}"),
        }
        assert!(matches!(
            err("bad/dtd.dae"),
            MeshError::DtdRefused { line: 2, .. }
        ));
        assert!(matches!(
            err("bad/empty.stl"),
            MeshError::StlTruncated { size: 0, .. }
        ));
        // Each message names the file.
        for name in ["bad/truncated.stl", "bad/latin1.obj", "bad/dtd.dae"] {
            assert!(err(name).to_string().contains(name), "{}", err(name));
        }
    }
}

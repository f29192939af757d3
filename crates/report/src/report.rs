//! `report.html`: one self-contained page per run (no network, scripts, fonts or images from
//! elsewhere) with the scenario, the summary, the paper's figures as inline SVG and an
//! animation of the robot. The page is complete without JavaScript; the script
//! (`assets/report.js`) animates the robot and moves a time cursor over every figure. A
//! URDF robot's page also inlines three.js (`assets/three/`, r147, MIT) and draws the robot
//! in WebGL with the URDF's visuals ([`mesh`] reads and decimates the meshes to
//! [`mesh::BUDGET_BYTES`]); the SVG drawing stays for browsers without WebGL.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;
use spacemanip_model::Vec2;

use crate::figures::{self, Plot};
use crate::mesh::{self, PackagePaths, RobotVisuals, Shape};
use crate::output::write_atomic;
use crate::robot::{self, ARROW_M_PER_N, FLAME_M_PER_N, Frame, Nozzle};
use crate::scene::{P2, Scene, SceneRow, View};
use crate::track::{self, Sample};
use spacemanip_scenario::PlantModel;
use spacemanip_scenario::Scenario;
use spacemanip_scenario::error::RunDirError;

static TEMPLATE: &str = include_str!("../assets/report.html");
static SCRIPT: &str = include_str!("../assets/report.js");
/// three.js r147 and its orbit controls (`assets/three/README.md`), inlined in 3-D pages.
static THREE: &str = concat!(
    include_str!("../assets/three/three.min.js"),
    "\n",
    include_str!("../assets/three/OrbitControls.js")
);

/// The legend of the paper's robot.
fn paper_legend() -> String {
    format!(
        "<ul id=\"legend\">\n\
         <li><span class=\"swatch\" style=\"background:#c9d3e0;border:1px solid #345\"></span>spacecraft body (thrusters 1–8 counter-clockwise from the (+,+) corner, two per corner)</li>\n\
         <li><span class=\"swatch\" style=\"background:#f80\"></span>thruster flame, {} m per N of applied thrust</li>\n\
         <li><span class=\"swatch\" style=\"background:#333\"></span>links 1–3</li>\n\
         <li><span class=\"swatch\" style=\"background:#80f\"></span>end-effector force (F1, F2), {} m per N</li>\n\
         <li><span class=\"swatch\" style=\"background:#0a0;opacity:0.5\"></span>desired end-effector path</li>\n\
         <li><span class=\"swatch\" style=\"background:#d00\"></span>actual end-effector path (so far)</li>\n\
         </ul>",
        num(FLAME_M_PER_N),
        num(ARROW_M_PER_N)
    )
}

/// Column offsets of one row of the embedded data (each row is a flat array of numbers):
/// `t`, 4 corners, 3 joints, end-effector, desired end-effector (x, y each), thrusts v1..v8,
/// force F1, F2.
const LAYOUT: [(&str, usize); 7] = [
    ("t", 0),
    ("corners", 1),
    ("joints", 9),
    ("ee", 15),
    ("desired", 17),
    ("thrust", 19),
    ("force", 27),
];

/// Escapes text for HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A number with at most 6 decimals and no trailing zeros (µm for positions); `null` when
/// not finite (JSON has no NaN).
fn num(x: f64) -> String {
    if !x.is_finite() {
        return "null".into();
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".into(),
        s => s.into(),
    }
}

fn pt(p: &Vec2) -> String {
    format!("{},{}", num(p.x), num(p.y))
}

/// The embedded data: layout, thruster table, scales, and one row per recorded instant.
fn data_json(frames: &[Frame], nozzles: &[Nozzle; 8]) -> String {
    let mut s = String::from("{\"layout\":{");
    let layout: Vec<String> = LAYOUT.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
    s += &layout.join(",");
    s += "},\"thrusters\":[";
    let th: Vec<String> = nozzles
        .iter()
        .map(|n| {
            format!(
                "{{\"corner\":{},\"dir\":[{},{}]}}",
                n.corner,
                num(n.flame[0]),
                num(n.flame[1])
            )
        })
        .collect();
    s += &th.join(",");
    let _ = write!(
        s,
        "],\"flame_m_per_n\":{},\"arrow_m_per_n\":{},\"rows\":[",
        num(FLAME_M_PER_N),
        num(ARROW_M_PER_N)
    );
    for (i, f) in frames.iter().enumerate() {
        let mut row = vec![f.t];
        for p in f.corners.iter().chain(&f.joints) {
            row.extend([p.x, p.y]);
        }
        row.extend([f.end_effector.x, f.end_effector.y, f.desired.x, f.desired.y]);
        row.extend(f.thrust);
        row.extend([f.force.x, f.force.y]);
        debug_assert_eq!(row.len(), 29);
        push_row(&mut s, i, &row);
    }
    s += "]}";
    s
}

/// Appends row `i` of the embedded data, a JSON array of compact numbers.
fn push_row(s: &mut String, i: usize, row: &[f64]) {
    if i > 0 {
        s.push(',');
    }
    s.push('[');
    *s += &row.iter().map(|&x| num(x)).collect::<Vec<_>>().join(",");
    s.push(']');
}

/// The robot at the last frame as static SVG (world frame, y up); the script redraws it.
fn robot_svg(frames: &[Frame], nozzles: &[Nozzle; 8]) -> String {
    let (lo, hi) = robot::bounds(frames, nozzles, 0.08);
    let size = hi - lo;
    let height = (640.0 * size.y / size.x).round().clamp(200.0, 900.0);
    let f = frames.last().expect("at least one frame");
    let poly = |pts: &mut dyn Iterator<Item = &Vec2>| pts.map(pt).collect::<Vec<_>>().join(" ");
    let mut s = format!(
        "<svg id=\"robot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"{height}\" \
         viewBox=\"{} {} {} {}\" role=\"img\" aria-label=\"the space manipulator\">\n\
         <defs><marker id=\"head\" viewBox=\"0 0 10 10\" refX=\"9\" refY=\"5\" markerWidth=\"6\" \
         markerHeight=\"6\" orient=\"auto-start-reverse\"><path d=\"M0,0 L10,5 L0,10 z\" fill=\"#80f\"/></marker></defs>\n\
         <g transform=\"scale(1,-1)\">\n",
        num(lo.x),
        num(-hi.y),
        num(size.x),
        num(size.y)
    );
    let ns = "vector-effect=\"non-scaling-stroke\"";
    let desired: Vec<Vec2> = frames.iter().map(|f| f.desired).collect();
    let actual: Vec<Vec2> = frames.iter().map(|f| f.end_effector).collect();
    let _ = writeln!(
        s,
        "<polyline id=\"desired\" class=\"desired\" {ns} points=\"{}\"/>",
        poly(&mut desired.iter())
    );
    let _ = writeln!(
        s,
        "<polyline id=\"actual\" class=\"actual\" {ns} points=\"{}\"/>",
        poly(&mut actual.iter())
    );
    // The rigid mount from the spacecraft centre to joint 1 (the mounting point (p1, p2)).
    let centre = f.corners.iter().sum::<Vec2>() / 4.0;
    let _ = writeln!(
        s,
        "<polyline id=\"mount\" class=\"mount\" {ns} points=\"{} {}\"/>",
        pt(&centre),
        pt(&f.joints[0])
    );
    let _ = writeln!(
        s,
        "<polygon id=\"body\" class=\"body\" {ns} points=\"{}\"/>",
        poly(&mut f.corners.iter())
    );
    for k in 0..8 {
        let (base, tip) = f.flame(k, nozzles);
        let d = tip - base;
        let n = if d.norm() > 0.0 {
            Vec2::new(-d.y, d.x).normalize() * 0.012
        } else {
            Vec2::zeros()
        };
        let _ = writeln!(
            s,
            "<polygon id=\"flame{}\" class=\"flame\" {ns} points=\"{} {} {}\"><title>thruster {}</title></polygon>",
            k + 1,
            pt(&(base + n)),
            pt(&tip),
            pt(&(base - n)),
            k + 1
        );
    }
    let mut chain: Vec<Vec2> = f.joints.to_vec();
    chain.push(f.end_effector);
    let _ = writeln!(
        s,
        "<polyline id=\"links\" class=\"link\" {ns} points=\"{}\"/>",
        poly(&mut chain.iter())
    );
    for (k, j) in f.joints.iter().enumerate() {
        let _ = writeln!(
            s,
            "<circle id=\"joint{}\" class=\"joint\" {ns} cx=\"{}\" cy=\"{}\" r=\"0.018\"/>",
            k + 1,
            num(j.x),
            num(j.y)
        );
    }
    let (tail, head) = f.arrow();
    let _ = writeln!(
        s,
        "<line id=\"force\" class=\"force\" {ns} marker-end=\"url(#head)\" x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"/>",
        num(tail.x),
        num(tail.y),
        num(head.x),
        num(head.y)
    );
    let _ = writeln!(
        s,
        "<circle id=\"ee\" class=\"ee\" cx=\"{}\" cy=\"{}\" r=\"0.015\"/>",
        num(f.end_effector.x),
        num(f.end_effector.y)
    );
    s += "</g>\n</svg>";
    s
}

/// The figures, each inline SVG in a `<figure>` that carries its plotting area's mapping
/// from time to SVG x (`data-x0/x1` seconds at `data-px0/px1`, rows `data-py0..py1`).
fn figures_html(plots: &[Plot]) -> String {
    let mut s = String::new();
    for p in plots {
        let svg = match p.svg.find("<svg") {
            Some(i) => &p.svg[i..],
            None => &p.svg,
        };
        let a = &p.axis;
        let _ = writeln!(
            s,
            "<figure class=\"plot\" id=\"{}\" aria-label=\"{}\" data-x0=\"{}\" data-x1=\"{}\" data-px0=\"{}\" data-px1=\"{}\" data-py0=\"{}\" data-py1=\"{}\">\n{}\n</figure>",
            escape(&p.stem),
            escape(&p.title),
            a.x.0,
            a.x.1,
            a.px.0,
            a.px.1,
            a.py.0,
            a.py.1,
            svg.trim(),
        );
    }
    s
}

/// A JSON number for people: integers as they are, others to 6 significant digits.
fn readable(n: &serde_json::Number) -> String {
    match n.as_f64() {
        Some(x) if !(n.is_u64() || n.is_i64()) => {
            if x == 0.0 {
                "0".into()
            } else if (1e-3..1e6).contains(&x.abs()) {
                let digits = (5 - x.abs().log10().floor() as i32).max(0) as usize;
                let s = format!("{x:.digits$}");
                if s.contains('.') {
                    s.trim_end_matches('0').trim_end_matches('.').into()
                } else {
                    s
                }
            } else {
                format!("{x:.5e}")
            }
        }
        _ => n.to_string(),
    }
}

/// `summary.json` (less the scenario) as a two-column table, nested keys joined by `.`.
fn summary_table(summary: &Value) -> String {
    fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, String, bool)>) {
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    if prefix.is_empty() && k == "scenario" {
                        continue;
                    }
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            Value::Number(n) => out.push((prefix.into(), readable(n), true)),
            Value::String(s) => out.push((prefix.into(), s.clone(), false)),
            Value::Array(a) if a.is_empty() => out.push((prefix.into(), "none".into(), false)),
            other => out.push((prefix.into(), other.to_string(), false)),
        }
    }
    let mut rows = Vec::new();
    walk("", summary, &mut rows);
    let mut s = String::from("<table id=\"summary\">\n<tr><th>quantity</th><th>value</th></tr>\n");
    for (k, v, numeric) in rows {
        let class = if numeric { " class=\"num\"" } else { "" };
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td{class}>{}</td></tr>",
            escape(&k),
            escape(&v)
        );
    }
    s + "</table>"
}

/// The page: the paper's robot in its plane, a URDF robot as a 3-D scene (its meshes found
/// through `ROS_PACKAGE_PATH` and the URDF's folder only).
///
/// # Errors
/// As [`page`].
///
/// # Panics
/// If `rows` is empty.
pub fn html(
    scenario: &Scenario,
    summary: &Value,
    rows: &[Sample],
    plots: &[Plot],
) -> Result<String, String> {
    page(
        scenario,
        summary,
        rows,
        plots,
        &PackagePaths::with_environment(&[]),
    )
    .map(|(text, _)| text)
}

/// The page and the warnings about what it does not draw (meshes not found or refused).
///
/// # Errors
/// The scenario's plant cannot be modelled ([`Scenario::plant_model`]), as a message.
///
/// # Panics
/// As [`html`].
pub fn page(
    scenario: &Scenario,
    summary: &Value,
    rows: &[Sample],
    plots: &[Plot],
    packages: &PackagePaths,
) -> Result<(String, Vec<String>), String> {
    let last = rows.last().expect("at least one row");
    let mut warnings = Vec::new();
    let mut three = String::new();
    let plant = scenario.plant_model().map_err(|e| e.to_string())?;
    let (robot, legend, views, data) = match plant {
        PlantModel::Robot(resolved) => {
            let robot = &resolved.robot;
            let scene = Scene::new(robot, rows);
            let frame = Framing::of(&scene);
            let urdf_dir = resolved.urdf.parent().unwrap_or(Path::new("."));
            let visuals = mesh::robot_visuals(&resolved.visuals, urdf_dir, packages);
            warnings.clone_from(&visuals.warnings);
            let poses = link_poses(robot, rows, &visuals.links);
            three = THREE.to_string();
            (
                scene_svg(&scene, &frame),
                scene_legend(&scene, &visuals),
                views_html(scene.default_view),
                scene_data_json(&scene, &frame, &visuals, &poses),
            )
        }
        PlantModel::Paper(model) => {
            let nozzles = robot::nozzles(&model);
            let frames = robot::frames(&model, rows);
            (
                robot_svg(&frames, &nozzles),
                paper_legend(),
                String::new(),
                data_json(&frames, &nozzles),
            )
        }
    };
    let scenario_toml = toml::to_string(scenario).unwrap_or_else(|e| e.to_string());
    let status = summary["status"].as_str().unwrap_or("unknown");
    let fill = [
        ("{{NAME}}", escape(&scenario.name)),
        ("{{STATUS}}", escape(status)),
        ("{{T_END}}", num(scenario.integrator.t_end)),
        ("{{ROWS}}", rows.len().to_string()),
        ("{{VERSION}}", env!("CARGO_PKG_VERSION").into()),
        ("{{LAST}}", (rows.len() - 1).to_string()),
        ("{{T_LAST}}", format!("{:.3}", last.t)),
        ("{{VIEWS}}", views),
        ("{{ROBOT}}", robot),
        ("{{LEGEND}}", legend),
        ("{{FIGURES}}", figures_html(plots)),
        ("{{SUMMARY}}", summary_table(summary)),
        ("{{SCENARIO}}", escape(&scenario_toml)),
        ("{{DATA}}", data),
        ("{{THREE}}", three),
        ("{{SCRIPT}}", SCRIPT.into()),
    ];
    // One pass over the template, so that text filled in is never scanned for placeholders.
    let mut out = String::with_capacity(TEMPLATE.len() + (1 << 20));
    let mut rest = TEMPLATE;
    while let Some(i) = rest.find("{{") {
        out += &rest[..i];
        let (key, value) = fill
            .iter()
            .find(|(k, _)| rest[i..].starts_with(k))
            .unwrap_or_else(|| panic!("unknown placeholder at {:?}", &rest[i..i + 12]));
        out += value;
        rest = &rest[i + key.len()..];
    }
    Ok((out + rest, warnings))
}

/// Each link of `links` in the world frame at each row: rotation rows (9), then position
/// `[m]` (3).
fn link_poses(
    robot: &spacemanip_model::robot::Robot,
    rows: &[Sample],
    links: &[String],
) -> Vec<Vec<f64>> {
    use spacemanip_model::multibody::{self, Data};
    let model = robot.model();
    let infos: Vec<_> = links
        .iter()
        .map(|n| {
            model
                .links()
                .iter()
                .find(|l| &l.name == n)
                .expect("a link of the URDF")
        })
        .collect();
    let mut data = Data::new(model);
    rows.iter()
        .map(|r| {
            multibody::forward_kinematics(model, &mut data, &r.q);
            let mut out = Vec::with_capacity(12 * infos.len());
            for l in &infos {
                let x = data.body_placement(l.body).compose(&l.placement);
                for i in 0..3 {
                    for j in 0..3 {
                        out.push(x.rotation[(i, j)]);
                    }
                }
                out.extend([x.translation.x, x.translation.y, x.translation.z]);
            }
            out
        })
        .collect()
}

/// The embedded visuals: the links' names and each shape (a mesh as base64 of little-endian
/// f32 positions and u16 or u32 triangle indices).
fn visuals_json(v: &RobotVisuals) -> String {
    let f = |x: &[f64]| x.iter().map(|&x| num(x)).collect::<Vec<_>>().join(",");
    let names: Vec<String> = v
        .links
        .iter()
        .map(|n| serde_json::to_string(n).expect("JSON"))
        .collect();
    let mut s = format!("{{\"links\":[{}],\"items\":[", names.join(","));
    for (k, it) in v.items.iter().enumerate() {
        if k > 0 {
            s.push(',');
        }
        let (r, t) = &it.origin;
        let color: Vec<f64> = it.color.iter().map(|&c| f64::from(c)).collect();
        let _ = write!(
            s,
            "{{\"link\":{},\"R\":[{}],\"t\":[{}],\"color\":[{}],",
            it.link,
            f(&r.concat()),
            f(t),
            f(&color)
        );
        match &it.shape {
            Shape::Box(size) => {
                let _ = write!(s, "\"kind\":\"box\",\"size\":[{}]}}", f(size));
            }
            Shape::Cylinder(radius, length) => {
                let _ = write!(
                    s,
                    "\"kind\":\"cylinder\",\"radius\":{},\"length\":{}}}",
                    num(*radius),
                    num(*length)
                );
            }
            Shape::Sphere(radius) => {
                let _ = write!(s, "\"kind\":\"sphere\",\"radius\":{}}}", num(*radius));
            }
            Shape::Mesh(part) => {
                let pos: Vec<u8> = part
                    .positions
                    .iter()
                    .flatten()
                    .flat_map(|x| x.to_le_bytes())
                    .collect();
                let wide = part.positions.len() > 1 << 16;
                let idx: Vec<u8> = if wide {
                    part.triangles
                        .iter()
                        .flatten()
                        .flat_map(|i| i.to_le_bytes())
                        .collect()
                } else {
                    part.triangles
                        .iter()
                        .flatten()
                        .flat_map(|&i| (i as u16).to_le_bytes())
                        .collect()
                };
                let _ = write!(
                    s,
                    "\"kind\":\"mesh\",\"wide\":{wide},\"triangles\":{},\"pos\":\"{}\",\"idx\":\"{}\"}}",
                    part.triangles.len(),
                    mesh::base64(&pos),
                    mesh::base64(&idx)
                );
            }
        }
    }
    s + "]}"
}

/// The view buttons of a 3-D page (shown by the script).
fn views_html(default: View) -> String {
    let mut s = String::from("<span id=\"views\">view");
    for v in View::ALL {
        let on = if v == default { " class=\"on\"" } else { "" };
        let _ = write!(
            s,
            " <button type=\"button\" data-view=\"{0}\"{on}>{0}</button>",
            v.name()
        );
    }
    s + "</span>\n"
}

/// The legend of a URDF robot's scene, with the meshes not drawn.
fn scene_legend(scene: &Scene, visuals: &RobotVisuals) -> String {
    let list = |names: &[String]| escape(&names.join(", "));
    let mut notes = String::new();
    if visuals.triangles.1 > 0 {
        let _ = writeln!(
            notes,
            "<p id=\"mesh-budget\">Meshes: {} of {} triangles drawn (the page's budget for \
             meshes is {} MB; beyond it they are decimated).</p>",
            visuals.triangles.0,
            visuals.triangles.1,
            mesh::BUDGET_BYTES / 1_000_000
        );
    }
    if !visuals.warnings.is_empty() {
        notes += "<ul id=\"not-drawn\">\n";
        for w in &visuals.warnings {
            let _ = writeln!(notes, "<li>{}</li>", escape(w));
        }
        notes += "</ul>\n";
    }
    notes
        + &format!(
            "<ul id=\"legend\">\n\
         <li><span class=\"swatch\" style=\"background:#c9d3e0;border:1px solid #345\"></span>root body (its box); thrusters {}</li>\n\
         <li><span class=\"swatch\" style=\"background:#f80\"></span>thruster flame, opposite to the force it pushes with, {} m per N of applied thrust</li>\n\
         <li><span class=\"swatch\" style=\"background:#333\"></span>links, between joint origins</li>\n\
         <li><span class=\"swatch\" style=\"background:#d00\"></span>end-effector frames: {}</li>\n\
         <li><span class=\"swatch\" style=\"background:#80f\"></span>disturbance force, {} m per N</li>\n\
         <li><span class=\"swatch\" style=\"background:#0a0;opacity:0.5\"></span>desired path of {}</li>\n\
         <li><span class=\"swatch\" style=\"background:#d00;opacity:0.6\"></span>actual path (so far)</li>\n\
         <li>orthographic views: xy from +z, xz from −y, yz from +x, iso from (1, 1, 1); z up</li>\n\
         </ul>",
            list(&scene.thrusters),
            num(scene.flame_m_per_n),
            list(&scene.frame_names),
            num(scene.arrow_m_per_n),
            if scene.tracked.is_empty() {
                "no position task".to_string()
            } else {
                list(&scene.tracked)
            },
        )
}

/// Each view's box (a 5 % margin) and the dot radii `[m]` (joints, frames: from the default
/// view's box), computed once per page.
struct Framing {
    boxes: [(P2, P2); 4],
    radii: (f64, f64),
}

impl Framing {
    fn of(scene: &Scene) -> Self {
        let boxes = View::ALL.map(|v| scene.bounds(v, 0.05));
        let (lo, hi) = boxes[View::ALL
            .iter()
            .position(|&v| v == scene.default_view)
            .expect("a view")];
        let side = (hi.0 - lo.0).max(hi.1 - lo.1);
        Framing {
            boxes,
            radii: (0.011 * side, 0.009 * side),
        }
    }

    fn of_view(&self, view: View) -> (P2, P2) {
        self.boxes[View::ALL.iter().position(|&v| v == view).expect("a view")]
    }
}

/// Column offsets of a scene row (a flat array): `t`, the root body's centre (3) and
/// rotation (9, rows), the link segments (6 each), the joints, the end-effector frames, the
/// position tasks' frames and their desired positions (3 each), the thrusters' world
/// position and direction (6 each), the applied thrusts, where the force acts (3) and the
/// force (3).
fn scene_layout(scene: &Scene, n_links: usize) -> Vec<(&'static str, usize)> {
    let r = &scene.rows[0];
    let d = &r.drawing;
    let sizes = [
        ("t", 1),
        ("center", 3),
        ("rotation", 9),
        ("segments", 6 * d.segments.len()),
        ("joints", 3 * d.joints.len()),
        ("frames", 3 * r.frames.len()),
        ("tracked", 3 * r.tracked.len()),
        ("desired", 3 * r.desired.len()),
        ("thrusters", 6 * d.thrusters.len()),
        ("thrust", r.thrust.len()),
        ("force_at", 3),
        ("force", 3),
        ("links", 12 * n_links),
        ("end", 0),
    ];
    let mut offset = 0;
    sizes
        .iter()
        .map(|&(k, n)| {
            offset += n;
            (k, offset - n)
        })
        .collect()
}

/// The embedded data of a 3-D page: layout, counts, views (axes and view boxes), scales and
/// one row per recorded instant.
fn scene_data_json(
    scene: &Scene,
    frame: &Framing,
    visuals: &RobotVisuals,
    poses: &[Vec<f64>],
) -> String {
    let layout = scene_layout(scene, visuals.links.len());
    let width = layout.last().expect("the end").1;
    let r0 = &scene.rows[0];
    let v3 = |p: &[f64; 3]| format!("[{},{},{}]", num(p[0]), num(p[1]), num(p[2]));
    let (r_joint, r_frame) = frame.radii;
    let mut s = String::from("{\"kind\":\"scene\",\"layout\":{");
    s += &layout
        .iter()
        .map(|(k, v)| format!("\"{k}\":{v}"))
        .collect::<Vec<_>>()
        .join(",");
    let _ = write!(
        s,
        "}},\"counts\":{{\"segments\":{},\"joints\":{},\"frames\":{},\"tracked\":{},\"thrusters\":{}}},",
        r0.drawing.segments.len(),
        r0.drawing.joints.len(),
        r0.frames.len(),
        r0.tracked.len(),
        r0.drawing.thrusters.len()
    );
    let _ = write!(
        s,
        "\"half_extents\":{},\"flame_m_per_n\":{},\"flame_width\":{},\"arrow_m_per_n\":{},\"r_joint\":{},\"r_frame\":{},\"default_view\":\"{}\",\"tracked_frame\":{},\"views\":{{",
        v3(&r0.drawing.base_half_extents),
        num(scene.flame_m_per_n),
        num(scene.flame_width()),
        num(scene.arrow_m_per_n),
        num(r_joint),
        num(r_frame),
        scene.default_view.name(),
        scene
            .tracked
            .first()
            .and_then(|n| scene.frame_names.iter().position(|f| f == n))
            .map_or("null".into(), |i| i.to_string()),
    );
    let views: Vec<String> = View::ALL
        .iter()
        .map(|&v| {
            let (right, up) = v.axes();
            let (lo, hi) = frame.of_view(v);
            format!(
                "\"{}\":{{\"right\":{},\"up\":{},\"box\":[{},{},{},{}]}}",
                v.name(),
                v3(&right),
                v3(&up),
                num(lo.0),
                num(lo.1),
                num(hi.0 - lo.0),
                num(hi.1 - lo.1)
            )
        })
        .collect();
    s += &views.join(",");
    s += "},\"visuals\":";
    s += &visuals_json(visuals);
    s += ",\"rows\":[";
    let mut row = Vec::with_capacity(width);
    for (i, r) in scene.rows.iter().enumerate() {
        let d = &r.drawing;
        row.clear();
        row.push(r.t);
        row.extend(d.base_center);
        d.base_rotation.iter().for_each(|x| row.extend(x));
        d.segments
            .iter()
            .for_each(|(a, b)| row.extend(a.iter().chain(b)));
        d.joints.iter().for_each(|p| row.extend(p));
        r.frames.iter().for_each(|p| row.extend(p));
        r.tracked.iter().for_each(|p| row.extend(p));
        r.desired.iter().for_each(|p| row.extend(p));
        d.thrusters
            .iter()
            .for_each(|(a, b)| row.extend(a.iter().chain(b)));
        row.extend(&r.thrust);
        row.extend(r.force_at);
        row.extend(r.force);
        row.extend(&poses[i]);
        debug_assert_eq!(row.len(), width);
        push_row(&mut s, i, &row);
    }
    s += "]}";
    s
}

fn pt2(p: &P2) -> String {
    format!("{},{}", num(p.0), num(p.1))
}

/// A URDF robot at the last row as static SVG in its default view (screen y up); the script
/// redraws it and switches views.
fn scene_svg(scene: &Scene, frame: &Framing) -> String {
    let view = scene.default_view;
    let (lo, hi) = frame.of_view(view);
    let (w, h) = (hi.0 - lo.0, hi.1 - lo.1);
    let height = (640.0 * h / w).round().clamp(200.0, 900.0);
    let last = scene.rows.len() - 1;
    let shapes = scene.shapes(last, view);
    let (r_joint, r_frame) = frame.radii;
    let mut s = format!(
        "<svg id=\"robot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"{height}\" \
         viewBox=\"{} {} {} {}\" role=\"img\" aria-label=\"the robot, {} view\">\n\
         <defs><marker id=\"head\" viewBox=\"0 0 10 10\" refX=\"9\" refY=\"5\" markerWidth=\"6\" \
         markerHeight=\"6\" orient=\"auto-start-reverse\"><path d=\"M0,0 L10,5 L0,10 z\" fill=\"#80f\"/></marker></defs>\n\
         <g transform=\"scale(1,-1)\">\n",
        num(lo.0),
        num(-hi.1),
        num(w),
        num(h),
        view.name()
    );
    let ns = "vector-effect=\"non-scaling-stroke\"";
    let path = |of: &dyn Fn(&SceneRow) -> [f64; 3]| {
        scene
            .rows
            .iter()
            .map(|r| pt2(&view.project(&of(r))))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for k in 0..scene.tracked.len() {
        let _ = writeln!(
            s,
            "<polyline id=\"desired{}\" class=\"desired\" {ns} points=\"{}\"/>",
            k + 1,
            path(&|r| r.desired[k])
        );
        let _ = writeln!(
            s,
            "<polyline id=\"actual{}\" class=\"actual\" {ns} points=\"{}\"/>",
            k + 1,
            path(&|r| r.tracked[k])
        );
    }
    for (f, face) in shapes.faces.iter().enumerate() {
        let _ = writeln!(
            s,
            "<polygon id=\"face{}\" class=\"face\" {ns} points=\"{}\"/>",
            f + 1,
            face.iter().map(pt2).collect::<Vec<_>>().join(" ")
        );
    }
    for (k, flame) in shapes.flames.iter().enumerate() {
        let points = flame.map_or(String::new(), |f| {
            f.iter().map(pt2).collect::<Vec<_>>().join(" ")
        });
        let _ = writeln!(
            s,
            "<polygon id=\"flame{}\" class=\"flame\" {ns} points=\"{points}\"><title>thruster {}</title></polygon>",
            k + 1,
            escape(&scene.thrusters[k])
        );
    }
    let d: String = shapes
        .segments
        .iter()
        .map(|[a, b]| format!("M{} L{} ", pt2(a), pt2(b)))
        .collect();
    let _ = writeln!(
        s,
        "<path id=\"links\" class=\"link\" {ns} d=\"{}\"/>",
        d.trim_end()
    );
    for (k, j) in shapes.joints.iter().enumerate() {
        let _ = writeln!(
            s,
            "<circle id=\"joint{}\" class=\"joint\" {ns} cx=\"{}\" cy=\"{}\" r=\"{}\"/>",
            k + 1,
            num(j.0),
            num(j.1),
            num(r_joint)
        );
    }
    let [tail, head] = shapes.force;
    let _ = writeln!(
        s,
        "<line id=\"force\" class=\"force\" {ns} marker-end=\"url(#head)\" x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"/>",
        num(tail.0),
        num(tail.1),
        num(head.0),
        num(head.1)
    );
    for (k, p) in shapes.frames.iter().enumerate() {
        let _ = writeln!(
            s,
            "<circle id=\"frame{}\" class=\"ee\" cx=\"{}\" cy=\"{}\" r=\"{}\"><title>{}</title></circle>",
            k + 1,
            num(p.0),
            num(p.1),
            num(r_frame),
            escape(&scene.frame_names[k])
        );
    }
    s += "</g>\n</svg>";
    s
}

/// Writes `dir/report.html`, meshes found through `packages`; returns a warning for each
/// mesh not drawn (the page lists them too), for the caller to show.
///
/// # Errors
/// I/O errors, with the path.
pub fn write(
    dir: &Path,
    scenario: &Scenario,
    summary: &Value,
    rows: &[Sample],
    plots: &[Plot],
    packages: &PackagePaths,
) -> Result<Vec<String>, String> {
    if rows.is_empty() {
        return Err(format!("{}: no recorded rows to report", dir.display()));
    }
    let (text, warnings) = page(scenario, summary, rows, plots, packages)?;
    write_atomic(&dir.join("report.html"), text.as_bytes())?;
    Ok(warnings)
}

/// The scenario and summary of a finished run directory.
///
/// # Errors
/// A message naming the file.
pub fn read_run(dir: &Path) -> Result<(Scenario, Value, Vec<Sample>), String> {
    let (scenario, summary, _, rows) = read_run_names(dir)?;
    Ok((scenario, summary, rows))
}

/// As [`read_run`], with the run's column names.
///
/// # Errors
/// As [`read_run`].
pub fn read_run_names(dir: &Path) -> Result<(Scenario, Value, track::Names, Vec<Sample>), String> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let summary: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut scenario: Scenario = serde_json::from_value(summary["scenario"].clone())
        .map_err(|e| format!("{}: `scenario`: {e}", path.display()))?;
    if scenario.robot.is_some() {
        // The URDF and tables, relative to the original scenario file.
        let base = summary["scenario_dir"].as_str().ok_or_else(|| {
            format!(
                "{}: `scenario_dir` absent: cannot find the robot's URDF",
                path.display()
            )
        })?;
        scenario
            .resolve_robot(Path::new(base))
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    // What each column is (thruster or motor, its unit) comes from the scenario's plant.
    let names = track::Names::of(&scenario.describe_plant());
    let rows = track::read_csv(&dir.join("timeseries.csv"), &names)?;
    Ok((scenario, summary, names, rows))
}

/// `spacemanip report RUN_DIR`: re-renders the figures from `timeseries.csv` and writes
/// `RUN_DIR/report.html`, meshes found through `packages`; returns [`write()`]'s warnings.
///
/// # Errors
/// [`RunDirError::Read`] as [`read_run`], [`RunDirError::Write`] as [`write()`].
pub fn from_run_dir(dir: &Path, packages: &PackagePaths) -> Result<Vec<String>, RunDirError> {
    let (scenario, summary, names, rows) = read_run_names(dir).map_err(RunDirError::Read)?;
    if rows.is_empty() {
        return Err(RunDirError::Read(format!(
            "{}: no recorded rows to report",
            dir.display()
        )));
    }
    let plots = figures::run_svgs(&rows, &names).map_err(RunDirError::Write)?;
    write(dir, &scenario, &summary, &rows, &plots, packages).map_err(RunDirError::Write)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_compact_and_json_safe() {
        assert_eq!(num(0.5), "0.5");
        assert_eq!(num(-0.0000001), "0");
        assert_eq!(num(2.0), "2");
        assert_eq!(num(-1.2345678), "-1.234568");
        assert_eq!(num(f64::NAN), "null");
    }

    #[test]
    fn summary_numbers_keep_six_significant_digits() {
        let r = |v: Value| readable(v.as_number().unwrap());
        assert_eq!(r(serde_json::json!(84885)), "84885");
        assert_eq!(r(serde_json::json!(0.954847404716048)), "0.954847");
        assert_eq!(r(serde_json::json!(1.42149272)), "1.42149");
        assert_eq!(r(serde_json::json!(1234.56789)), "1234.57");
        assert_eq!(r(serde_json::json!(8.0)), "8");
        assert_eq!(r(serde_json::json!(1.2077181893379593e-7)), "1.20772e-7");
        assert_eq!(r(serde_json::json!(0.0)), "0");
    }

    #[test]
    fn escape_covers_markup() {
        assert_eq!(
            escape("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn the_page_is_self_contained_and_lays_out_every_row() {
        let scenario = Scenario::default();
        let rows: Vec<Sample> = (0..5)
            .map(|k| Sample {
                t: 0.1 * f64::from(k),
                q: vec![0.0, 0.0, 0.1 * f64::from(k), 0.5, 0.4, 0.3],
                qd: vec![0.0; 6],
                e: vec![0.0; 6],
                e_norm: 1e-4,
                s_norm: 0.0,
                w: 0.0,
                v: vec![0.5; 11],
                v_cmd: vec![0.5; 11],
                force: vec![0.3, 0.5],
            })
            .collect();
        let plots = figures::run_svgs(
            &rows,
            &track::Names::of(&spacemanip_model::paper_description()),
        )
        .unwrap();
        let summary = serde_json::json!({"status": "ok", "t_final": 0.4, "scenario": {}});
        let page = html(&scenario, &summary, &rows, &plots).unwrap();
        assert!(!page.contains("{{"), "unfilled placeholder");
        for external in ["src=", "href=\"http", "@import", "url(http"] {
            assert!(!page.contains(external), "external reference {external}");
        }
        assert_eq!(page.matches("<figure class=\"plot\"").count(), 14);
        let start = page.find("id=\"data\">").unwrap() + "id=\"data\">".len();
        let end = start + page[start..].find("</script>").unwrap();
        let data: Value = serde_json::from_str(&page[start..end]).unwrap();
        let r = data["rows"].as_array().unwrap();
        assert_eq!(r.len(), 5);
        assert!(r.iter().all(|row| row.as_array().unwrap().len() == 29));
        let model = spacemanip_model::Model::new(scenario.plant).unwrap();
        let ee = model
            .points(&spacemanip_model::Vec6::from_column_slice(&rows[3].q))
            .end_effector;
        assert!((r[3][15].as_f64().unwrap() - ee.x).abs() < 1e-6);
        assert!((r[3][16].as_f64().unwrap() - ee.y).abs() < 1e-6);
    }
}

//! Figures matching the paper's Figs 2–15, as PNG and SVG (plotters, the vendored DejaVu Sans
//! font so that a fresh machine needs no system fonts).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::output::write_atomic;
use spacemanip_sim::Eval;

static FONT: &[u8] = include_bytes!("assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register() {
    REGISTER.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| ())
            .expect("the vendored font parses");
    });
}

/// One line series.
pub struct Series<'a> {
    /// Legend label (empty: no legend).
    pub label: &'a str,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// Colour index into the palette.
    pub colour: usize,
}

/// A figure to draw.
pub struct Figure<'a> {
    /// File stem, e.g. `fig02_log10_e_norm`.
    pub stem: &'a str,
    /// Title.
    pub title: &'a str,
    /// x axis label with unit.
    pub x_label: &'a str,
    /// y axis label with unit.
    pub y_label: &'a str,
    /// The series.
    pub series: Vec<Series<'a>>,
    /// A vertical marker line (e.g. a threshold time), if any.
    pub hline: Option<f64>,
}

/// Values are drawn within `±LIMIT` so that an overflowing run (plotted up to its fault)
/// still gives finite axes.
const LIMIT: f64 = 1e300;

/// The finite points of a series, clamped to `±LIMIT`.
fn finite_points<'a>(s: &'a Series<'a>) -> impl Iterator<Item = (f64, f64)> + 'a {
    s.points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|&(x, y)| (x.clamp(-LIMIT, LIMIT), y.clamp(-LIMIT, LIMIT)))
}

fn range(series: &[Series], f: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| finite_points(s).map(|p| f(&p)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    fig: &Figure,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (x0, x1) = range(&fig.series, |p| p.0);
    let (mut y0, mut y1) = range(&fig.series, |p| p.1);
    if let Some(h) = fig.hline {
        y0 = y0.min(h);
        y1 = y1.max(h);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(fig.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(fig.x_label)
        .y_desc(fig.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(e)?;
    let palette = [
        BLUE,
        RED,
        RGBColor(0, 140, 0),
        MAGENTA,
        RGBColor(230, 140, 0),
        CYAN,
        BLACK,
    ];
    for s in &fig.series {
        let colour = palette[s.colour % palette.len()];
        let line = chart
            .draw_series(LineSeries::new(finite_points(s), colour.stroke_width(1)))
            .map_err(e)?;
        if !s.label.is_empty() {
            line.label(s.label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(1))
            });
        }
    }
    if let Some(h) = fig.hline {
        chart
            .draw_series(LineSeries::new(
                vec![(x0, h), (x1, h)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(e)?;
    }
    if fig.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// Draws `fig` as `DIR/<stem>.svg` (returned as text, too) and `DIR/<stem>.png`.
///
/// # Errors
/// Drawing or I/O errors, with the path.
pub fn render(dir: &Path, fig: &Figure) -> Result<String, String> {
    register();
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area(),
        fig,
    )?;
    write_atomic(&dir.join(format!("{}.svg", fig.stem)), svg.as_bytes())?;
    let tmp = dir.join(format!(".{}.tmp-{}.png", fig.stem, std::process::id()));
    // PNG: rendered to a temporary name in the same directory, then renamed.
    draw(
        BitMapBackend::new(&tmp, (900, 500)).into_drawing_area(),
        fig,
    )
    .and_then(|()| {
        std::fs::rename(&tmp, dir.join(format!("{}.png", fig.stem)))
            .map_err(|e| format!("{}: {e}", tmp.display()))
    })
    .inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })?;
    Ok(svg)
}

/// The paper's Figs 2–15 from a recorded run: log10‖e‖, thrusters v1..v8, joint torques
/// v9..v11 (applied), and the force F1, F2. Returns `(stem, svg)` pairs.
///
/// # Errors
/// As [`render`].
pub fn paper_figures(dir: &Path, rows: &[Eval]) -> Result<Vec<(String, String)>, String> {
    let col = |f: &dyn Fn(&Eval) -> f64| rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    let mut out = Vec::new();
    let mut one = |stem: String,
                   title: String,
                   y_label: &str,
                   points: Vec<(f64, f64)>,
                   hline: Option<f64>|
     -> Result<(), String> {
        let fig = Figure {
            stem: &stem,
            title: &title,
            x_label: "t [s]",
            y_label,
            series: vec![Series {
                label: "",
                points,
                colour: 0,
            }],
            hline,
        };
        let svg = render(dir, &fig)?;
        out.push((stem.clone(), svg));
        Ok(())
    };
    one(
        "fig02_log10_e_norm".into(),
        "Fig. 2: log10 of the task error norm ||e||".into(),
        "log10 ||e|| [-]",
        col(&|r| r.e_norm().max(1e-300).log10()),
        Some(-6.0),
    )?;
    for k in 0..8 {
        one(
            format!("fig{:02}_v{}", k + 3, k + 1),
            format!(
                "Fig. {}: force v{} of thruster {} (applied)",
                k + 3,
                k + 1,
                k + 1
            ),
            "v [N]",
            col(&|r| r.v_applied[k]),
            None,
        )?;
    }
    for k in 0..3 {
        one(
            format!("fig{:02}_v{}", k + 11, k + 9),
            format!("Fig. {}: torque v{} of joint {}", k + 11, k + 9, k + 1),
            "v [N m]",
            col(&|r| r.v_applied[8 + k]),
            None,
        )?;
    }
    for k in 0..2 {
        one(
            format!("fig{:02}_F{}", k + 14, k + 1),
            format!(
                "Fig. {}: disturbing force F_x{} on the end-effector",
                k + 14,
                k + 1
            ),
            "F [N]",
            col(&|r| r.force[k]),
            None,
        )?;
    }
    Ok(out)
}

//! Figures matching the paper's Figs 2–15, as PNG and SVG (plotters, the vendored DejaVu Sans
//! font so that a fresh machine needs no system fonts).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::output::write_atomic;
use crate::track::{Names, Sample};
use spacemanip_model::Numbering;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Size of every figure `[px]`.
pub const SIZE: (u32, u32) = (900, 500);

/// Registers the vendored DejaVu Sans as plotters' `sans-serif` (once).
pub fn register() {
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
    // A constant series (e.g. an idle thruster) gets a readable ±0.5 band at least.
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        (0.5 * lo.abs()).max(0.5)
    };
    (lo - pad, hi + pad)
}

/// Where a figure's plotting area lies: data x range and its pixel mapping (backend
/// coordinates, which are the SVG user units of the figure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// Data x at the left and right edges of the plotting area.
    pub x: (f64, f64),
    /// Pixel x of the left and right edges.
    pub px: (i32, i32),
    /// Pixel y of the top and bottom edges.
    pub py: (i32, i32),
}

impl Axis {
    /// The pixel x of data `x` (linear, as plotters maps it; the report's script does the same).
    #[cfg(test)]
    pub fn pixel_x(&self, x: f64) -> f64 {
        let (x0, x1) = self.x;
        let (p0, p1) = (f64::from(self.px.0), f64::from(self.px.1));
        p0 + (x - x0) / (x1 - x0) * (p1 - p0)
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    fig: &Figure,
) -> Result<Axis, String>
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
    let (left, top) = chart.backend_coord(&(x0, y1));
    let (right, bottom) = chart.backend_coord(&(x1, y0));
    let axis = Axis {
        x: (x0, x1),
        px: (left, right),
        py: (top, bottom),
    };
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
    root.present().map_err(e)?;
    Ok(axis)
}

/// A figure drawn as SVG.
pub struct Plot {
    /// File stem, e.g. `fig02_log10_e_norm`.
    pub stem: String,
    /// Title.
    pub title: String,
    /// The SVG document.
    pub svg: String,
    /// Its plotting area.
    pub axis: Axis,
}

/// Draws `fig` as SVG text, with its plotting area.
///
/// # Errors
/// Drawing errors.
pub fn render_svg(fig: &Figure) -> Result<(String, Axis), String> {
    register();
    let mut svg = String::new();
    let axis = draw(
        SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(),
        fig,
    )?;
    Ok((svg, axis))
}

/// Draws `fig` as `DIR/<stem>.svg` and `DIR/<stem>.png`; returns the SVG.
///
/// # Errors
/// Drawing or I/O errors, with the path.
pub fn render(dir: &Path, fig: &Figure) -> Result<Plot, String> {
    let (svg, axis) = render_svg(fig)?;
    write_atomic(&dir.join(format!("{}.svg", fig.stem)), svg.as_bytes())?;
    let tmp = dir.join(format!(".{}.tmp-{}.png", fig.stem, std::process::id()));
    // PNG: rendered to a temporary name in the same directory, then renamed.
    draw(BitMapBackend::new(&tmp, SIZE).into_drawing_area(), fig)
        .and_then(|_| {
            std::fs::rename(&tmp, dir.join(format!("{}.png", fig.stem)))
                .map_err(|e| format!("{}: {e}", tmp.display()))
        })
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })?;
    Ok(Plot {
        stem: fig.stem.to_string(),
        title: fig.title.to_string(),
        svg,
        axis,
    })
}

/// The run's figures as SVG only (nothing written), e.g. for the report.
///
/// # Errors
/// As [`render_svg`].
pub fn run_svgs(rows: &[Sample], names: &Names) -> Result<Vec<Plot>, String> {
    figure_set(rows, names, &mut |fig| {
        let (svg, axis) = render_svg(fig)?;
        Ok(Plot {
            stem: fig.stem.to_string(),
            title: fig.title.to_string(),
            svg,
            axis,
        })
    })
}

/// The run's figures written to `dir` as SVG and PNG: for the paper's robot its Figs 2–15
/// (log10‖e‖, thrusters v1..v8, joint torques v9..v11, applied, the force F1, F2); for a
/// URDF robot the same, one figure per thruster and motor by name and per force component.
///
/// # Errors
/// As [`render`].
pub fn run_figures(dir: &Path, rows: &[Sample], names: &Names) -> Result<Vec<Plot>, String> {
    figure_set(rows, names, &mut |fig| render(dir, fig))
}

fn figure_set(
    rows: &[Sample],
    names: &Names,
    draw_one: &mut dyn FnMut(&Figure) -> Result<Plot, String>,
) -> Result<Vec<Plot>, String> {
    let col = |f: &dyn Fn(&Sample) -> f64| rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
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
        out.push(draw_one(&fig)?);
        Ok(())
    };
    one(
        "fig02_log10_e_norm".into(),
        "Fig. 2: log10 of the task error norm ||e||".into(),
        "log10 ||e|| [-]",
        col(&|r| r.e_norm.max(1e-300).log10()),
        Some(-6.0),
    )?;
    let paper = names.numbering == Numbering::Paper;
    let mut fig = 3;
    for (k, v) in names.v.iter().enumerate() {
        let thruster = k < names.thrusters;
        let (label, unit) = (&names.inputs[k], names.units[k]);
        let title = if paper && thruster {
            format!("Fig. {fig}: force v{} of {label} (applied)", k + 1)
        } else if paper {
            format!("Fig. {fig}: torque v{} of {label}", k + 1)
        } else {
            format!("Fig. {fig}: {label} (applied)")
        };
        one(
            format!("fig{fig:02}_{v}"),
            title,
            &format!("v [{unit}]"),
            col(&|r| r.v[k]),
            None,
        )?;
        fig += 1;
    }
    for (k, f) in names.force.iter().enumerate() {
        let title = if paper {
            format!(
                "Fig. {fig}: disturbing force F_x{} on the end-effector",
                k + 1
            )
        } else {
            format!("Fig. {fig}: disturbing force {f} on the disturbance frame")
        };
        one(
            format!("fig{fig:02}_{f}"),
            title,
            "F [N]",
            col(&|r| r.force[k]),
            None,
        )?;
        fig += 1;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The x of every `<polyline>` vertex in `svg`.
    fn polyline_xs(svg: &str) -> Vec<f64> {
        svg.split("<polyline")
            .skip(1)
            .flat_map(|p| {
                let pts = p.split("points=\"").nth(1).unwrap();
                let pts = &pts[..pts.find('"').unwrap()];
                pts.split_whitespace()
                    .map(|xy| xy.split(',').next().unwrap().parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn axis_maps_data_x_to_the_pixels_plotters_draws() {
        // A vertical line at t = 0.7 s in a plot over 0 … 2 s: plotters puts it at the
        // pixel the axis mapping (which the report's cursor uses) predicts.
        let fig = Figure {
            stem: "t",
            title: "t",
            x_label: "t [s]",
            y_label: "y",
            series: vec![
                Series {
                    label: "",
                    points: vec![(0.0, 0.0), (2.0, 1.0)],
                    colour: 0,
                },
                Series {
                    label: "",
                    points: vec![(0.7, 0.0), (0.7, 1.0)],
                    colour: 1,
                },
            ],
            hline: None,
        };
        let (svg, axis) = render_svg(&fig).unwrap();
        // The axes and ticks come first; the two series are the last four vertices.
        let xs = polyline_xs(&svg);
        let xs = &xs[xs.len() - 4..];
        for (x, t) in [(xs[0], 0.0), (xs[1], 2.0), (xs[2], 0.7), (xs[3], 0.7)] {
            assert!(
                (x - axis.pixel_x(t)).abs() <= 1.0,
                "t = {t}: drawn at {x}, axis {axis:?}"
            );
        }
        assert!(axis.px.0 < axis.px.1 && axis.py.0 < axis.py.1);
        assert!(axis.px.1 <= SIZE.0 as i32 && axis.py.1 <= SIZE.1 as i32);
    }
}

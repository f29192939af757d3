//! `spacemanip animate RUN_DIR --gif out.gif`: the robot of a finished run as an animated
//! GIF for slides, drawn with plotters' bitmap backend and encoded by its GIF support (the
//! `gif` crate).

use std::path::Path;

use plotters::prelude::*;
use spacemanip_model::{Model, Vec2};

use crate::figures;
use crate::report;
use crate::robot::{self, Frame};
use crate::scene::{P2, Scene, View};
use spacemanip_scenario::PlantModel;
use spacemanip_scenario::error::RunDirError;

/// How to animate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// GIF frames per second. By default 10.
    pub fps: f64,
    /// Simulated seconds per GIF second. By default 1.
    pub speed: f64,
    /// Width `[px]`; the height follows the robot's extent. By default 480.
    pub width: u32,
    /// A URDF robot's view; by default `xy` for a planar root, else `iso`. The paper's robot
    /// is always drawn in its plane.
    pub view: Option<View>,
}

/// The recorded row shown in each GIF frame: the row nearest to `t0 + j · speed / fps`.
pub fn frame_rows(times: &[f64], opts: &Options) -> Vec<usize> {
    let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
        return Vec::new();
    };
    let step = opts.speed / opts.fps;
    let n = ((t1 - t0) / step + 1e-9).floor() as usize + 1;
    (0..n)
        .map(|j| {
            let t = t0 + j as f64 * step;
            let i = times.partition_point(|&x| x <= t).clamp(1, times.len()) - 1;
            if i + 1 < times.len() && (times[i + 1] - t).abs() < (t - times[i]).abs() {
                i + 1
            } else {
                i
            }
        })
        .collect()
}

fn xy(p: &Vec2) -> (f64, f64) {
    (p.x, p.y)
}

/// Writes the GIF of `frames` to `path`.
///
/// # Errors
/// Drawing or encoding errors, with the path.
pub fn write_gif(
    path: &Path,
    frames: &[Frame],
    model: &Model,
    opts: &Options,
) -> Result<(), String> {
    figures::register();
    let nozzles = robot::nozzles(model);
    let (lo, hi) = robot::bounds(frames, &nozzles, 0.08);
    let size = hi - lo;
    let w = opts.width;
    let h = ((f64::from(w) * size.y / size.x).round() as u32).clamp(120, 4 * w);
    let delay_ms = (1000.0 / opts.fps).round() as u32;
    let err = |e: String| format!("{}: {e}", path.display());
    let root = BitMapBackend::gif(path, (w, h), delay_ms)
        .map_err(|e| err(e.to_string()))?
        .into_drawing_area();
    let times: Vec<f64> = frames.iter().map(|f| f.t).collect();
    let label_size = (f64::from(w) / 28.0).max(10.0);
    for i in frame_rows(&times, opts) {
        let f = &frames[i];
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .build_cartesian_2d(lo.x..hi.x, lo.y..hi.y)
            .map_err(|e| err(e.to_string()))?;
        let e = |x: DrawingAreaErrorKind<_>| err(x.to_string());
        let desired = frames.iter().map(|f| xy(&f.desired));
        chart
            .draw_series(std::iter::once(PathElement::new(
                desired.collect::<Vec<_>>(),
                RGBColor(140, 210, 140).stroke_width(4),
            )))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                frames[..=i]
                    .iter()
                    .map(|f| xy(&f.end_effector))
                    .collect::<Vec<_>>(),
                RGBColor(220, 0, 0).stroke_width(1),
            )))
            .map_err(e)?;
        // The mount, from the spacecraft centre to joint 1 (mostly hidden by the body).
        let centre = f.corners.iter().sum::<Vec2>() / 4.0;
        chart
            .draw_series([PathElement::new(
                vec![xy(&centre), xy(&f.joints[0])],
                RGBColor(51, 68, 85).stroke_width(3),
            )])
            .map_err(e)?;
        let body: Vec<_> = f.corners.iter().map(xy).collect();
        chart
            .draw_series([Polygon::new(body.clone(), RGBColor(201, 211, 224).filled())])
            .map_err(e)?;
        let mut outline = body;
        outline.push(outline[0]);
        chart
            .draw_series([PathElement::new(outline, RGBColor(51, 68, 85))])
            .map_err(e)?;
        for k in 0..8 {
            let (base, tip) = f.flame(k, &nozzles);
            let d = tip - base;
            if d.norm() > 0.0 {
                let n = Vec2::new(-d.y, d.x).normalize() * 0.012;
                chart
                    .draw_series([Polygon::new(
                        vec![xy(&(base + n)), xy(&tip), xy(&(base - n))],
                        RGBColor(255, 136, 0).filled(),
                    )])
                    .map_err(e)?;
            }
        }
        let mut chain: Vec<_> = f.joints.iter().map(xy).collect();
        chain.push(xy(&f.end_effector));
        chart
            .draw_series([PathElement::new(
                chain,
                RGBColor(51, 51, 51).stroke_width(4),
            )])
            .map_err(e)?;
        chart
            .draw_series(
                f.joints
                    .iter()
                    .map(|j| Circle::new(xy(j), 5, WHITE.filled())),
            )
            .map_err(e)?;
        chart
            .draw_series(
                f.joints
                    .iter()
                    .map(|j| Circle::new(xy(j), 5, RGBColor(51, 51, 51).stroke_width(1))),
            )
            .map_err(e)?;
        let (tail, head) = f.arrow();
        let d = head - tail;
        if d.norm() > 0.0 {
            let u = d.normalize() * 0.04;
            let n = Vec2::new(-u.y, u.x) * 0.5;
            let purple = RGBColor(128, 0, 255);
            chart
                .draw_series([PathElement::new(
                    vec![xy(&tail), xy(&(head - u))],
                    purple.stroke_width(2),
                )])
                .map_err(e)?;
            chart
                .draw_series([Polygon::new(
                    vec![xy(&head), xy(&(head - u + n)), xy(&(head - u - n))],
                    purple.filled(),
                )])
                .map_err(e)?;
        }
        chart
            .draw_series([Circle::new(
                xy(&f.end_effector),
                4,
                RGBColor(220, 0, 0).filled(),
            )])
            .map_err(e)?;
        root.draw(&Text::new(
            format!(
                "t = {:.2} s   F = ({:.2}, {:.2}) N",
                f.t, f.force.x, f.force.y
            ),
            (8, 6),
            ("sans-serif", label_size).into_font(),
        ))
        .map_err(|x| err(x.to_string()))?;
        root.present().map_err(|x| err(x.to_string()))?;
    }
    Ok(())
}

/// `spacemanip animate`.
///
/// # Errors
/// [`RunDirError::Read`] for a run directory that cannot be read or bad options,
/// [`RunDirError::Write`] when drawing or writing the GIF fails.
pub fn from_run_dir(dir: &Path, gif: &Path, opts: &Options) -> Result<(), RunDirError> {
    if !(opts.fps.is_finite() && opts.fps > 0.0 && opts.fps <= 100.0) {
        return Err(RunDirError::Read(format!(
            "--fps {}: expected a rate in (0, 100] frames per second",
            opts.fps
        )));
    }
    if !(opts.speed.is_finite() && opts.speed > 0.0) {
        return Err(RunDirError::Read(format!(
            "--speed {}: expected a finite factor > 0",
            opts.speed
        )));
    }
    if !(16..=4096).contains(&opts.width) {
        return Err(RunDirError::Read(format!(
            "--width {}: expected 16 … 4096 px",
            opts.width
        )));
    }
    let (scenario, _, rows) = report::read_run(dir).map_err(RunDirError::Read)?;
    if rows.is_empty() {
        return Err(RunDirError::Read(format!(
            "{}: no recorded rows",
            dir.display()
        )));
    }
    match scenario
        .plant_model()
        .map_err(|e| RunDirError::Read(e.to_string()))?
    {
        PlantModel::Robot(resolved) => {
            let scene = Scene::new(&resolved.robot, &rows);
            let view = opts.view.unwrap_or(scene.default_view);
            write_scene_gif(gif, &scene, view, opts)
        }
        PlantModel::Paper(model) => write_gif(gif, &robot::frames(&model, &rows), &model, opts),
    }
    .map_err(RunDirError::Write)
}

/// Writes the GIF of a URDF robot's `scene` in `view` to `path`: the root body's faces, the
/// flames, links, joints, end-effector frames, force arrow and the tracked frames' paths.
///
/// # Errors
/// Drawing or encoding errors, with the path.
pub fn write_scene_gif(
    path: &Path,
    scene: &Scene,
    view: View,
    opts: &Options,
) -> Result<(), String> {
    figures::register();
    let (lo, hi) = scene.bounds(view, 0.05);
    let w = opts.width;
    let h = ((f64::from(w) * (hi.1 - lo.1) / (hi.0 - lo.0)).round() as u32).clamp(120, 4 * w);
    let delay_ms = (1000.0 / opts.fps).round() as u32;
    let err = |e: String| format!("{}: {e}", path.display());
    let root = BitMapBackend::gif(path, (w, h), delay_ms)
        .map_err(|e| err(e.to_string()))?
        .into_drawing_area();
    let times: Vec<f64> = scene.rows.iter().map(|r| r.t).collect();
    let label_size = (f64::from(w) / 28.0).max(10.0);
    let desired: Vec<Vec<P2>> = (0..scene.tracked.len())
        .map(|k| {
            scene
                .rows
                .iter()
                .map(|r| view.project(&r.desired[k]))
                .collect()
        })
        .collect();
    for i in frame_rows(&times, opts) {
        let shapes = scene.shapes(i, view);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .build_cartesian_2d(lo.0..hi.0, lo.1..hi.1)
            .map_err(|e| err(e.to_string()))?;
        let e = |x: DrawingAreaErrorKind<_>| err(x.to_string());
        for (k, path) in desired.iter().enumerate() {
            chart
                .draw_series([PathElement::new(
                    path.clone(),
                    RGBColor(140, 210, 140).stroke_width(4),
                )])
                .map_err(e)?;
            let actual: Vec<P2> = scene.rows[..=i]
                .iter()
                .map(|r| view.project(&r.tracked[k]))
                .collect();
            chart
                .draw_series([PathElement::new(
                    actual,
                    RGBColor(220, 0, 0).stroke_width(1),
                )])
                .map_err(e)?;
        }
        for face in &shapes.faces {
            chart
                .draw_series([Polygon::new(
                    face.to_vec(),
                    RGBColor(201, 211, 224).mix(0.35).filled(),
                )])
                .map_err(e)?;
            let mut outline = face.to_vec();
            outline.push(face[0]);
            chart
                .draw_series([PathElement::new(outline, RGBColor(51, 68, 85))])
                .map_err(e)?;
        }
        for flame in shapes.flames.iter().flatten() {
            chart
                .draw_series([Polygon::new(flame.to_vec(), RGBColor(255, 136, 0).filled())])
                .map_err(e)?;
        }
        for seg in &shapes.segments {
            chart
                .draw_series([PathElement::new(
                    seg.to_vec(),
                    RGBColor(51, 51, 51).stroke_width(4),
                )])
                .map_err(e)?;
        }
        // Each joint a white disc with a dark rim.
        chart
            .draw_series(shapes.joints.iter().flat_map(|&j| {
                [
                    Circle::new(j, 5, WHITE.filled()),
                    Circle::new(j, 5, RGBColor(51, 51, 51).stroke_width(1)),
                ]
            }))
            .map_err(e)?;
        let [tail, head] = shapes.force;
        if tail != head {
            chart
                .draw_series([PathElement::new(
                    vec![tail, head],
                    RGBColor(128, 0, 255).stroke_width(2),
                )])
                .map_err(e)?;
        }
        chart
            .draw_series(
                shapes
                    .frames
                    .iter()
                    .map(|&p| Circle::new(p, 4, RGBColor(220, 0, 0).filled())),
            )
            .map_err(e)?;
        let f = &scene.rows[i].force;
        root.draw(&Text::new(
            format!(
                "t = {:.2} s   {} view   F = ({:.2}, {:.2}, {:.2}) N",
                times[i],
                view.name(),
                f[0],
                f[1],
                f[2]
            ),
            (8, 6),
            ("sans-serif", label_size).into_font(),
        ))
        .map_err(|x| err(x.to_string()))?;
        root.present().map_err(|x| err(x.to_string()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_follow_the_playback_speed() {
        let times: Vec<f64> = (0..=200).map(|k| 0.01 * f64::from(k)).collect();
        let o = Options {
            fps: 10.0,
            speed: 1.0,
            width: 100,
            view: None,
        };
        let rows = frame_rows(&times, &o);
        assert_eq!(rows.len(), 21);
        assert_eq!(rows[0], 0);
        assert_eq!(rows[5], 50);
        assert_eq!(*rows.last().unwrap(), 200);
        let fast = frame_rows(&times, &Options { speed: 4.0, ..o });
        assert_eq!(fast, vec![0, 40, 80, 120, 160, 200]);
        assert!(frame_rows(&[], &o).is_empty());
    }
}

//! A URDF robot's run as a 3-D scene, for its report and animation: per recorded row the
//! plant's [`Drawing`] (the root body as a box, link segments between joint origins, the
//! thrusters), the task's frames and where the trajectory wants them, the applied thrusts
//! and the end-effector force — all in the world frame `[m]` — and the orthographic
//! projection of the scene onto one of four views (`xy`, `xz`, `yz`, `iso`).
//!
//! `assets/report.js` projects the same rows in the browser (its SVG drawing and its WebGL
//! camera); [`View::axes`] is the one definition of the views all use (the page carries them
//! in its data).

use nalgebra::DVector;
use spacemanip_model::multibody::{self, Data, RootJoint};
use spacemanip_model::robot::{Robot, TaskCoordinate};
use spacemanip_model::{Drawing, Plant};

use crate::track::Sample;

/// A world-frame point or direction `[m]`.
pub type P3 = [f64; 3];
/// A point on the screen: (right, up) `[m]`.
pub type P2 = (f64, f64);

/// An orthographic view of the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From `+z`: x right, y up (a planar robot's plane).
    Xy,
    /// From `−y`: x right, z up.
    Xz,
    /// From `+x`: y right, z up.
    Yz,
    /// Isometric, from `(1, 1, 1)`: z up.
    Iso,
}

impl View {
    /// Every view, in the order of the page's buttons.
    pub const ALL: [View; 4] = [View::Xy, View::Xz, View::Yz, View::Iso];

    /// Its name, as on the page and in `--view`.
    pub fn name(self) -> &'static str {
        match self {
            View::Xy => "xy",
            View::Xz => "xz",
            View::Yz => "yz",
            View::Iso => "iso",
        }
    }

    /// The view called `name`.
    pub fn parse(name: &str) -> Option<View> {
        View::ALL.into_iter().find(|v| v.name() == name)
    }

    /// The screen's axes `(right, up)` as orthonormal world-frame directions; the viewer
    /// looks along `−(right × up)`.
    pub fn axes(self) -> (P3, P3) {
        let (r2, r6) = (std::f64::consts::FRAC_1_SQRT_2, 1.0 / 6f64.sqrt());
        match self {
            View::Xy => ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            View::Xz => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            View::Yz => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            View::Iso => ([-r2, r2, 0.0], [-r6, -r6, 2.0 * r6]),
        }
    }

    /// The screen position of world point `p`.
    pub fn project(self, p: &P3) -> P2 {
        let (r, u) = self.axes();
        (dot(&r, p), dot(&u, p))
    }
}

fn dot(a: &P3, b: &P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The robot at one recorded instant, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneRow {
    /// Time `[s]`.
    pub t: f64,
    /// The plant's drawing at the recorded `q`.
    pub drawing: Drawing,
    /// The frames drawn as end-effectors (the task's frames, then the force's), in the order
    /// of [`Scene::frame_names`].
    pub frames: Vec<P3>,
    /// Each position task's frame (in the order of [`Scene::tracked`]).
    pub tracked: Vec<P3>,
    /// Where the trajectory wants it: `p − e` over the coordinate's rows (a planar robot's
    /// out-of-plane coordinate is the frame's own).
    pub desired: Vec<P3>,
    /// Applied thrusts `[N]`, one per thruster.
    pub thrust: Vec<f64>,
    /// Where the disturbance force acts.
    pub force_at: P3,
    /// The disturbance force `[N]` (zero `z` for a planar robot).
    pub force: P3,
}

/// A recorded run of a URDF robot as a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The rows.
    pub rows: Vec<SceneRow>,
    /// Names of [`SceneRow::frames`].
    pub frame_names: Vec<String>,
    /// Names of the position tasks' frames ([`SceneRow::tracked`]).
    pub tracked: Vec<String>,
    /// Thruster names.
    pub thrusters: Vec<String>,
    /// Flame length per newton of thrust `[m/N]`: the run's largest thrust is drawn 1.5 root
    /// body half extents long.
    pub flame_m_per_n: f64,
    /// Force arrow length per newton `[m/N]`: the run's largest force is drawn half the
    /// robot's initial reach long.
    pub arrow_m_per_n: f64,
    /// The view a page opens with: `xy` for a planar root, else `iso`.
    pub default_view: View,
}

/// Box corner `k` has signs `(k & 1, k >> 1 & 1, k >> 2 & 1)` along the body axes; each face
/// lists its corners in cyclic order.
const FACES: [[usize; 4]; 6] = [
    [0, 2, 6, 4],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 3, 7, 6],
    [0, 1, 3, 2],
    [4, 5, 7, 6],
];

/// The root body's eight corners, world frame.
pub fn box_corners(d: &Drawing) -> [P3; 8] {
    std::array::from_fn(|k| {
        let s = [
            if k & 1 == 0 { -1.0 } else { 1.0 },
            if k >> 1 & 1 == 0 { -1.0 } else { 1.0 },
            if k >> 2 & 1 == 0 { -1.0 } else { 1.0 },
        ];
        let b: P3 = std::array::from_fn(|a| s[a] * d.base_half_extents[a]);
        std::array::from_fn(|i| d.base_center[i] + dot(&d.base_rotation[i], &b))
    })
}

/// What one row looks like in one view, screen coordinates `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shapes {
    /// The root body's six faces.
    pub faces: [[P2; 4]; 6],
    /// Each thruster's flame as a triangle (base side, tip, base side); `None` when it does
    /// not fire or fires along the line of sight.
    pub flames: Vec<Option<[P2; 3]>>,
    /// Link segments.
    pub segments: Vec<[P2; 2]>,
    /// Joint origins.
    pub joints: Vec<P2>,
    /// End-effector frames.
    pub frames: Vec<P2>,
    /// The force arrow `(tail, head)`.
    pub force: [P2; 2],
}

impl Scene {
    /// The scene of `rows`, recorded from a run of `robot`.
    pub fn new(robot: &Robot, rows: &[Sample]) -> Scene {
        let model = robot.model();
        let frame_id = |name: &str| model.frame_id(name).expect("a resolved robot's frame");
        let mut frame_ids: Vec<usize> = Vec::new();
        let mut tracked = Vec::new();
        for (c, &(offset, dim)) in robot.task_coordinates().iter().zip(&robot.task_layout()) {
            match c {
                TaskCoordinate::Position { frame } => {
                    tracked.push((frame_id(frame), offset, dim));
                    frame_ids.push(frame_id(frame));
                }
                TaskCoordinate::Orientation { frame } => frame_ids.push(frame_id(frame)),
                TaskCoordinate::BasePose | TaskCoordinate::Joint { .. } => {}
            }
        }
        frame_ids.push(robot.disturbance_frame());
        let mut seen = Vec::new();
        frame_ids.retain(|f| {
            let new = !seen.contains(f);
            seen.push(*f);
            new
        });
        let n_thr = robot.thrusters().len();
        let mut data = Data::new(model);
        let scene_rows: Vec<SceneRow> = rows
            .iter()
            .map(|r| {
                multibody::forward_kinematics(model, &mut data, &r.q);
                let at = |f: usize| {
                    let p = multibody::frame_placement(model, &data, f).translation;
                    [p.x, p.y, p.z]
                };
                let tracked_now: Vec<P3> = tracked.iter().map(|&(f, _, _)| at(f)).collect();
                let desired = tracked
                    .iter()
                    .zip(&tracked_now)
                    .map(|(&(_, offset, dim), p)| {
                        std::array::from_fn(|k| {
                            if k < dim {
                                p[k] - r.e[offset + k]
                            } else {
                                p[k]
                            }
                        })
                    })
                    .collect();
                SceneRow {
                    t: r.t,
                    drawing: robot.drawing(&DVector::from_column_slice(&r.q)),
                    frames: frame_ids.iter().map(|&f| at(f)).collect(),
                    tracked: tracked_now,
                    desired,
                    thrust: r.v[..n_thr].to_vec(),
                    force_at: at(robot.disturbance_frame()),
                    force: std::array::from_fn(|k| r.force.get(k).copied().unwrap_or(0.0)),
                }
            })
            .collect();
        let largest = |f: &dyn Fn(&SceneRow) -> f64| {
            scene_rows
                .iter()
                .map(f)
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max)
        };
        let max_thrust = largest(&|r| r.thrust.iter().fold(0.0, |m, v| m.max(v.abs())));
        let max_force = largest(&|r| dot(&r.force, &r.force).sqrt());
        let half = scene_rows.first().map_or(0.1, |r| {
            r.drawing
                .base_half_extents
                .iter()
                .fold(0.0_f64, |m, &h| m.max(h))
        });
        let reach = scene_rows.first().map_or(1.0, |r| {
            let c = r.drawing.base_center;
            r.drawing
                .joints
                .iter()
                .chain(&r.frames)
                .map(|p| {
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt()
                })
                .fold(half, f64::max)
        });
        let names = model.frames();
        Scene {
            rows: scene_rows,
            frame_names: frame_ids.iter().map(|&f| names[f].name.clone()).collect(),
            tracked: tracked
                .iter()
                .map(|&(f, _, _)| names[f].name.clone())
                .collect(),
            thrusters: robot.thrusters().iter().map(|t| t.name.clone()).collect(),
            flame_m_per_n: if max_thrust > 0.0 {
                1.5 * half / max_thrust
            } else {
                0.0
            },
            arrow_m_per_n: if max_force > 0.0 {
                0.5 * reach / max_force
            } else {
                0.0
            },
            default_view: if model.root() == RootJoint::Planar {
                View::Xy
            } else {
                View::Iso
            },
        }
    }

    /// The width of a flame's base `[m]`, a tenth of the root body's largest half extent.
    pub fn flame_width(&self) -> f64 {
        self.rows.first().map_or(0.01, |r| {
            0.1 * r
                .drawing
                .base_half_extents
                .iter()
                .fold(0.0_f64, |m, &h| m.max(h))
        })
    }

    /// Row `i` in `view`.
    pub fn shapes(&self, i: usize, view: View) -> Shapes {
        let r = &self.rows[i];
        let d = &r.drawing;
        let p = |x: &P3| view.project(x);
        let corners = box_corners(d).map(|c| p(&c));
        let w = self.flame_width();
        let flames = d
            .thrusters
            .iter()
            .zip(&r.thrust)
            .map(|((at, dir), &v)| {
                let len = -v * self.flame_m_per_n;
                let tip: P3 = std::array::from_fn(|k| at[k] + dir[k] * len);
                let (b, t) = (p(at), p(&tip));
                let (dx, dy) = (t.0 - b.0, t.1 - b.1);
                let n = dx.hypot(dy);
                (n > 1e-9 && n.is_finite()).then(|| {
                    let (nx, ny) = (-dy / n * w, dx / n * w);
                    [(b.0 + nx, b.1 + ny), t, (b.0 - nx, b.1 - ny)]
                })
            })
            .collect();
        let head: P3 = std::array::from_fn(|k| r.force_at[k] + r.force[k] * self.arrow_m_per_n);
        Shapes {
            faces: FACES.map(|f| f.map(|k| corners[k])),
            flames,
            segments: d.segments.iter().map(|(a, b)| [p(a), p(b)]).collect(),
            joints: d.joints.iter().map(p).collect(),
            frames: r.frames.iter().map(p).collect(),
            force: [p(&r.force_at), p(&head)],
        }
    }

    /// A box `(min, max)` around everything `view` shows over the run, with a margin of
    /// `pad` times its larger side; non-finite points are left out.
    pub fn bounds(&self, view: View, pad: f64) -> (P2, P2) {
        let (mut lo, mut hi) = (
            (f64::INFINITY, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        let mut add = |q: P2| {
            if q.0.is_finite() && q.1.is_finite() {
                lo = (lo.0.min(q.0), lo.1.min(q.1));
                hi = (hi.0.max(q.0), hi.1.max(q.1));
            }
        };
        for (i, r) in self.rows.iter().enumerate() {
            let s = self.shapes(i, view);
            s.faces.iter().flatten().for_each(|&q| add(q));
            s.flames.iter().flatten().flatten().for_each(|&q| add(q));
            s.segments.iter().flatten().for_each(|&q| add(q));
            s.frames.iter().for_each(|&q| add(q));
            s.force.iter().for_each(|&q| add(q));
            r.desired.iter().for_each(|q| add(view.project(q)));
        }
        if !lo.0.is_finite() {
            return ((-1.0, -1.0), (1.0, 1.0));
        }
        let m = pad * (hi.0 - lo.0).max(hi.1 - lo.1).max(1e-3);
        ((lo.0 - m, lo.1 - m), (hi.0 + m, hi.1 + m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_orthonormal_right_handed_and_look_from_where_they_say() {
        let cross = |a: &P3, b: &P3| -> P3 {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let toward_viewer = [
            (View::Xy, [0.0, 0.0, 1.0]),
            (View::Xz, [0.0, -1.0, 0.0]),
            (View::Yz, [1.0, 0.0, 0.0]),
            (View::Iso, [1.0 / 3f64.sqrt(); 3]),
        ];
        for (v, eye) in toward_viewer {
            let (r, u) = v.axes();
            assert!((dot(&r, &r) - 1.0).abs() < 1e-15 && (dot(&u, &u) - 1.0).abs() < 1e-15);
            assert!(dot(&r, &u).abs() < 1e-15);
            let n = cross(&r, &u);
            assert!(
                (0..3).all(|k| (n[k] - eye[k]).abs() < 1e-15),
                "{v:?}: {n:?}"
            );
            assert_eq!(View::parse(v.name()), Some(v));
        }
        // The world's z axis is up in every view but the top one.
        assert_eq!(View::Xz.project(&[0.3, 5.0, 0.2]), (0.3, 0.2));
        assert_eq!(View::Yz.project(&[5.0, 0.3, 0.2]), (0.3, 0.2));
        assert!(View::Iso.project(&[0.0, 0.0, 1.0]).1 > 0.8);
        assert_eq!(View::parse("top"), None);
    }

    #[test]
    fn box_corners_span_the_half_extents_along_the_rotated_axes() {
        let d = Drawing {
            base_center: [1.0, 2.0, 3.0],
            // A quarter turn about z: body x is world y.
            base_rotation: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            base_half_extents: [0.5, 0.2, 0.1],
            ..Drawing::default()
        };
        let c = box_corners(&d);
        // Corner 7 = (+, +, +) in the body: world (1 − 0.2, 2 + 0.5, 3 + 0.1).
        let expect = [0.8, 2.5, 3.1];
        assert!(
            (0..3).all(|k| (c[7][k] - expect[k]).abs() < 1e-15),
            "{:?}",
            c[7]
        );
        // Every face is a rectangle: opposite corners equidistant from the centre.
        for f in FACES {
            let side = |a: usize, b: usize| {
                (0..3)
                    .map(|k| (c[f[a]][k] - c[f[b]][k]).powi(2))
                    .sum::<f64>()
            };
            assert!(
                (side(0, 1) - side(2, 3)).abs() < 1e-12 && (side(1, 2) - side(3, 0)).abs() < 1e-12
            );
            assert!((side(0, 2) - side(1, 3)).abs() < 1e-12);
        }
    }
}

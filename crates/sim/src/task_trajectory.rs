//! Desired trajectories for a declared task (any robot): one [`BlockTrajectory`] per task
//! coordinate, sampled into a [`TaskReference`] in the task's layout.
//!
//! A position-like block (positions, planar angles, joints) moves as
//! `p_d(t) = a + b s(t)` for a scalar time scaling `s` ([`Profile`]); a 3-D orientation
//! moves about a fixed axis, `R_d(t) = exp(s(t) [r]×) R_s`, whose angular velocity and
//! acceleration are `ω_d = ṡ r`, `ω̇_d = s̈ r` (world frame); the reference carries
//! `log R_d`, `ω_d`, `ω̇_d` in its `p`, `ṗ`, `p̈` slots (the plant's convention,
//! `spacemanip_model::robot`). A table of times and values is interpolated by a natural
//! cubic spline: `p`, `ṗ` and `p̈` continuous.

use nalgebra::{DVector, Dyn, Rotation3, Vector3};
use spacemanip_model::TaskReference;

use crate::trajectory::{PaperTrajectory, Trajectory};

/// A scalar time scaling `s(t)` with its rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// `s = 0`.
    Hold,
    /// The minimum-jerk quintic `s = 10τ³ − 15τ⁴ + 6τ⁵`, `τ = (t − start)/duration`
    /// clamped to `[0, 1]`: from 0 to 1 with zero rate and acceleration at both ends.
    Quintic {
        /// When the move starts `[s]`.
        start: f64,
        /// How long it takes `[s]`, > 0.
        duration: f64,
    },
    /// `s = sin(2π f t + φ) − sin φ` (0 at `t = 0`).
    Sinusoid {
        /// Frequency `f` `[Hz]`.
        frequency: f64,
        /// Phase `φ` `[rad]`.
        phase: f64,
    },
}

impl Profile {
    /// `(s, ṡ, s̈)` at `t` `[s]`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        match *self {
            Self::Hold => (0.0, 0.0, 0.0),
            Self::Quintic { start, duration } => {
                let tau = (t - start) / duration;
                if tau <= 0.0 {
                    (0.0, 0.0, 0.0)
                } else if tau >= 1.0 {
                    (1.0, 0.0, 0.0)
                } else {
                    let (t2, t3) = (tau * tau, tau * tau * tau);
                    (
                        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
                        30.0 * t2 * (1.0 - tau) * (1.0 - tau) / duration,
                        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (duration * duration),
                    )
                }
            }
            Self::Sinusoid { frequency, phase } => {
                let w = std::f64::consts::TAU * frequency;
                let (s, c) = (w * t + phase).sin_cos();
                (s - phase.sin(), w * c, -w * w * s)
            }
        }
    }
}

/// A natural cubic spline through `(t_k, y_k)` (strictly increasing `t_k`, two or more
/// knots): `p`, `ṗ`, `p̈` continuous, `p̈ = 0` at both ends, continued as a straight line
/// outside the knots.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    /// The spline through the knots.
    ///
    /// # Panics
    /// With fewer than two knots or lengths that differ (the loader checks both).
    pub fn new(t: Vec<f64>, y: Vec<f64>) -> Self {
        let n = t.len();
        assert!(n >= 2 && y.len() == n, "a spline needs two or more knots");
        // Tridiagonal system for the interior second derivatives (Thomas algorithm).
        let mut m = vec![0.0; n];
        if n > 2 {
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let mut diag = vec![0.0; n];
            let mut rhs = vec![0.0; n];
            for i in 1..n - 1 {
                diag[i] = 2.0 * (h[i - 1] + h[i]);
                rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
            }
            for i in 2..n - 1 {
                let w = h[i - 1] / diag[i - 1];
                diag[i] -= w * h[i - 1];
                rhs[i] -= w * rhs[i - 1];
            }
            for i in (1..n - 1).rev() {
                let next = if i + 1 < n - 1 { m[i + 1] } else { 0.0 };
                m[i] = (rhs[i] - h[i] * next) / diag[i];
            }
        }
        Self { t, y, m }
    }

    /// `(p, ṗ, p̈)` at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        let slope = |i: usize| {
            let h = self.t[i + 1] - self.t[i];
            (self.y[i + 1] - self.y[i]) / h - h * (2.0 * self.m[i] + self.m[i + 1]) / 6.0
        };
        if t <= self.t[0] {
            let d = slope(0);
            return (self.y[0] + d * (t - self.t[0]), d, 0.0);
        }
        if t >= self.t[n - 1] {
            let i = n - 2;
            let h = self.t[i + 1] - self.t[i];
            let d = (self.y[i + 1] - self.y[i]) / h + h * (self.m[i] + 2.0 * self.m[i + 1]) / 6.0;
            return (self.y[n - 1] + d * (t - self.t[n - 1]), d, 0.0);
        }
        let i = self
            .t
            .partition_point(|&tk| tk <= t)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - t) / h, (t - self.t[i]) / h);
        let (mi, mj) = (self.m[i], self.m[i + 1]);
        let p = a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * mi + (b * b * b - b) * mj) * h * h / 6.0;
        let dp = (self.y[i + 1] - self.y[i]) / h
            + (-(3.0 * a * a - 1.0) * mi + (3.0 * b * b - 1.0) * mj) * h / 6.0;
        let ddp = a * mi + b * mj;
        (p, dp, ddp)
    }
}

/// One task coordinate's desired motion.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockTrajectory {
    /// `p_d = from + delta s(t)` entry by entry.
    Linear {
        /// Value at `s = 0`.
        from: Vec<f64>,
        /// Change per unit of `s`.
        delta: Vec<f64>,
        /// The time scaling.
        profile: Profile,
    },
    /// `R_d = exp(s(t) [rotation]×) start` (3-D orientation blocks).
    Rotation {
        /// `R_s`.
        start: Rotation3<f64>,
        /// The rotation at `s = 1`, as a world-frame rotation vector `[rad]`.
        rotation: Vector3<f64>,
        /// The time scaling.
        profile: Profile,
    },
    /// The paper's (26) for a planar end-effector position `(x_e, y_e)` (2 entries) or a
    /// planar base pose `(x_c, y_c, θ)` (3 entries).
    Paper {
        /// Its parameters.
        trajectory: PaperTrajectory,
        /// Which part: the end-effector (2) or the base (3).
        base: bool,
    },
    /// A spline per entry.
    Table(Vec<Spline>),
    /// A 3-D orientation about a fixed axis by a tabulated angle: `R_d = exp(θ(t) [a]×) start`.
    RotationTable {
        /// `R_s`.
        start: Rotation3<f64>,
        /// Unit axis (world).
        axis: Vector3<f64>,
        /// `θ(t)` `[rad]`.
        angle: Spline,
    },
}

/// A desired trajectory for a declared task: blocks at their offsets, `nv` entries in all.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTrajectory {
    n: usize,
    blocks: Vec<(usize, BlockTrajectory)>,
}

impl TaskTrajectory {
    /// The blocks `(offset, trajectory)`, covering `0..n`.
    pub fn new(n: usize, blocks: Vec<(usize, BlockTrajectory)>) -> Self {
        Self { n, blocks }
    }
}

fn rotation_sample(
    start: &Rotation3<f64>,
    r: &Vector3<f64>,
    (s, sd, sdd): (f64, f64, f64),
) -> [Vector3<f64>; 3] {
    let rd = Rotation3::new(r * s) * start;
    [spacemanip_model::so3::log(&rd), r * sd, r * sdd]
}

impl Trajectory<Dyn> for TaskTrajectory {
    fn sample(&self, t: f64) -> TaskReference<Dyn> {
        let mut out = TaskReference {
            p: DVector::zeros(self.n),
            p_dot: DVector::zeros(self.n),
            p_ddot: DVector::zeros(self.n),
        };
        self.sample_into(t, &mut out);
        out
    }

    fn sample_into(&self, t: f64, out: &mut TaskReference<Dyn>) {
        let TaskReference { p, p_dot, p_ddot } = out;
        p.fill(0.0);
        p_dot.fill(0.0);
        p_ddot.fill(0.0);
        for (o, b) in &self.blocks {
            let o = *o;
            match b {
                BlockTrajectory::Linear {
                    from,
                    delta,
                    profile,
                } => {
                    let (s, sd, sdd) = profile.eval(t);
                    for k in 0..from.len() {
                        p[o + k] = from[k] + delta[k] * s;
                        p_dot[o + k] = delta[k] * sd;
                        p_ddot[o + k] = delta[k] * sdd;
                    }
                }
                BlockTrajectory::Rotation {
                    start,
                    rotation,
                    profile,
                } => {
                    let [a, b, c] = rotation_sample(start, rotation, profile.eval(t));
                    for k in 0..3 {
                        (p[o + k], p_dot[o + k], p_ddot[o + k]) = (a[k], b[k], c[k]);
                    }
                }
                BlockTrajectory::Paper { trajectory, base } => {
                    let (pp, pd, pdd) = trajectory.eval(t);
                    let idx: &[usize] = if *base { &[3, 4, 5] } else { &[0, 1] };
                    for (k, &i) in idx.iter().enumerate() {
                        (p[o + k], p_dot[o + k], p_ddot[o + k]) = (pp[i], pd[i], pdd[i]);
                    }
                }
                BlockTrajectory::Table(splines) => {
                    for (k, sp) in splines.iter().enumerate() {
                        (p[o + k], p_dot[o + k], p_ddot[o + k]) = sp.eval(t);
                    }
                }
                BlockTrajectory::RotationTable { start, axis, angle } => {
                    let [a, b, c] = rotation_sample(start, axis, angle.eval(t));
                    for k in 0..3 {
                        (p[o + k], p_dot[o + k], p_ddot[o + k]) = (a[k], b[k], c[k]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of `f` (value, rate) at `t`.
    fn fd(f: impl Fn(f64) -> f64, t: f64) -> f64 {
        let h = 1e-5;
        (f(t + h) - f(t - h)) / (2.0 * h)
    }

    #[test]
    fn profiles_rates_are_derivatives() {
        for p in [
            Profile::Quintic {
                start: 0.5,
                duration: 2.0,
            },
            Profile::Sinusoid {
                frequency: 0.3,
                phase: 0.4,
            },
        ] {
            for t in [0.2, 0.9, 1.7, 2.4] {
                let (_, sd, sdd) = p.eval(t);
                assert!((fd(|t| p.eval(t).0, t) - sd).abs() < 1e-8, "{p:?} at {t}");
                assert!((fd(|t| p.eval(t).1, t) - sdd).abs() < 1e-7, "{p:?} at {t}");
            }
        }
        let q = Profile::Quintic {
            start: 1.0,
            duration: 2.0,
        };
        assert_eq!(q.eval(0.0), (0.0, 0.0, 0.0));
        assert_eq!(q.eval(3.5), (1.0, 0.0, 0.0));
        assert_eq!(
            Profile::Sinusoid {
                frequency: 1.0,
                phase: 0.7
            }
            .eval(0.0)
            .0,
            0.0
        );
    }

    #[test]
    fn spline_interpolates_with_continuous_rates() {
        let t = vec![0.0, 0.5, 1.5, 2.0, 3.0];
        let y: Vec<f64> = t.iter().map(|x: &f64| (1.3 * x).sin()).collect();
        let sp = Spline::new(t.clone(), y.clone());
        for (tk, yk) in t.iter().zip(&y) {
            assert!((sp.eval(*tk).0 - yk).abs() < 1e-14);
        }
        // Rates are derivatives; p, ṗ, p̈ are continuous at the knots and the ends.
        for x in [0.2, 0.7, 1.9, 2.6] {
            let (_, d, dd) = sp.eval(x);
            assert!((fd(|t| sp.eval(t).0, x) - d).abs() < 1e-8);
            assert!((fd(|t| sp.eval(t).1, x) - dd).abs() < 1e-6);
        }
        for x in [0.0, 0.5, 1.5, 2.0, 3.0] {
            let (a, b) = (sp.eval(x - 1e-9), sp.eval(x + 1e-9));
            assert!(
                (a.0 - b.0).abs() < 1e-8 && (a.1 - b.1).abs() < 1e-7 && (a.2 - b.2).abs() < 1e-6
            );
        }
        // Natural ends.
        assert!(sp.eval(0.0).2.abs() < 1e-12 && sp.eval(3.0).2.abs() < 1e-12);
        // Outside the table (which here starts at t = 1 s, at y = 0.5): linear, on with the
        // end rates.
        let late: Vec<f64> = t.iter().map(|x| x + 1.0).collect();
        let raised: Vec<f64> = y.iter().map(|y| y + 0.5).collect();
        let sp = Spline::new(late, raised);
        for (end, beyond) in [(1.0, 0.5), (4.0, 4.75)] {
            let (p, d, _) = sp.eval(end);
            let inside = if end == 1.0 { end + 1e-9 } else { end - 1e-9 };
            assert!((sp.eval(inside).1 - d).abs() < 1e-7, "rate at {end}");
            let (pb, db, ddb) = sp.eval(beyond);
            assert!(
                (pb - (p + d * (beyond - end))).abs() < 1e-14,
                "{pb} at {beyond}"
            );
            assert_eq!((db, ddb), (d, 0.0));
        }
    }

    /// Blocks land at their offsets: two linear blocks around the paper's base block.
    #[test]
    fn blocks_fill_their_own_entries() {
        let quintic = Profile::Quintic {
            start: 0.0,
            duration: 2.0,
        };
        let paper = PaperTrajectory::default();
        let traj = TaskTrajectory::new(
            7,
            vec![
                (
                    0,
                    BlockTrajectory::Linear {
                        from: vec![1.0, 2.0],
                        delta: vec![0.5, -1.0],
                        profile: quintic,
                    },
                ),
                (
                    2,
                    BlockTrajectory::Paper {
                        trajectory: paper,
                        base: true,
                    },
                ),
                (
                    5,
                    BlockTrajectory::Table(vec![
                        Spline::new(vec![0.0, 4.0], vec![3.0, 7.0]),
                        Spline::new(vec![0.0, 4.0], vec![4.0, 0.0]),
                    ]),
                ),
            ],
        );
        let t = 1.0;
        let r = traj.sample(t);
        let (s, sd, sdd) = quintic.eval(t);
        let (pp, pd, pdd) = paper.eval(t);
        let want_p = [1.0 + 0.5 * s, 2.0 - s, pp[3], pp[4], pp[5], 4.0, 3.0];
        let want_pd = [0.5 * sd, -sd, pd[3], pd[4], pd[5], 1.0, -1.0];
        let want_pdd = [0.5 * sdd, -sdd, pdd[3], pdd[4], pdd[5], 0.0, 0.0];
        for k in 0..7 {
            assert!((r.p[k] - want_p[k]).abs() < 1e-14, "p[{k}]");
            assert!((r.p_dot[k] - want_pd[k]).abs() < 1e-14, "ṗ[{k}]");
            assert!((r.p_ddot[k] - want_pdd[k]).abs() < 1e-14, "p̈[{k}]");
        }
    }

    #[test]
    fn a_rotation_block_moves_about_its_axis_with_the_profiles_rates() {
        let start = Rotation3::new(Vector3::new(0.1, -0.2, 0.3));
        let r = Vector3::new(0.0, 0.4, -0.3);
        let traj = TaskTrajectory::new(
            3,
            vec![(
                0,
                BlockTrajectory::Rotation {
                    start,
                    rotation: r,
                    profile: Profile::Quintic {
                        start: 0.0,
                        duration: 2.0,
                    },
                },
            )],
        );
        let at = |t: f64| {
            spacemanip_model::so3::exp(&Vector3::from_column_slice(traj.sample(t).p.as_slice()))
        };
        for t in [0.3, 1.1] {
            let s = traj.sample(t);
            // ω_d from finite differences of R_d: Ṙ Rᵀ = [ω]×.
            let h = 1e-6;
            let d =
                (at(t + h).matrix() - at(t - h).matrix()) / (2.0 * h) * at(t).matrix().transpose();
            let w = Vector3::new(d[(2, 1)], d[(0, 2)], d[(1, 0)]);
            assert!((w - Vector3::from_column_slice(s.p_dot.as_slice())).norm() < 1e-7);
        }
        assert!((at(2.5).matrix() - (Rotation3::new(r) * start).matrix()).amax() < 1e-12);
    }
}

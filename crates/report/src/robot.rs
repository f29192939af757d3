//! The paper's robot as the report and the animation draw it in the plane: per recorded row,
//! what its drawing ([`Plant::drawing`], the plant's own kinematics) puts in the world frame,
//! the desired end-effector position, the thrusters' flames and the end-effector force.

use spacemanip_model::{Drawing, Model, Plant, Vec2, Vec6};

use crate::track::Sample;

/// Flame length per unit thrust `[m/N]`.
pub const FLAME_M_PER_N: f64 = 0.25;
/// Force arrow length per unit force `[m/N]`.
pub const ARROW_M_PER_N: f64 = 0.5;

/// A thruster as the plane view draws it: the spacecraft corner it sits at and its flame's
/// body-frame unit direction, minus the force it pushes with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nozzle {
    /// Index into [`Frame::corners`] (`(+,+)`, `(−,+)`, `(−,−)`, `(+,−)` in the body frame).
    pub corner: usize,
    /// The flame's direction in the body frame.
    pub flame: [f64; 2],
}

/// The spacecraft's corners in the plane: the drawing's base box, `(+,+)`, `(−,+)`, `(−,−)`,
/// `(+,−)` in the body frame.
fn corners(d: &Drawing) -> [Vec2; 4] {
    let (c, r, h) = (d.base_center, d.base_rotation, d.base_half_extents);
    [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].map(|(sx, sy): (f64, f64)| {
        let (x, y) = (sx * h[0], sy * h[1]);
        Vec2::new(
            c[0] + (r[0][0] * x + r[0][1] * y),
            c[1] + (r[1][0] * x + r[1][1] * y),
        )
    })
}

/// The thrusters of the paper's robot, read off its drawing at `q = 0` (body and world axes
/// then coincide): each at the corner its drawing puts it, its flame opposite to its force.
pub fn nozzles(model: &Model) -> [Nozzle; 8] {
    let d = model.drawing(&Vec6::zeros());
    let at = corners(&d);
    std::array::from_fn(|k| {
        let (p, f) = d.thrusters[k];
        let corner = (0..4)
            .min_by(|&a, &b| {
                let dist = |i: usize| (at[i] - Vec2::new(p[0], p[1])).norm();
                dist(a).total_cmp(&dist(b))
            })
            .unwrap_or(0);
        // The drawing's directions are unit vectors, in the plane.
        Nozzle {
            corner,
            flame: [-f[0], -f[1]],
        }
    })
}

/// The robot at one recorded instant, world frame `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time `[s]`.
    pub t: f64,
    /// Spacecraft corners, `(+,+)`, `(−,+)`, `(−,−)`, `(+,−)` in the body frame.
    pub corners: [Vec2; 4],
    /// Joints 1, 2, 3.
    pub joints: [Vec2; 3],
    /// End-effector.
    pub end_effector: Vec2,
    /// Desired end-effector position `p_d,xy = f_xy(q) − e_xy`.
    pub desired: Vec2,
    /// Applied thrusts `v1..v8` `[N]`.
    pub thrust: [f64; 8],
    /// End-effector force `(F1, F2)` `[N]`.
    pub force: Vec2,
}

impl Frame {
    /// The body axes `(x̂, ŷ)` in the world frame, from the corners.
    pub fn body_axes(&self) -> (Vec2, Vec2) {
        let c = &self.corners;
        ((c[0] - c[1]).normalize(), (c[0] - c[3]).normalize())
    }

    /// Thruster `k`'s flame as `(base, tip)`: from its corner along its flame direction,
    /// [`FLAME_M_PER_N`] per newton of applied thrust (none for a non-positive thrust).
    pub fn flame(&self, k: usize, nozzles: &[Nozzle; 8]) -> (Vec2, Vec2) {
        let (ex, ey) = self.body_axes();
        let Nozzle { corner, flame } = nozzles[k];
        let base = self.corners[corner];
        let d = ex * flame[0] + ey * flame[1];
        (base, base + d * (FLAME_M_PER_N * self.thrust[k].max(0.0)))
    }

    /// The force arrow `(tail, head)` at the end-effector.
    pub fn arrow(&self) -> (Vec2, Vec2) {
        (
            self.end_effector,
            self.end_effector + self.force * ARROW_M_PER_N,
        )
    }
}

/// The frames of a recorded run, from the robot's drawing at each row's `q`.
pub fn frames(model: &Model, rows: &[Sample]) -> Vec<Frame> {
    let xy = |p: [f64; 3]| Vec2::new(p[0], p[1]);
    rows.iter()
        .map(|r| {
            let d = model.drawing(&Vec6::from_column_slice(&r.q));
            let end_effector = xy(d.end_effectors[0]);
            Frame {
                t: r.t,
                corners: corners(&d),
                joints: std::array::from_fn(|k| xy(d.joints[k])),
                end_effector,
                desired: end_effector - Vec2::new(r.e[0], r.e[1]),
                thrust: std::array::from_fn(|k| r.v[k]),
                force: Vec2::new(r.force[0], r.force[1]),
            }
        })
        .collect()
}

/// An axis-aligned box `(min, max)` around everything drawn over the run, flames and arrows
/// included, with a margin of `pad` `[m]`; non-finite points are left out.
pub fn bounds(frames: &[Frame], nozzles: &[Nozzle; 8], pad: f64) -> (Vec2, Vec2) {
    let mut lo = Vec2::repeat(f64::INFINITY);
    let mut hi = Vec2::repeat(f64::NEG_INFINITY);
    let mut add = |p: Vec2| {
        if p.iter().all(|v| v.is_finite()) {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
    };
    for f in frames {
        f.corners.iter().chain(&f.joints).for_each(|&p| add(p));
        add(f.end_effector);
        add(f.desired);
        add(f.arrow().1);
        (0..8).for_each(|k| add(f.flame(k, nozzles).1));
    }
    if !lo.x.is_finite() {
        return (Vec2::repeat(-1.0), Vec2::repeat(1.0));
    }
    (lo - Vec2::repeat(pad), hi + Vec2::repeat(pad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacemanip_model::Params;

    /// The nozzles read off the drawing are the thrusters of `B_spacecraft` (25): a thruster
    /// at corner `r` pushing along `f` gives the torque `r × f` of its column's sign, and its
    /// flame `−f` points out of the body. Of the two corners a column's torque sign allows,
    /// only one has an outward flame, so they go round the body counter-clockwise, two per
    /// corner:
    ///
    /// | thruster | f      | τ   | corner | flame |
    /// |----------|--------|-----|--------|-------|
    /// | 1        | (−1,0) | +ω  | (+,+)  | +x    |
    /// | 2        | (0,−1) | −ω  | (+,+)  | +y    |
    /// | 3        | (0,−1) | +ω  | (−,+)  | +y    |
    /// | 4        | (+1,0) | −ω  | (−,+)  | −x    |
    /// | 5        | (+1,0) | +ω  | (−,−)  | −x    |
    /// | 6        | (0,+1) | −ω  | (−,−)  | −y    |
    /// | 7        | (0,+1) | +ω  | (+,−)  | −y    |
    /// | 8        | (−1,0) | −ω  | (+,−)  | +x    |
    #[test]
    fn thruster_corners_match_the_torque_signs_and_flames_point_outwards() {
        let model = Model::new(Params::default()).unwrap();
        let b = model.thruster_matrix();
        let p = model.points(&Vec6::zeros());
        let nozzles = nozzles(&model);
        let corners: Vec<usize> = nozzles.iter().map(|n| n.corner).collect();
        assert_eq!(corners, [0, 0, 1, 1, 2, 2, 3, 3]);
        for (k, n) in nozzles.iter().enumerate() {
            let r = p.corners[n.corner] - p.center;
            let f = Vec2::new(b[(0, k)], b[(1, k)]);
            let torque = r.x * f.y - r.y * f.x;
            assert!(
                torque * b[(2, k)] > 0.0,
                "thruster {}: torque {torque}",
                k + 1
            );
            let flame = Vec2::new(n.flame[0], n.flame[1]);
            assert!(
                flame.dot(&r) > 0.0,
                "thruster {} flame points inwards",
                k + 1
            );
            assert!((flame + f.normalize()).norm() < 1e-12);
        }
    }

    /// A frame's points are the model's, bit for bit, at any configuration, and the desired
    /// end-effector position is `f_xy(q) − e_xy`.
    #[test]
    fn frames_are_the_models_points() {
        let model = Model::new(Params::default()).unwrap();
        for (k, theta) in [0.0, 0.7, -2.9, 3.1].into_iter().enumerate() {
            let q = Vec6::new(0.3 * k as f64, -0.2, theta, 0.4, -1.1, 0.25);
            let row = Sample {
                t: 0.0,
                q: q.as_slice().to_vec(),
                qd: vec![0.0; 6],
                e: vec![0.125, -0.25, 0.5, 0.0, 0.0, 0.0],
                e_norm: 0.0,
                s_norm: 0.0,
                w: 0.0,
                v: vec![0.0; 11],
                v_cmd: vec![0.0; 11],
                force: vec![0.0; 2],
            };
            let f = &frames(&model, &[row])[0];
            let p = model.points(&q);
            assert_eq!(f.corners, p.corners, "θ = {theta}");
            assert_eq!(f.joints, p.joints, "θ = {theta}");
            assert_eq!(f.end_effector, p.end_effector, "θ = {theta}");
            let want = p.end_effector - Vec2::new(0.125, -0.25);
            assert_eq!(f.desired, want, "θ = {theta}");
        }
    }

    #[test]
    fn flames_rotate_with_the_body_and_scale_with_thrust() {
        let model = Model::new(Params::default()).unwrap();
        let nozzles = nozzles(&model);
        let theta = 0.7_f64;
        let mut v = [0.0; 11];
        v[0] = 0.8;
        let row = Sample {
            t: 0.0,
            q: vec![0.1, -0.2, theta, 0.3, 0.2, 0.1],
            qd: vec![0.0; 6],
            e: vec![0.0; 6],
            e_norm: 0.0,
            s_norm: 0.0,
            w: 0.0,
            v: v.to_vec(),
            v_cmd: v.to_vec(),
            force: vec![0.3, 0.5],
        };
        let f = &frames(&model, &[row])[0];
        let (base, tip) = f.flame(0, &nozzles);
        // Thruster 1 pushes along body −x: its flame points along body +x, rotated by θ.
        let expect = Vec2::new(theta.cos(), theta.sin()) * (0.8 * FLAME_M_PER_N);
        assert!((tip - base - expect).norm() < 1e-12);
        let (b2, t2) = f.flame(1, &nozzles);
        assert_eq!(b2, t2, "zero thrust: no flame");
        assert_eq!(f.end_effector, model.points(&row_q()).end_effector);
    }

    /// A flame off the body axes turns with the body: its tip is the base plus the body
    /// rotation of its direction, scaled by the thrust.
    #[test]
    fn an_oblique_flame_turns_with_the_body() {
        let model = Model::new(Params::default()).unwrap();
        let theta = 0.4_f64;
        let mut v = vec![0.0; 11];
        v[2] = 0.5;
        let row = Sample {
            t: 0.0,
            q: vec![0.0, 0.0, theta, 0.0, 0.0, 0.0],
            qd: vec![0.0; 6],
            e: vec![0.0; 6],
            e_norm: 0.0,
            s_norm: 0.0,
            w: 0.0,
            v: v.clone(),
            v_cmd: v,
            force: vec![0.0; 2],
        };
        let f = &frames(&model, &[row])[0];
        let mut nozzles = nozzles(&model);
        nozzles[2].flame = [0.6, 0.8];
        let (base, tip) = f.flame(2, &nozzles);
        assert_eq!(base, f.corners[nozzles[2].corner]);
        let (s, c) = theta.sin_cos();
        let turned = Vec2::new(c * 0.6 - s * 0.8, s * 0.6 + c * 0.8);
        assert!((tip - base - turned * (0.5 * FLAME_M_PER_N)).norm() < 1e-12);
    }

    fn row_q() -> Vec6 {
        Vec6::new(0.1, -0.2, 0.7, 0.3, 0.2, 0.1)
    }
}

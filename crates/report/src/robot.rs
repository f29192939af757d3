//! The robot as the report and the animation draw it: per recorded row, the world-frame
//! points of [`Model::points`], the desired end-effector position, the thrusters' flames and
//! the end-effector force.

use spacemanip_model::{Model, Vec2};

use crate::track::Sample;

/// Flame length per unit thrust `[m/N]`.
pub const FLAME_M_PER_N: f64 = 0.25;
/// Force arrow length per unit force `[m/N]`.
pub const ARROW_M_PER_N: f64 = 0.5;

/// Where thruster `k` sits: index into [`spacemanip_model::Points::corners`]
/// (`(+,+)`, `(−,+)`, `(−,−)`, `(+,−)` in the body frame).
///
/// Read off the columns `(f_x, f_y, τ)` of `B_spacecraft` (25): a thruster at corner `r`
/// pushing along `f` gives the torque `r × f`, whose sign must be that of `τ`, and its
/// flame `−f` must point out of the body (`−f · r > 0`). Of the two corners a column's torque
/// sign allows, only one has an outward flame:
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
///
/// So the thrusters go round the body counter-clockwise, two per corner (checked against
/// [`Model::thruster_matrix`] by a unit test).
pub const THRUSTER_CORNER: [usize; 8] = [0, 0, 1, 1, 2, 2, 3, 3];

/// Body-frame unit direction of each thruster's flame: minus its force direction, columns
/// 1–2 of [`Model::thruster_matrix`].
pub fn flame_directions(model: &Model) -> [[f64; 2]; 8] {
    let b = model.thruster_matrix();
    std::array::from_fn(|k| {
        let (x, y) = (-b[(0, k)], -b[(1, k)]);
        let n = x.hypot(y);
        [x / n, y / n]
    })
}

/// The robot at one recorded instant, world frame `[m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time `[s]`.
    pub t: f64,
    /// Spacecraft corners, as [`spacemanip_model::Points::corners`].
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
    pub fn flame(&self, k: usize, dirs: &[[f64; 2]; 8]) -> (Vec2, Vec2) {
        let (ex, ey) = self.body_axes();
        let base = self.corners[THRUSTER_CORNER[k]];
        let d = ex * dirs[k][0] + ey * dirs[k][1];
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

/// The frames of a recorded run.
pub fn frames(model: &Model, rows: &[Sample]) -> Vec<Frame> {
    rows.iter()
        .map(|r| {
            let p = model.points(&spacemanip_model::Vec6::from_column_slice(&r.q));
            Frame {
                t: r.t,
                corners: p.corners,
                joints: p.joints,
                end_effector: p.end_effector,
                desired: p.end_effector - Vec2::new(r.e[0], r.e[1]),
                thrust: std::array::from_fn(|k| r.v[k]),
                force: Vec2::new(r.force[0], r.force[1]),
            }
        })
        .collect()
}

/// An axis-aligned box `(min, max)` around everything drawn over the run, flames and arrows
/// included, with a margin of `pad` `[m]`; non-finite points are left out.
pub fn bounds(frames: &[Frame], dirs: &[[f64; 2]; 8], pad: f64) -> (Vec2, Vec2) {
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
        (0..8).for_each(|k| add(f.flame(k, dirs).1));
    }
    if !lo.x.is_finite() {
        return (Vec2::repeat(-1.0), Vec2::repeat(1.0));
    }
    (lo - Vec2::repeat(pad), hi + Vec2::repeat(pad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacemanip_model::{Params, Vec6};

    #[test]
    fn thruster_corners_match_the_torque_signs_and_flames_point_outwards() {
        let model = Model::new(Params::default()).unwrap();
        let b = model.thruster_matrix();
        let p = model.points(&Vec6::zeros());
        let dirs = flame_directions(&model);
        for k in 0..8 {
            let r = p.corners[THRUSTER_CORNER[k]] - p.center;
            let f = Vec2::new(b[(0, k)], b[(1, k)]);
            let torque = r.x * f.y - r.y * f.x;
            assert!(
                torque * b[(2, k)] > 0.0,
                "thruster {}: torque {torque}",
                k + 1
            );
            let flame = Vec2::new(dirs[k][0], dirs[k][1]);
            assert!(
                flame.dot(&r) > 0.0,
                "thruster {} flame points inwards",
                k + 1
            );
            assert!((flame + f.normalize()).norm() < 1e-12);
        }
    }

    #[test]
    fn flames_rotate_with_the_body_and_scale_with_thrust() {
        let model = Model::new(Params::default()).unwrap();
        let dirs = flame_directions(&model);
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
        let (base, tip) = f.flame(0, &dirs);
        // Thruster 1 pushes along body −x: its flame points along body +x, rotated by θ.
        let expect = Vec2::new(theta.cos(), theta.sin()) * (0.8 * FLAME_M_PER_N);
        assert!((tip - base - expect).norm() < 1e-12);
        let (b2, t2) = f.flame(1, &dirs);
        assert_eq!(b2, t2, "zero thrust: no flame");
        assert_eq!(f.end_effector, model.points(&row_q()).end_effector);
    }

    fn row_q() -> Vec6 {
        Vec6::new(0.1, -0.2, 0.7, 0.3, 0.2, 0.1)
    }
}

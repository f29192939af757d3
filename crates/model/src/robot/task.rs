//! The extended task's rows at one evaluation: position, orientation (SO(3)), planar angle
//! and joint blocks (the module documentation of [`super`] derives each).

use nalgebra::{DVector, Dyn, Vector3};

use super::{Robot, RobotWorkspace};
use crate::plant::TaskReference;
use crate::so3;

/// A task block resolved against the model: where its rows go and what it reads.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Block {
    pub(super) offset: usize,
    pub(super) kind: BlockKind,
}

/// What a block reads and how its rows are formed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum BlockKind {
    /// `dim` position rows of a frame (2 or 3).
    Position { frame: usize, dim: usize },
    /// 3-D orientation of a frame.
    Orientation { frame: usize },
    /// The angle about `z` of a frame (planar).
    Angle { frame: usize },
    /// A joint coordinate.
    Joint { idx_q: usize, idx_v: usize },
}

impl Robot {
    /// The task's rows at one evaluation (the module documentation of [`super`]): `p`, `e`,
    /// `ė`, `J`, `J̇ v`, `a_d` and the time rates into `ws`, from the frames the kinematics
    /// left in it.
    pub(super) fn evaluate_task(
        &self,
        ws: &mut RobotWorkspace,
        q: &[f64],
        v: &DVector<f64>,
        r: &TaskReference<Dyn>,
    ) {
        // Columns of the frames' Jacobians (6 rows) and of the task's (`rows` rows), with
        // the velocity's entries: the matrices are column-major.
        let rows = ws.jacobian.nrows();
        let v = v.as_slice();
        for b in &self.blocks {
            let o = b.offset;
            match b.kind {
                BlockKind::Position { frame, dim } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let mut jv = [0.0; 3];
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        dst[o..o + dim].copy_from_slice(&src[..dim]);
                        for (j, &s) in jv.iter_mut().zip(&src[..dim]) {
                            *j += s * vc;
                        }
                    }
                    for k in 0..dim {
                        ws.p[o + k] = pl.translation[k];
                        ws.e[o + k] = pl.translation[k] - r.p[o + k];
                        ws.e_dot[o + k] = jv[k] - r.p_dot[o + k];
                        ws.bias[o + k] = jdv.linear[k];
                        ws.pdd[o + k] = r.p_ddot[o + k];
                        ws.e_t[o + k] = -r.p_dot[o + k];
                        ws.e_dot_t[o + k] = -r.p_ddot[o + k];
                    }
                }
                BlockKind::Angle { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let phi = pl.rotation[(1, 0)].atan2(pl.rotation[(0, 0)]);
                    let e = wrap_angle(phi - r.p[o]);
                    ws.p[o] = phi;
                    ws.e[o] = e;
                    let mut w = 0.0;
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        dst[o] = src[5];
                        w += src[5] * vc;
                    }
                    ws.e_dot[o] = w - r.p_dot[o];
                    ws.bias[o] = jdv.angular[2];
                    ws.pdd[o] = r.p_ddot[o];
                    ws.e_t[o] = -r.p_dot[o];
                    ws.e_dot_t[o] = -r.p_ddot[o];
                }
                BlockKind::Orientation { frame } => {
                    let fe = &ws.frames[self.slot(frame)];
                    let (pl, jdv) = (fe.placement, fe.jdot_v);
                    let rot = pl.rotation;
                    let phi_d = Vector3::new(r.p[o], r.p[o + 1], r.p[o + 2]);
                    let w_d = Vector3::new(r.p_dot[o], r.p_dot[o + 1], r.p_dot[o + 2]);
                    let wd_d = Vector3::new(r.p_ddot[o], r.p_ddot[o + 1], r.p_ddot[o + 2]);
                    let r_d = so3::exp(&phi_d);
                    let e = so3::log_matrix(&(r_d.matrix().transpose() * rot));
                    let a = so3::right_jacobian_inv(&e);
                    let rt = rot.transpose();
                    let art = a * rt;
                    let mut w = Vector3::zeros();
                    let columns = (fe.jacobian.as_slice().chunks_exact(6))
                        .zip(ws.jacobian.as_mut_slice().chunks_exact_mut(rows));
                    for ((src, dst), &vc) in columns.zip(v) {
                        let col = art * Vector3::new(src[3], src[4], src[5]);
                        for k in 0..3 {
                            dst[o + k] = col[k];
                            w[k] += src[3 + k] * vc;
                        }
                    }
                    let rel = w - w_d;
                    let e_dot = art * rel;
                    let a_dot = so3::right_jacobian_inv_rate(&e, &e_dot);
                    let bias = art * jdv.angular;
                    let pdd = art * (wd_d - w.cross(&w_d)) - a_dot * (rt * rel);
                    // At fixed q and v: ∂e/∂t = −A Rᵀ ω_d, ∂ė/∂t = (∂A/∂e · ∂e/∂t) Rᵀ(ω − ω_d)
                    // − A Rᵀ ω̇_d.
                    let e_t = -(art * w_d);
                    let e_dot_t = so3::right_jacobian_inv_rate(&e, &e_t) * (rt * rel) - art * wd_d;
                    let p_now = so3::log_matrix(&rot);
                    for k in 0..3 {
                        ws.p[o + k] = p_now[k];
                        ws.e[o + k] = e[k];
                        ws.e_dot[o + k] = e_dot[k];
                        ws.bias[o + k] = bias[k];
                        ws.pdd[o + k] = pdd[k];
                        ws.e_t[o + k] = e_t[k];
                        ws.e_dot_t[o + k] = e_dot_t[k];
                    }
                }
                BlockKind::Joint { idx_q, idx_v } => {
                    ws.p[o] = q[idx_q];
                    ws.e[o] = q[idx_q] - r.p[o];
                    for (c, dst) in ws
                        .jacobian
                        .as_mut_slice()
                        .chunks_exact_mut(rows)
                        .enumerate()
                    {
                        dst[o] = if c == idx_v { 1.0 } else { 0.0 };
                    }
                    ws.e_dot[o] = v[idx_v] - r.p_dot[o];
                    ws.bias[o] = 0.0;
                    ws.pdd[o] = r.p_ddot[o];
                    ws.e_t[o] = -r.p_dot[o];
                    ws.e_dot_t[o] = -r.p_ddot[o];
                }
            }
        }
    }
}

/// `x` wrapped to `(−π, π]`, unchanged (to the bit) when it is already there.
pub(super) fn wrap_angle(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if -PI < x && x <= PI {
        return x;
    }
    let y = x - TAU * (x / TAU).round();
    if y <= -PI {
        y + TAU
    } else if y > PI {
        y - TAU
    } else {
        y
    }
}

//! Reuse of the controller on a different robot: a fixed-base planar two-link arm
//! (N = 2 task coordinates = the end-effector position, M = 2 joint torques), tracking a
//! circle under a constant unknown tip force and a 5 % error in its Jacobian estimate.
//!
//! Nothing of the space-manipulator model is compiled: the plant below supplies the law's
//! [`ControlInput`] in forty lines, and the same [`Tsm`] law drives it through the
//! [`Controller`] trait; the allocation (9) is the general one ([`Command::inputs`]).
//!
//! `cargo run --release -p spacemanip-control --example two_link_arm`

use nalgebra::{Matrix2, Vector2};
use spacemanip_control::{Command, ControlInput, Controller, Gains, Tsm};

/// Two unit-mass links of length 0.5 m, point masses at the tips, no gravity.
struct TwoLinkArm {
    l: [f64; 2],
    m: [f64; 2],
    /// Constant tip force `[N]`, unknown to the controller.
    tip_force: Vector2<f64>,
}

/// `(q, q̇)` `[rad, rad/s]`.
type State = (Vector2<f64>, Vector2<f64>);

impl TwoLinkArm {
    fn tip(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let (a, b) = (q[0], q[0] + q[1]);
        Vector2::new(
            self.l[0] * a.cos() + self.l[1] * b.cos(),
            self.l[0] * a.sin() + self.l[1] * b.sin(),
        )
    }

    fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let (a, b) = (q[0], q[0] + q[1]);
        Matrix2::new(
            -self.l[0] * a.sin() - self.l[1] * b.sin(),
            -self.l[1] * b.sin(),
            self.l[0] * a.cos() + self.l[1] * b.cos(),
            self.l[1] * b.cos(),
        )
    }

    /// `M(q)` and `C(q, q̇) q̇` of the point-mass arm.
    fn dynamics(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> (Matrix2<f64>, Vector2<f64>) {
        let [l1, l2] = self.l;
        let [m1, m2] = self.m;
        let c2 = q[1].cos();
        let s2 = q[1].sin();
        let m11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2;
        let m12 = m2 * l2 * l2 + m2 * l1 * l2 * c2;
        let mass = Matrix2::new(m11, m12, m12, m2 * l2 * l2);
        let h = m2 * l1 * l2 * s2;
        let c_qd = Vector2::new(
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        );
        (mass, c_qd)
    }
}

/// The desired tip path: a circle of radius 0.1 m, period 10 s.
fn desired(t: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
    let w = 2.0 * std::f64::consts::PI / 10.0;
    let (s, c) = (w * t).sin_cos();
    let r = 0.1;
    (
        Vector2::new(0.6 + r * c, 0.3 + r * s),
        Vector2::new(-r * w * s, r * w * c),
        Vector2::new(-r * w * w * c, -r * w * w * s),
    )
}

/// What the law is told at `(t, q, q̇)`: the true task error and its rate, the 5 % wrong
/// Jacobian estimate, no model of the dynamics (the TSM law needs none).
struct Told {
    e: Vector2<f64>,
    e_dot: Vector2<f64>,
    pdd_d: Vector2<f64>,
    j_hat: Matrix2<f64>,
    qd_norm_sq: f64,
    j_norm: f64,
}

impl Told {
    fn new(arm: &TwoLinkArm, t: f64, (q, qd): &State) -> Self {
        let (p_d, pd_d, pdd_d) = desired(t);
        let j = arm.jacobian(q);
        Self {
            e: arm.tip(q) - p_d,
            e_dot: j * qd - pd_d,
            pdd_d,
            // The controller's kinematic model is 5 % off.
            j_hat: j * 1.05,
            qd_norm_sq: qd.norm_squared(),
            j_norm: j.norm(),
        }
    }

    fn input<'a>(
        &'a self,
        zero: &'a Vector2<f64>,
        no_model: &'a Matrix2<f64>,
    ) -> ControlInput<'a, nalgebra::U2> {
        ControlInput {
            e: &self.e,
            e_dot: &self.e_dot,
            pdd_d: &self.pdd_d,
            bias: zero,
            v_norm_sq: self.qd_norm_sq,
            disturbance_gain: self.j_norm,
            j_hat: &self.j_hat,
            mass: no_model,
            nle: zero,
            bound_rate: None,
        }
    }
}

fn main() {
    let arm = TwoLinkArm {
        l: [0.5, 0.5],
        m: [1.0, 1.0],
        tip_force: Vector2::new(0.2, -0.1),
    };
    // The paper's structure with gains for this smaller plant.
    let law = Tsm::new(Gains {
        eps: 0.05,
        c_prime: 1.5,
        ..Gains::paper()
    })
    .expect("valid gains");
    // About 5 cm from the start of the circle.
    let mut q = Vector2::new(-0.25, 1.35);
    let mut qd = Vector2::zeros();
    let (zero, no_model) = (Vector2::zeros(), Matrix2::zeros());
    let told = Told::new(&arm, 0.0, &(q, qd));
    let start = law.start(&told.input(&zero, &no_model));
    let mut z = Vector2::zeros();
    let e0 = told.e.norm();

    // Semi-implicit Euler on (q, q̇, z), the law evaluated every step.
    let dt = 2e-5;
    let steps = (15.0 / dt) as usize;
    let mut e_norm = e0;
    // The joint torques act directly: B̂ = I.
    let b_hat = Matrix2::identity();
    for k in 0..steps {
        let t = k as f64 * dt;
        let told = Told::new(&arm, t, &(q, qd));
        let command: Command<nalgebra::U2> = law
            .control(&start, &z, &told.input(&zero, &no_model))
            .expect("finite inputs");
        let v = command.inputs(&b_hat).expect("B̂ = I has full rank");
        let (mass, c_qd) = arm.dynamics(&q, &qd);
        let tau = v + arm.jacobian(&q).transpose() * arm.tip_force;
        let qdd = mass
            .lu()
            .solve(&(tau - c_qd))
            .expect("M is positive definite");
        qd += qdd * dt;
        q += qd * dt;
        z += command.z_dot * dt;
        e_norm = Told::new(&arm, t + dt, &(q, qd)).e.norm();
        if k % (steps / 5) == 0 {
            println!(
                "t = {:>5.2} s   ||e|| = {:.3e} m   ||s|| = {:.3e}",
                t,
                e_norm,
                command.s.norm()
            );
        }
    }
    println!("t = 15.00 s   ||e|| = {e_norm:.3e} m (from {e0:.3e} m)");
    assert!(
        e_norm < 1e-3 * e0,
        "the TSM law did not converge on the two-link arm"
    );
}

//! A URDF robot under the closed loop's `Plant` interface, against independent references:
//! the paper's robot through its URDF equals the closed form (`M`, `C v`, the task, `J`,
//! `J̇v`, `B`, the disturbance map); on a 3-D free-flyer, the task error's rate, its
//! Jacobian, the split of `ë` and the time rates against finite differences along moving
//! states and references; the actuation and disturbance maps by virtual work.

use nalgebra::{DVector, Dyn, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use spacemanip_model::multibody::{self, Data, Model as Multibody, RootJoint};
use spacemanip_model::robot::{
    Motor, Robot, RobotError, RobotSpec, RobotWorkspace, TaskCoordinate, Thruster,
};
use spacemanip_model::{Model, Params, Plant, TaskReference, ThrusterMode, Vec6, Vec11, so3};

fn urdf(name: &str) -> String {
    format!("{}/tests/data/robots/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The paper's eight thrusters (25): body-frame directions and torques `±w`, at the corners
/// `(±w, ±w)` of the spacecraft, two per corner counter-clockwise from `(+, +)`.
fn paper_thrusters() -> Vec<Thruster> {
    let w = 0.2;
    let spec = [
        ((-1.0, 0.0), (w, w)),
        ((0.0, -1.0), (w, w)),
        ((0.0, -1.0), (-w, w)),
        ((1.0, 0.0), (-w, w)),
        ((1.0, 0.0), (-w, -w)),
        ((0.0, 1.0), (-w, -w)),
        ((0.0, 1.0), (w, -w)),
        ((-1.0, 0.0), (w, -w)),
    ];
    spec.iter()
        .enumerate()
        .map(|(k, &((dx, dy), (x, y)))| Thruster {
            name: format!("v{}", k + 1),
            position: [x, y, 0.0],
            direction: [dx, dy, 0.0],
            max_force: None,
        })
        .collect()
}

fn paper_robot() -> Robot {
    let model =
        Multibody::from_urdf_file(urdf("paper_planar.urdf").as_ref(), RootJoint::Planar).unwrap();
    Robot::new(RobotSpec {
        model,
        thrusters: paper_thrusters(),
        thruster_mode: ThrusterMode::ClipAndDouble,
        motors: None,
        task: vec![
            TaskCoordinate::Position { frame: "ee".into() },
            TaskCoordinate::Orientation { frame: "ee".into() },
            TaskCoordinate::BasePose,
        ],
        disturbance_frame: "ee".into(),
        controller_model: None,
    })
    .unwrap()
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * scale, "{what}[{k}]: {x} vs {y}");
    }
    assert_eq!(a.len(), b.len(), "{what}: lengths");
}

#[test]
fn the_papers_robot_through_its_urdf_equals_the_closed_form() {
    let robot = paper_robot();
    let paper = Model::new(Params::default()).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let mut ws = robot.workspace();
    for _ in 0..32 {
        let q6 = Vec6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let v6 = Vec6::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let dy = paper.evaluate(&q6, &v6);
        // A reference near the current task value (angles within ±π of it).
        let p_d = dy.p + Vec6::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let reference = TaskReference::<Dyn> {
            p: DVector::from_column_slice(p_d.as_slice()),
            p_dot: DVector::from_fn(6, |_, _| rng.random_range(-0.1..0.1)),
            p_ddot: DVector::from_fn(6, |_, _| rng.random_range(-0.1..0.1)),
        };
        let (q, v) = (
            DVector::from_column_slice(q6.as_slice()),
            DVector::from_column_slice(v6.as_slice()),
        );
        robot.evaluate(&q, &v, &reference, &mut ws);
        close(
            robot.mass_matrix(&ws).as_slice(),
            dy.M.as_slice(),
            1e-12,
            "M",
        );
        close(robot.nle(&ws).as_slice(), dy.c_qd.as_slice(), 1e-12, "C v");
        let task = robot.task(&ws);
        close(task.jacobian.as_slice(), dy.J.as_slice(), 1e-12, "J");
        close(task.bias.as_slice(), dy.jdot_qd.as_slice(), 1e-12, "J̇v");
        let e_paper = dy.p - p_d;
        close(task.e.as_slice(), e_paper.as_slice(), 1e-12, "e");
        let edot_paper = dy.J * v6 - Vec6::from_column_slice(reference.p_dot.as_slice());
        close(task.e_dot.as_slice(), edot_paper.as_slice(), 1e-12, "ė");
        // e = p(q) − p_d(t): its partial time rates are −ṗ_d and −p̈_d.
        let (e_t, e_dot_t) = task.time_rates.expect("a robot's task has time rates");
        close(e_t.as_slice(), (-&reference.p_dot).as_slice(), 0.0, "∂e/∂t");
        close(
            e_dot_t.as_slice(),
            (-&reference.p_ddot).as_slice(),
            0.0,
            "∂ė/∂t",
        );
        // Position-like coordinates: the reference acceleration is the trajectory's own.
        close(
            task.reference_acceleration.unwrap().as_slice(),
            reference.p_ddot.as_slice(),
            0.0,
            "a_d",
        );
        let b = robot.actuation_matrix(&ws);
        close(
            b.as_slice(),
            paper.control_matrix(&q6).as_slice(),
            1e-12,
            "B",
        );
        let f = [0.3, -0.7, 0.0];
        let d = robot.disturbance(&ws, &f);
        let d_paper = dy.disturbance(&nalgebra::Vector2::new(0.3, -0.7));
        close(d.as_slice(), d_paper.as_slice(), 1e-12, "d");
        let je = dy.J.fixed_rows::<2>(0);
        let gain = (je * je.transpose()).symmetric_eigenvalues().max().sqrt();
        assert!((robot.disturbance_gain(&ws) - gain).abs() < 1e-12 * gain);
        // The actuators: the paper's clip-and-double.
        let u = DVector::from_fn(11, |_, _| rng.random_range(-1.0..1.0));
        let u11 = Vec11::from_column_slice(u.as_slice());
        close(
            robot.apply_actuators(&u).as_slice(),
            paper.apply_actuators(&u11).as_slice(),
            0.0,
            "applied",
        );
    }
    assert_eq!(robot.input_names()[8..], ["joint1", "joint2", "joint3"]);
}

/// The free-flyer with a 3-joint arm: task base pose (6) + end-effector position (3).
fn freeflyer(task: Vec<TaskCoordinate>) -> Robot {
    let model =
        Multibody::from_urdf_file(urdf("freeflyer_arm3.urdf").as_ref(), RootJoint::FreeFlyer)
            .unwrap();
    // Twelve thrusters: a pair of opposite pushes along each axis at two corners.
    let mut thrusters = Vec::new();
    for (k, (pos, dir)) in [
        ([0.3, 0.3, 0.0], [1.0, 0.0, 0.0]),
        ([0.3, 0.3, 0.0], [-1.0, 0.0, 0.0]),
        ([-0.3, -0.3, 0.0], [0.0, 1.0, 0.0]),
        ([-0.3, -0.3, 0.0], [0.0, -1.0, 0.0]),
        ([0.3, 0.0, 0.3], [0.0, 0.0, 1.0]),
        ([0.3, 0.0, 0.3], [0.0, 0.0, -1.0]),
    ]
    .into_iter()
    .enumerate()
    {
        thrusters.push(Thruster {
            name: format!("t{k}"),
            position: pos,
            direction: dir,
            max_force: None,
        });
    }
    Robot::new(RobotSpec {
        model,
        thrusters,
        thruster_mode: ThrusterMode::Bidirectional,
        motors: None,
        task,
        disturbance_frame: "ee".into(),
        controller_model: None,
    })
    .unwrap()
}

/// A state and a moving reference: positions linear, rotations about a fixed axis with a
/// quadratic angle, so that `ω̇_d ≠ 0`.
struct Motion3 {
    q: DVector<f64>,
    v: DVector<f64>,
    a: DVector<f64>,
    p0: DVector<f64>,
    p_dot: DVector<f64>,
    p_ddot: DVector<f64>,
}

fn reference_at(robot: &Robot, m: &Motion3, t: f64) -> TaskReference<Dyn> {
    let n = m.p0.len();
    let mut r = TaskReference::<Dyn> {
        p: DVector::zeros(n),
        p_dot: DVector::zeros(n),
        p_ddot: DVector::zeros(n),
    };
    let root = robot.model().root();
    for (c, (o, d)) in robot.task_coordinates().iter().zip(robot.task_layout()) {
        let rot = c.rotation_block(root).map(|k| o + k);
        for k in o..o + d {
            if rot.is_some_and(|r| (r..r + 3).contains(&k)) {
                continue;
            }
            r.p[k] = m.p0[k] + m.p_dot[k] * t + 0.5 * m.p_ddot[k] * t * t;
            r.p_dot[k] = m.p_dot[k] + m.p_ddot[k] * t;
            r.p_ddot[k] = m.p_ddot[k];
        }
        if let Some(o) = rot {
            // R_d(t) = exp(θ(t) a) R_0, θ = c1 t + c2 t²/2, a = p_dot/|p_dot|, c2 = |p_ddot|.
            let axis = Vector3::new(m.p_dot[o], m.p_dot[o + 1], m.p_dot[o + 2]);
            let (c1, c2) = (axis.norm(), m.p_ddot[o].abs());
            let a = axis / c1;
            let r0 = so3::exp(&Vector3::new(m.p0[o], m.p0[o + 1], m.p0[o + 2]));
            let theta = c1 * t + 0.5 * c2 * t * t;
            let phi = so3::log(&(Rotation3::new(a * theta) * r0));
            for k in 0..3 {
                r.p[o + k] = phi[k];
                r.p_dot[o + k] = a[k] * (c1 + c2 * t);
                r.p_ddot[o + k] = a[k] * c2;
            }
        }
    }
    r
}

/// `(e, ė)` at time `t` along `q(t) = q ⊕ (v t + a t²/2)`, `v(t) = v + a t`.
fn error_at(robot: &Robot, m: &Motion3, t: f64) -> (DVector<f64>, DVector<f64>) {
    let delta = &m.v * t + &m.a * (0.5 * t * t);
    let q = robot.retract(&m.q, &delta);
    let v = &m.v + &m.a * t;
    let mut ws = robot.workspace();
    robot.evaluate(&q, &v, &reference_at(robot, m, t), &mut ws);
    let task = robot.task(&ws);
    (task.e.clone(), task.e_dot.clone())
}

fn motion(robot: &Robot, seed: u64) -> Motion3 {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let nv = robot.model().nv();
    let mut q = robot.model().neutral();
    for k in 0..3 {
        q[k] = rng.random_range(-0.5..0.5);
    }
    let rot = nalgebra::UnitQuaternion::from_rotation_matrix(&Rotation3::new(Vector3::new(
        0.3, -0.2, 0.4,
    )))
    .coords;
    q.as_mut_slice()[3..7].copy_from_slice(rot.as_slice());
    for k in 7..robot.model().nq() {
        q[k] = rng.random_range(-1.0..1.0);
    }
    let mut ws = robot.workspace();
    let zero = TaskReference::<Dyn> {
        p: DVector::zeros(nv),
        p_dot: DVector::zeros(nv),
        p_ddot: DVector::zeros(nv),
    };
    robot.evaluate(&q, &DVector::zeros(nv), &zero, &mut ws);
    // A reference off the current pose by tenths (the orientation error well below π).
    let mut p0 = robot.task(&ws).p.clone();
    for k in 0..nv {
        p0[k] += rng.random_range(-0.2..0.2);
    }
    Motion3 {
        v: DVector::from_fn(nv, |_, _| rng.random_range(-0.6..0.6)),
        a: DVector::from_fn(nv, |_, _| rng.random_range(-0.6..0.6)),
        p_dot: DVector::from_fn(nv, |_, _| rng.random_range(-0.3..0.3)),
        p_ddot: DVector::from_fn(nv, |_, _| rng.random_range(0.05..0.3)),
        q,
        p0,
    }
}

#[test]
fn orientation_and_position_errors_have_exact_rates_jacobians_and_accelerations() {
    for task in [
        vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position { frame: "ee".into() },
        ],
        vec![
            TaskCoordinate::Orientation { frame: "ee".into() },
            TaskCoordinate::Position { frame: "ee".into() },
            TaskCoordinate::Joint {
                joint: "elbow".into(),
            },
            TaskCoordinate::Joint {
                joint: "shoulder_yaw".into(),
            },
            TaskCoordinate::Joint {
                joint: "shoulder_pitch".into(),
            },
        ],
    ] {
        let labels: Vec<String> = task.iter().map(TaskCoordinate::label).collect();
        let robot = freeflyer(task);
        for seed in 0..4 {
            let m = motion(&robot, seed);
            let h = 1e-5;
            let mut ws = robot.workspace();
            robot.evaluate(&m.q, &m.v, &reference_at(&robot, &m, 0.0), &mut ws);
            let task = robot.task(&ws);
            // ė = d/dt e along the motion and the moving reference.
            let (e_p, edot_p) = error_at(&robot, &m, h);
            let (e_m, edot_m) = error_at(&robot, &m, -h);
            let fd = (&e_p - &e_m) / (2.0 * h);
            close(
                fd.as_slice(),
                task.e_dot.as_slice(),
                1e-7,
                &format!("ė {labels:?}"),
            );
            // ë = J v̇ + b − a_d.
            let fdd = (&edot_p - &edot_m) / (2.0 * h);
            let an = task.jacobian * &m.a + task.bias - task.reference_acceleration.unwrap();
            close(
                fdd.as_slice(),
                an.as_slice(),
                1e-6,
                &format!("ë {labels:?}"),
            );
            // J = ∂ė/∂v.
            let nv = m.v.len();
            for c in 0..nv {
                let mut vp = m.v.clone();
                vp[c] += h;
                let mut ws2 = robot.workspace();
                robot.evaluate(&m.q, &vp, &reference_at(&robot, &m, 0.0), &mut ws2);
                let col = (robot.task(&ws2).e_dot - task.e_dot) / h;
                close(
                    col.as_slice(),
                    task.jacobian.column(c).as_slice(),
                    1e-6,
                    "J",
                );
            }
            // ∂e/∂t, ∂ė/∂t at fixed (q, v).
            let at_t = |t: f64| {
                let mut w = robot.workspace();
                robot.evaluate(&m.q, &m.v, &reference_at(&robot, &m, t), &mut w);
                let k = robot.task(&w);
                (k.e.clone(), k.e_dot.clone())
            };
            let ((a, b), (c, d)) = (at_t(h), at_t(-h));
            let (e_t, edot_t) = task.time_rates.unwrap();
            close(
                ((a - c) / (2.0 * h)).as_slice(),
                e_t.as_slice(),
                1e-7,
                "∂e/∂t",
            );
            close(
                ((b - d) / (2.0 * h)).as_slice(),
                edot_t.as_slice(),
                1e-6,
                "∂ė/∂t",
            );
        }
    }
}

#[test]
fn thrusters_motors_and_the_disturbance_do_the_virtual_work_of_their_forces() {
    let robot = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let model = robot.model();
    let m = motion(&robot, 11);
    let mut ws = robot.workspace();
    robot.evaluate(&m.q, &m.v, &reference_at(&robot, &m, 0.0), &mut ws);
    let b = robot.actuation_matrix(&ws);
    // The world position of a body-fixed point of the root at q ⊕ v t.
    let point = |t: f64, r: &[f64; 3]| {
        let q = robot.retract(&m.q, &(&m.v * t));
        let mut data = Data::new(model);
        multibody::forward_kinematics(model, &mut data, q.as_slice());
        multibody::frame_placement(model, &data, model.root_frame()).act_point(&Vector3::from(*r))
    };
    let h = 1e-6;
    let root = {
        let mut data = Data::new(model);
        multibody::forward_kinematics(model, &mut data, m.q.as_slice());
        multibody::frame_placement(model, &data, model.root_frame())
    };
    for (k, t) in robot.thrusters().iter().enumerate() {
        let velocity = (point(h, &t.position) - point(-h, &t.position)) / (2.0 * h);
        let force = root.rotation * Vector3::from(t.direction);
        let power = force.dot(&velocity);
        let tau_v = b.column(k).dot(&m.v);
        assert!(
            (power - tau_v).abs() < 1e-7,
            "thruster {k}: {power} vs {tau_v}"
        );
    }
    let n_thr = robot.thrusters().len();
    for (j, motor) in robot.motors().iter().enumerate() {
        let idx = model.joint(&motor.joint).unwrap().idx_v;
        assert_eq!(b.column(n_thr + j).dot(&m.v), m.v[idx]);
    }
    // The force on the end-effector.
    let ee = model.frame_id("ee").unwrap();
    let ee_at = |t: f64| {
        let q = robot.retract(&m.q, &(&m.v * t));
        let mut data = Data::new(model);
        multibody::forward_kinematics(model, &mut data, q.as_slice());
        multibody::frame_placement(model, &data, ee).translation
    };
    let velocity = (ee_at(h) - ee_at(-h)) / (2.0 * h);
    let f = [0.4, -0.2, 0.9];
    let power = Vector3::from(f).dot(&velocity);
    assert!((robot.disturbance(&ws, &f).dot(&m.v) - power).abs() < 1e-7);
}

#[test]
fn the_chart_rate_makes_the_chart_follow_the_body_velocity() {
    let robot = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let m = motion(&robot, 3);
    let delta = DVector::from_fn(9, |i, _| 0.05 * ((i as f64) - 4.0));
    let rate = robot.chart_rate(&delta, &m.v);
    let h = 1e-6;
    // q_b ⊕ (δ + δ̇ h) and (q_b ⊕ δ) ⊕ v h agree to O(h²) (and O(|δ|⁴ h)).
    let a = robot.retract(&m.q, &(&delta + &rate * h));
    let b = robot.retract(&robot.retract(&m.q, &delta), &(&m.v * h));
    let mut diff = DVector::zeros(9);
    multibody::difference(
        robot.model(),
        b.as_slice(),
        a.as_slice(),
        diff.as_mut_slice(),
    );
    assert!(diff.norm() < 1e-4 * h * m.v.norm(), "{}", diff.norm());
}

#[test]
fn bad_robots_are_refused_with_the_element_and_the_value() {
    let model = || {
        Multibody::from_urdf_file(urdf("freeflyer_arm3.urdf").as_ref(), RootJoint::FreeFlyer)
            .unwrap()
    };
    let spec = |task: Vec<TaskCoordinate>, thrusters: Vec<Thruster>, mode| RobotSpec {
        model: model(),
        thrusters,
        thruster_mode: mode,
        motors: None,
        task,
        disturbance_frame: "ee".into(),
        controller_model: None,
    };
    let ok_task = || {
        vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position { frame: "ee".into() },
        ]
    };
    let t = |pos: [f64; 3], dir: [f64; 3]| Thruster {
        name: "x".into(),
        position: pos,
        direction: dir,
        max_force: None,
    };
    let err = |s: RobotSpec| Robot::new(s).unwrap_err().to_string();
    let e = err(spec(
        vec![TaskCoordinate::Position { frame: "ee".into() }],
        vec![],
        ThrusterMode::Bidirectional,
    ));
    assert!(
        e.contains("3 coordinates") && e.contains("nv = 9") && e.contains("position(ee) 3"),
        "{e}"
    );
    let e = err(spec(
        vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position {
                frame: "hand".into(),
            },
        ],
        vec![],
        ThrusterMode::Bidirectional,
    ));
    assert!(
        e.contains("unknown frame `hand`") && e.contains("ee"),
        "{e}"
    );
    let e = err(spec(
        ok_task(),
        vec![t([0.3, 0.0, 0.0], [1.0, 1.0, 0.0])],
        ThrusterMode::Bidirectional,
    ));
    assert!(
        e.contains("length 1.414") && e.contains("unit vector"),
        "{e}"
    );
    let e = err(spec(
        ok_task(),
        vec![t([0.3, 0.0, 0.0], [0.0, 0.0, 0.0])],
        ThrusterMode::Bidirectional,
    ));
    assert!(e.contains("length 0"), "{e}");
    let e = err(spec(
        ok_task(),
        vec![
            t([0.3, 0.1, 0.0], [1.0, 0.0, 0.0]),
            t([0.3, -0.1, 0.0], [-1.0, 0.0, 0.0]),
        ],
        ThrusterMode::ClipAndDouble,
    ));
    assert!(
        e.contains("thruster 0") && e.contains("no partner with the opposite wrench"),
        "{e}"
    );
    // Opposite forces on one line are partners.
    assert!(
        Robot::new(spec(
            ok_task(),
            vec![
                t([0.3, 0.1, 0.0], [1.0, 0.0, 0.0]),
                t([0.6, 0.1, 0.0], [-1.0, 0.0, 0.0])
            ],
            ThrusterMode::ClipAndDouble,
        ))
        .is_ok()
    );
    let mut s = spec(ok_task(), vec![], ThrusterMode::Bidirectional);
    s.motors = Some(vec![Motor {
        joint: "wrist".into(),
        max_effort: None,
    }]);
    let e = err(s);
    assert!(e.contains("joint `wrist`") && e.contains("elbow"), "{e}");
    // A planar robot's thrusters push in its plane.
    let planar =
        Multibody::from_urdf_file(urdf("paper_planar.urdf").as_ref(), RootJoint::Planar).unwrap();
    let e = Robot::new(RobotSpec {
        model: planar,
        thrusters: vec![t([0.2, 0.2, 0.0], [0.0, 0.0, 1.0])],
        thruster_mode: ThrusterMode::Bidirectional,
        motors: None,
        task: vec![
            TaskCoordinate::Position { frame: "ee".into() },
            TaskCoordinate::Orientation { frame: "ee".into() },
            TaskCoordinate::BasePose,
        ],
        disturbance_frame: "ee".into(),
        controller_model: None,
    })
    .unwrap_err();
    assert!(
        matches!(e, RobotError::BadThruster { .. }) && e.to_string().contains("x–y plane"),
        "{e}"
    );
}

/// `task_value` is the closed form's `p = f(q)` (21)–(22), angles unwrapped to `(−π, π]`;
/// the angle errors are wrapped to `(−π, π]` against a reference whole turns away.
#[test]
fn task_values_are_the_closed_form_and_angle_errors_wrap() {
    use std::f64::consts::{PI, TAU};
    let robot = paper_robot();
    let paper = Model::new(Params::default()).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(8);
    let mut ws = robot.workspace();
    for _ in 0..16 {
        let q6 = Vec6::from_fn(|_, _| rng.random_range(-4.0..4.0));
        let q = DVector::from_column_slice(q6.as_slice());
        let p = robot.task_value(q.as_slice());
        let fk = paper.forward_kinematics(&q6);
        for k in 0..6 {
            if k == 2 || k == 5 {
                assert!(-PI < p[k] && p[k] <= PI, "p[{k}] = {}", p[k]);
                let turns = (p[k] - fk[k]) / TAU;
                assert!((turns - turns.round()).abs() < 1e-12, "p[{k}]");
            } else {
                assert!(
                    (p[k] - fk[k]).abs() < 1e-12,
                    "p[{k}]: {} vs {}",
                    p[k],
                    fk[k]
                );
            }
        }
        // A reference off by δ, its angles also by whole turns: e = −δ.
        let delta = DVector::from_fn(6, |_, _| rng.random_range(-0.5..0.5));
        let mut p_d = &p + &delta;
        for k in [2, 5] {
            p_d[k] += TAU * f64::from(rng.random_range(-3..=3));
        }
        let reference = TaskReference::<Dyn> {
            p: p_d,
            p_dot: DVector::zeros(6),
            p_ddot: DVector::zeros(6),
        };
        robot.evaluate(&q, &DVector::zeros(6), &reference, &mut ws);
        close(
            robot.task(&ws).e.as_slice(),
            (-&delta).as_slice(),
            1e-12,
            "wrapped e",
        );
    }
}

/// A state of either robot: random coordinates for the planar one, [`motion`]'s for a
/// free-flyer (its quaternion normalised), evaluated against a zero reference.
fn evaluated_state(robot: &Robot, seed: u64) -> (DVector<f64>, RobotWorkspace) {
    let nv = robot.model().nv();
    let (q, v) = if robot.model().nq() == nv {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        (
            DVector::from_fn(nv, |_, _| rng.random_range(-1.0..1.0)),
            DVector::from_fn(nv, |_, _| rng.random_range(-0.5..0.5)),
        )
    } else {
        let m = motion(robot, seed);
        (m.q, m.v)
    };
    let zero = TaskReference::<Dyn> {
        p: DVector::zeros(nv),
        p_dot: DVector::zeros(nv),
        p_ddot: DVector::zeros(nv),
    };
    let mut ws = robot.workspace();
    robot.evaluate(&q, &v, &zero, &mut ws);
    (v, ws)
}

/// [`Plant::solve_mass`] solves with the robot's own `M`: `M⁻¹ (M y) = y`.
#[test]
fn solve_mass_inverts_the_mass_matrix() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
    for robot in [
        paper_robot(),
        freeflyer(vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position { frame: "ee".into() },
        ]),
    ] {
        let (v, ws) = evaluated_state(&robot, 5);
        let n = v.len();
        let y = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        let rhs = robot.mass_matrix(&ws) * &y;
        let x = robot.solve_mass(&ws, &rhs).expect("M is positive definite");
        close(x.as_slice(), y.as_slice(), 1e-10, "M⁻¹ M y");
    }
}

/// The limits and the default motors are the URDF's: the finite `<limit lower upper>` of each
/// joint in chain order after the free-flyer's 7 coordinates (a continuous joint has none),
/// and a motor, unlimited, on every moving joint.
/// `tree_mixed.urdf` on a fixed root with a motor on every moving joint (the default) and
/// the joints' angles as its task.
fn tree_robot() -> Result<Robot, RobotError> {
    let tree =
        Multibody::from_urdf_file(urdf("tree_mixed.urdf").as_ref(), RootJoint::Fixed).unwrap();
    Robot::new(RobotSpec {
        model: tree,
        thrusters: Vec::new(),
        thruster_mode: ThrusterMode::Bidirectional,
        motors: None,
        task: [
            "z_mast",
            "b_turret",
            "c_probe",
            "a_left",
            "left_elbow",
            "M_right",
            "right_slide",
            "panel_hinge",
        ]
        .map(|j| TaskCoordinate::Joint { joint: j.into() })
        .to_vec(),
        disturbance_frame: "right_ee".into(),
        controller_model: None,
    })
}

#[test]
fn joint_limits_and_default_motors_are_the_urdfs() {
    let robot = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let arm = ["shoulder_yaw", "shoulder_pitch", "elbow"];
    let want: Vec<_> = arm
        .iter()
        .enumerate()
        .map(|(k, name)| (name.to_string(), 7 + k, -3.0, 3.0))
        .collect();
    assert_eq!(robot.joint_limits(), want);
    let motors: Vec<_> = robot
        .motors()
        .iter()
        .map(|m| (m.joint.as_str(), m.max_effort))
        .collect();
    assert_eq!(motors, arm.map(|a| (a, None)).to_vec());
    let mut names: Vec<String> = (0..6).map(|k| format!("t{k}")).collect();
    names.extend(arm.map(String::from));
    assert_eq!(robot.input_names(), names);
    // The tree: every limited joint, whatever its place, and not the continuous `b_turret`.
    let mut limits: Vec<_> = tree_robot()
        .map(|r| {
            r.joint_limits()
                .into_iter()
                .map(|(name, _, lo, hi)| (name, lo, hi))
                .collect()
        })
        .unwrap_or_else(|e| panic!("{e}"));
    limits.sort_by(|a: &(String, f64, f64), b| a.0.cmp(&b.0));
    let want = [
        ("M_right", -3.0, 3.0),
        ("a_left", -2.5, 2.5),
        ("c_probe", -1.5, 1.5),
        ("left_elbow", -2.0, 2.0),
        ("panel_hinge", -1.0, 1.0),
        ("right_slide", 0.0, 0.3),
        ("z_mast", -0.2, 0.4),
    ];
    assert_eq!(
        limits,
        want.map(|(n, lo, hi)| (n.to_string(), lo, hi)).to_vec()
    );
}

/// What a robot tells its runs about itself ([`Plant::describe`]): its inputs in the order of
/// `u` with their kind, unit and limit — a prismatic joint's motor in newtons — its
/// coordinates' labels and its joint limits; and the paper robot's, as the paper numbers them.
#[test]
fn a_robot_describes_its_inputs_coordinates_and_limits() {
    use spacemanip_model::{InputKind, Numbering};
    let mut robot = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let d = robot.describe();
    let names: Vec<&str> = d.inputs.iter().map(|i| i.name.as_str()).collect();
    assert_eq!(names, robot.input_names());
    assert_eq!(d.thrusters(), 6);
    for (k, i) in d.inputs.iter().enumerate() {
        let thruster = k < 6;
        assert_eq!(i.kind == InputKind::Thruster, thruster, "{}", i.name);
        assert_eq!(i.unit, if thruster { "N" } else { "N m" }, "{}", i.name);
        assert_eq!(i.limit, None, "{}", i.name);
    }
    assert_eq!(d.inputs[0].label(), "thruster t0");
    assert_eq!(d.inputs[8].label(), "joint elbow");
    assert_eq!((d.nq, d.force_dim, d.numbering), (10, 3, Numbering::ByName));
    assert_eq!(d.velocity, robot.velocity_labels());
    assert_eq!(d.velocity.len(), 9);
    assert_eq!(
        d.task[..3],
        ["base-pose.x", "base-pose.y", "base-pose.z"].map(String::from)
    );
    assert_eq!(d.task.len(), 9);
    assert_eq!(d.joint_limits, robot.joint_limits());
    // Limits are the declared ones.
    let spec_limited = {
        let model = robot.model().clone();
        let mut thrusters = robot.thrusters().to_vec();
        thrusters[2].max_force = Some(4.0);
        Robot::new(RobotSpec {
            model,
            thrusters,
            thruster_mode: ThrusterMode::Bidirectional,
            motors: Some(vec![Motor {
                joint: "elbow".into(),
                max_effort: Some(1.5),
            }]),
            task: robot.task_coordinates().to_vec(),
            disturbance_frame: "ee".into(),
            controller_model: None,
        })
        .unwrap()
    };
    robot = spec_limited;
    let d = robot.describe();
    let limits: Vec<_> = d.inputs.iter().map(|i| i.limit).collect();
    let mut want = vec![None; 7];
    want[2] = Some(4.0);
    want[6] = Some(1.5);
    assert_eq!(limits, want);
    // Motors on the tree's sliders act in newtons.
    let tree = tree_robot().unwrap();
    let d = tree.describe();
    assert_eq!(d.thrusters(), 0);
    for i in &d.inputs {
        let prismatic = i.name == "z_mast" || i.name == "right_slide";
        assert_eq!(i.unit, if prismatic { "N" } else { "N m" }, "{}", i.name);
        assert_eq!(i.kind, InputKind::Motor);
    }
    assert_eq!(d.inputs.len(), 8);
    // The paper's robot: eight thrusters, three motors, numbered.
    let d = Model::new(Params::default()).unwrap().describe();
    assert_eq!(d, spacemanip_model::paper_description());
    assert_eq!((d.nq, d.thrusters(), d.inputs.len()), (6, 8, 11));
    assert_eq!((d.force_dim, d.numbering), (2, Numbering::Paper));
    assert_eq!(d.inputs[7].label(), "thruster 8");
    assert_eq!(d.inputs[8].label(), "joint 1");
    assert_eq!(d.inputs[10].unit, "N m");
}

/// [`Plant::actuator_slope`] is the derivative of [`Plant::apply_actuators`] (central
/// differences, exact on each linear piece), with thrust and torque limits: 0 beyond a limit.
#[test]
fn actuator_slopes_are_the_derivatives_of_the_applied_inputs() {
    let base = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let thrusters: Vec<Thruster> = base
        .thrusters()
        .iter()
        .map(|t| Thruster {
            max_force: Some(1.0),
            ..t.clone()
        })
        .collect();
    let motors = ["shoulder_yaw", "shoulder_pitch", "elbow"]
        .map(|j| Motor {
            joint: j.into(),
            max_effort: Some(2.0),
        })
        .to_vec();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(10);
    for mode in [ThrusterMode::ClipAndDouble, ThrusterMode::Bidirectional] {
        let robot = Robot::new(RobotSpec {
            model: base.model().clone(),
            thrusters: thrusters.clone(),
            thruster_mode: mode,
            motors: Some(motors.clone()),
            task: base.task_coordinates().to_vec(),
            disturbance_frame: "ee".into(),
            controller_model: None,
        })
        .unwrap();
        // Commands away from the kinks at 0 and at the limits (thrust 1 N applied: a command
        // of 1, or ½ doubled; torque ±2 N·m).
        let thrust = [-1.5, -0.3, 0.2, 0.7, 1.3, 2.0];
        let torque = [-3.0, 1.0, 2.5];
        for _ in 0..8 {
            let mut u = DVector::zeros(9);
            for k in 0..6 {
                u[k] = thrust[rng.random_range(0..6)];
            }
            for k in 0..3 {
                u[6 + k] = torque[rng.random_range(0..3)];
            }
            let du = DVector::from_fn(9, |_, _| rng.random_range(-1.0..1.0));
            let h = 1e-3;
            let fd = (robot.apply_actuators(&(&u + &du * h))
                - robot.apply_actuators(&(&u - &du * h)))
                / (2.0 * h);
            let slope = robot.actuator_slope(&u, &du);
            close(slope.as_slice(), fd.as_slice(), 1e-9, "actuator slope");
        }
    }
}

/// `α`'s gain `‖J_dᵀ‖₂` is the largest singular value of the disturbance map `F ↦ J_dᵀ F`,
/// built column by column from [`Plant::disturbance`] (2-D force on the planar robot, 3-D on
/// the free-flyer).
#[test]
fn disturbance_gain_is_the_largest_singular_value_of_the_disturbance_map() {
    for robot in [
        paper_robot(),
        freeflyer(vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position { frame: "ee".into() },
        ]),
    ] {
        for seed in 0..4 {
            let (_, ws) = evaluated_state(&robot, 20 + seed);
            crate::planar_parts::assert_gain_is_the_largest_singular_value(&robot, &ws);
        }
    }
}

/// A `[robot]` section's actuators: thrusters named by their order unless named, motors on
/// every moving joint once a limit is given (per-joint limits over the common one), none
/// otherwise; a limit on a joint without a motor is reported.
#[test]
fn a_robot_sections_actuators() {
    use spacemanip_model::robot::{RobotConfig, ThrusterConfig};
    let model =
        Multibody::from_urdf_file(urdf("freeflyer_arm3.urdf").as_ref(), RootJoint::FreeFlyer)
            .unwrap();
    let thruster = |name: Option<&str>, x: f64| ThrusterConfig {
        name: name.map(String::from),
        body: None,
        position: [x, 0.0, 0.0],
        direction: [0.0, 1.0, 0.0],
        max_force: Some(2.0),
    };
    let mut config = RobotConfig {
        urdf: "freeflyer_arm3.urdf".into(),
        root: RootJoint::FreeFlyer,
        thrusters: ThrusterMode::Bidirectional,
        thruster: vec![thruster(None, 0.1), thruster(Some("aft"), -0.1)],
        motors: None,
        max_effort: None,
        effort_limits: Default::default(),
        bus: None,
    };
    let (thrusters, motors) = config.actuators(&model);
    let named: Vec<_> = thrusters
        .iter()
        .map(|t| (t.name.as_str(), t.position[0], t.max_force))
        .collect();
    assert_eq!(
        named,
        [("thruster1", 0.1, Some(2.0)), ("aft", -0.1, Some(2.0))]
    );
    assert_eq!(thrusters[1].direction, [0.0, 1.0, 0.0]);
    assert_eq!(motors, None);
    config.max_effort = Some(5.0);
    config.effort_limits.insert("elbow".into(), 1.5);
    let motor = |joint: &str, max_effort| Motor {
        joint: joint.into(),
        max_effort: Some(max_effort),
    };
    assert_eq!(
        config.actuators(&model).1,
        Some(vec![
            motor("shoulder_yaw", 5.0),
            motor("shoulder_pitch", 5.0),
            motor("elbow", 1.5),
        ])
    );
    assert_eq!(config.stray_limit(&model), None);
    config.motors = Some(vec!["shoulder_pitch".into()]);
    assert_eq!(
        config.actuators(&model).1,
        Some(vec![motor("shoulder_pitch", 5.0)])
    );
    assert_eq!(config.stray_limit(&model), Some("elbow"));
}

/// The task value of 3-D blocks is what `evaluate` measures (`p` at a zero reference): the
/// base pose's position and rotation vector, the end-effector's position; the rotation vector
/// is the frame's orientation. The disturbance acts at the named frame.
#[test]
fn task_values_of_3d_blocks_are_the_frames() {
    let robot = freeflyer(vec![
        TaskCoordinate::BasePose,
        TaskCoordinate::Position { frame: "ee".into() },
    ]);
    let model = robot.model();
    assert_eq!(robot.disturbance_frame(), model.frame_id("ee").unwrap());
    for seed in 0..4 {
        let m = motion(&robot, 40 + seed);
        let p = robot.task_value(m.q.as_slice());
        let mut ws = robot.workspace();
        let zero = TaskReference::<Dyn> {
            p: DVector::zeros(9),
            p_dot: DVector::zeros(9),
            p_ddot: DVector::zeros(9),
        };
        robot.evaluate(&m.q, &m.v, &zero, &mut ws);
        close(
            p.as_slice(),
            robot.task(&ws).p.as_slice(),
            1e-12,
            "task value",
        );
        let mut data = Data::new(model);
        multibody::forward_kinematics(model, &mut data, m.q.as_slice());
        let base = multibody::frame_placement(model, &data, model.root_frame());
        let ee = multibody::frame_placement(model, &data, model.frame_id("ee").unwrap());
        close(
            &p.as_slice()[..3],
            base.translation.as_slice(),
            1e-12,
            "base position",
        );
        let turned = so3::exp(&Vector3::new(p[3], p[4], p[5]));
        assert!(
            (turned.matrix() - base.rotation).amax() < 1e-12,
            "base rotation"
        );
        close(
            &p.as_slice()[6..],
            ee.translation.as_slice(),
            1e-12,
            "ee position",
        );
    }
}

//! What the closed loop and the figures read of the paper's robot besides its dynamics — the
//! drawn points, the momenta, the disturbance gain, the actuators' slopes, the drawing — each
//! against an independent computation: the geometry by hand, the generalised momentum
//! `M q̇`, an SVD of the disturbance map, central differences.

use nalgebra::{DMatrix, Dim, Rotation2, SMatrix};
use rand::{RngExt, SeedableRng};
use spacemanip_model::{Model, Params, Plant, TaskReference, ThrusterMode, Vec2, Vec6, Vec11};

fn model() -> Model {
    Model::new(Params::default()).unwrap()
}

/// Random states `(q, q̇)`, angles over more than a turn.
fn states(seed: u64, n: usize) -> Vec<(Vec6, Vec6)> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            (
                Vec6::from_fn(|_, _| rng.random_range(-4.0..4.0)),
                Vec6::from_fn(|_, _| rng.random_range(-1.0..1.0)),
            )
        })
        .collect()
}

fn close(a: Vec2, b: Vec2, what: &str) {
    assert!((a - b).norm() < 1e-12, "{what}: {a} vs {b}");
}

#[test]
fn points_are_the_geometry_of_the_configuration() {
    let m = model();
    let p = m.params();
    let h = p.thruster_arm / std::f64::consts::SQRT_2;
    for (q, _) in states(1, 16) {
        let pts = m.points(&q);
        let center = Vec2::new(q[0], q[1]);
        let rot = Rotation2::new(q[2]);
        close(pts.center, center, "centre");
        for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .into_iter()
            .enumerate()
        {
            close(
                pts.corners[k],
                center + rot * Vec2::new(sx * h, sy * h),
                "corner",
            );
        }
        close(pts.joints[0], center + rot * Vec2::from(p.mount), "mount");
        // Joint to joint, and to the tip, by the link lengths; each centre of mass on its
        // link at `lc` from its joint; the tip is (21)'s end-effector position.
        let fk = m.forward_kinematics(&q);
        close(pts.end_effector, Vec2::new(fk[0], fk[1]), "end-effector");
        let ends = [pts.joints[1], pts.joints[2], pts.end_effector];
        for k in 0..3 {
            let link = ends[k] - pts.joints[k];
            assert!((link.norm() - p.l[k]).abs() < 1e-12, "link {k}");
            close(
                pts.link_coms[k],
                pts.joints[k] + link * (p.lc[k] / p.l[k]),
                "link centre of mass",
            );
        }
        // The last link points along (22)'s φ3.
        let last = ends[2] - pts.joints[2];
        let turn = (last.y.atan2(last.x) - fk[2]).rem_euclid(std::f64::consts::TAU);
        assert!(turn.min(std::f64::consts::TAU - turn) < 1e-12, "φ3");
    }
}

/// The momenta from the body velocities are the generalised momentum `M q̇`: its first two
/// entries are the linear momentum (`x_c`, `y_c` translate everything), the third the
/// angular momentum about the centre (`θ` turns everything about it).
#[test]
fn momenta_are_the_generalised_momentum() {
    let m = model();
    for (q, qd) in states(2, 16) {
        let mv = m.evaluate(&q, &qd).M * qd;
        let momentum = m.momentum(&q, &qd);
        let linear = Vec2::new(mv[0], mv[1]);
        assert!((momentum.linear - linear).norm() < 1e-12 * linear.norm().max(1.0));
        let about_origin = mv[2] + (q[0] * linear.y - q[1] * linear.x);
        assert!(
            (momentum.angular - about_origin).abs() < 1e-12 * about_origin.abs().max(1.0),
            "{} vs {about_origin}",
            momentum.angular
        );
    }
}

fn evaluated(m: &Model, q: &Vec6, qd: &Vec6) -> spacemanip_model::PlanarWorkspace {
    let mut ws = m.workspace();
    let reference = TaskReference {
        p: Vec6::zeros(),
        p_dot: Vec6::zeros(),
        p_ddot: Vec6::zeros(),
    };
    Plant::evaluate(m, q, qd, &reference, &mut ws);
    ws
}

/// `α`'s gain `‖J_dᵀ‖₂` is the largest singular value of the disturbance map `F ↦ J_dᵀ F`,
/// built column by column from [`Plant::disturbance`].
#[test]
fn disturbance_gain_is_the_largest_singular_value_of_the_disturbance_map() {
    let m = model();
    for (q, qd) in states(3, 16) {
        assert_gain_is_the_largest_singular_value(&m, &evaluated(&m, &q, &qd));
    }
}

/// Asserts `disturbance_gain = σ_max` of the map `F ↦ J_dᵀ F`, built column by column from
/// [`Plant::disturbance`] (`force_dim` columns) at the evaluation in `ws`.
pub fn assert_gain_is_the_largest_singular_value<P: Plant>(plant: &P, ws: &P::Workspace)
where
    nalgebra::DefaultAllocator: spacemanip_model::PlantStorage<P::Nq, P::Nv, P::Nu>,
{
    let map = DMatrix::from_fn(plant.nv().value(), plant.force_dim(), |r, c| {
        let mut f = [0.0; 3];
        f[c] = 1.0;
        plant.disturbance(ws, &f)[r]
    });
    let sigma = map.singular_values().max();
    let gain = plant.disturbance_gain(ws);
    assert!((gain - sigma).abs() < 1e-12 * sigma, "{gain} vs {sigma}");
}

/// [`Plant::actuator_slope`] is the derivative of [`Plant::apply_actuators`]: central
/// differences (exact on each linear piece) away from the clip-and-double kink.
#[test]
fn actuator_slopes_are_the_derivatives_of_the_applied_inputs() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(4);
    for mode in [ThrusterMode::ClipAndDouble, ThrusterMode::Bidirectional] {
        let m = Model::new(Params {
            thrusters: mode,
            ..Params::default()
        })
        .unwrap();
        for _ in 0..16 {
            let u = Vec11::from_fn(|_, _| {
                let x: f64 = rng.random_range(0.1..2.0);
                if rng.random_bool(0.5) { x } else { -x }
            });
            let du = Vec11::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let h = 1e-3;
            let fd =
                (m.apply_actuators(&(u + du * h)) - m.apply_actuators(&(u - du * h))) / (2.0 * h);
            let slope = m.actuator_slope(&u, &du);
            assert!((slope - fd).amax() < 1e-9, "{mode:?}: {slope} vs {fd}");
        }
    }
}

/// The drawing is the configuration's points: the base box with the corners of
/// [`Model::points`], the chain centre → mount → joints → tip, and each thruster at the
/// corner its column of (25) implies, pushing along the column's force turned into the world
/// frame, with the torque's sign about the centre.
#[test]
fn the_drawing_is_the_configurations_points_and_thrusters() {
    let m = model();
    let b: SMatrix<f64, 3, 8> = m.thruster_matrix();
    let at = |p: Vec2| [p.x, p.y, 0.0];
    for (q, _) in states(5, 8) {
        let d = m.drawing(&q);
        let pts = m.points(&q);
        let rot = Rotation2::new(q[2]);
        assert_eq!(d.base_center, at(pts.center));
        let r = rot.matrix();
        let rows = d.base_rotation;
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!((rows[i][j] - r[(i, j)]).abs() < 1e-15);
        }
        assert_eq!(
            (rows[2], rows[0][2], rows[1][2]),
            ([0.0, 0.0, 1.0], 0.0, 0.0)
        );
        // The box's corners in the plane are the body's.
        let [hx, hy, hz] = d.base_half_extents;
        for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .into_iter()
            .enumerate()
        {
            close(
                pts.center + rot * Vec2::new(sx * hx, sy * hy),
                pts.corners[k],
                "box corner",
            );
        }
        assert!(hz > 0.0 && hz < hx);
        let chain = [
            pts.center,
            pts.joints[0],
            pts.joints[1],
            pts.joints[2],
            pts.end_effector,
        ];
        let segments: Vec<_> = chain.windows(2).map(|w| (at(w[0]), at(w[1]))).collect();
        assert_eq!(d.segments, segments);
        assert_eq!(d.joints, pts.joints.map(at).to_vec());
        assert_eq!(d.end_effectors, vec![at(pts.end_effector)]);
        assert_eq!(d.thrusters.len(), 8);
        for (k, (pos, dir)) in d.thrusters.iter().enumerate() {
            let corner = pts.corners[k / 2];
            assert_eq!(*pos, at(corner));
            let world = rot * Vec2::new(b[(0, k)], b[(1, k)]);
            close(Vec2::new(dir[0], dir[1]), world, "thrust direction");
            assert_eq!(dir[2], 0.0);
            let lever = corner - pts.center;
            let torque = lever.x * world.y - lever.y * world.x;
            assert_eq!(torque.signum(), b[(2, k)].signum(), "thruster {k}");
        }
    }
}

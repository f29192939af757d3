use super::*;

fn urdf(name: &str) -> std::path::PathBuf {
    format!("{}/tests/data/robots/{name}", env!("CARGO_MANIFEST_DIR")).into()
}

/// Pairs of opposite thrusters at a few body points (z = 0 for the planar root).
fn robot(name: &str, root: RootJoint) -> Robot {
    let model = Multibody::from_urdf_file(&urdf(name), root).unwrap();
    let planar = root == RootJoint::Planar;
    let mut thrusters = Vec::new();
    for (pos, dir) in [
        ([0.3, 0.2, 0.0], [1.0, 0.0, 0.0]),
        ([-0.2, -0.3, 0.0], [0.0, 1.0, 0.0]),
        ([0.1, -0.4, 0.0], [0.6, 0.8, 0.0]),
        ([0.3, 0.0, 0.3], [0.0, 0.0, 1.0]),
        ([0.0, 0.3, -0.2], [0.0, 0.6, -0.8]),
    ] {
        if planar && dir[2] != 0.0 {
            continue;
        }
        for sign in [1.0, -1.0] {
            thrusters.push(Thruster {
                name: format!("t{}", thrusters.len()),
                position: pos,
                direction: dir.map(|d| sign * d),
                max_force: None,
            });
        }
    }
    let task = if planar {
        vec![
            TaskCoordinate::Position { frame: "ee".into() },
            TaskCoordinate::Orientation { frame: "ee".into() },
            TaskCoordinate::BasePose,
        ]
    } else {
        vec![
            TaskCoordinate::BasePose,
            TaskCoordinate::Position { frame: "ee".into() },
        ]
    };
    Robot::new(RobotSpec {
        model,
        thrusters,
        thruster_mode: ThrusterMode::ClipAndDouble,
        motors: None,
        task,
        disturbance_frame: "ee".into(),
        controller_model: None,
    })
    .unwrap()
}

/// A planar root's block elimination refuses a `B̂` rank deficient at every attitude (a
/// joint's row cancelled, so the constant block `R` is singular) and one deficient only
/// where its force rows coincide (`θ = 0`: the Schur complement's pivot), and accepts it
/// elsewhere; the tolerance is the caller's.
#[test]
fn planar_allocation_refuses_a_rank_deficient_estimate() {
    let robot = robot("paper_planar.urdf", RootJoint::Planar);
    let nv = robot.model().nv();
    let nu = nalgebra::Dim::value(&robot.nu());
    let b0 = robot.constant_actuation();
    let y = DVector::from_fn(nv, |i, _| (i as f64 * 0.9).sin() + 0.3);
    let zero = DVector::zeros(nv);
    let reference = TaskReference {
        p: zero.clone(),
        p_dot: zero.clone(),
        p_ddot: zero.clone(),
    };
    let mut ws = robot.workspace();
    let mut at = |theta: f64, alloc: &RobotAllocator| {
        let mut delta = DVector::zeros(nv);
        delta[2] = theta;
        let q = robot.retract(&robot.model().neutral(), &delta);
        robot.evaluate(&q, &zero, &reference, &mut ws);
        let mut out = DVector::zeros(nu);
        robot.allocate_into(alloc, &ws, &y, &mut out)
    };
    let mut db = DMatrix::zeros(nv, nu);
    db.set_row(4, &(-b0.row(4)));
    let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
    assert!(alloc.structure.is_err());
    assert!(at(0.3, &alloc).is_err());
    let mut db = DMatrix::zeros(nv, nu);
    db.set_row(1, &(b0.row(0) - b0.row(1)));
    let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
    assert!(at(0.0, &alloc).is_err());
    assert!(at(0.5, &alloc).is_ok());
    let mut db = DMatrix::zeros(nv, nu);
    db.set_row(5, &(b0.row(5) * (-1.0 + 1e-7)));
    assert!(at(0.2, &robot.structured_allocator(&db, 1e-12).unwrap()).is_err());
    assert!(at(0.2, &robot.structured_allocator(&db, 1e-15).unwrap()).is_ok());
}

/// The structured `B` (constant for a free-flyer, rotated rows for a planar root) equals
/// the generalised force of each thruster's world wrench at arbitrary states, and the
/// structured allocation equals `B̂ᵀ(B̂B̂ᵀ)⁻¹ y` formed densely.
#[test]
fn structured_actuation_and_allocation_match_their_definitions() {
    for (name, root) in [
        ("freeflyer_arm3.urdf", RootJoint::FreeFlyer),
        ("paper_planar.urdf", RootJoint::Planar),
    ] {
        let robot = robot(name, root);
        let (nq, nv) = (robot.model().nq(), robot.model().nv());
        let nu = nalgebra::Dim::value(&robot.nu());
        let db = DMatrix::from_fn(nv, nu, |r, c| 0.1 * ((3 * r + 7 * c) as f64).sin());
        let alloc = robot.structured_allocator(&db, 1e-12).unwrap();
        assert_eq!(
            matches!(alloc.structure, Ok(AllocationStructure::Constant(_))),
            root == RootJoint::FreeFlyer
        );
        let mut ws = robot.workspace();
        for k in 0..5 {
            let delta = DVector::from_fn(nv, |i, _| 0.7 * ((k * nv + i) as f64).cos());
            let q = robot.retract(&robot.model().neutral(), &delta);
            assert_eq!(q.len(), nq);
            let v = DVector::from_fn(nv, |i, _| 0.1 * (i as f64 - 2.0));
            let zero = DVector::zeros(nv);
            let reference = TaskReference {
                p: zero.clone(),
                p_dot: zero.clone(),
                p_ddot: zero,
            };
            robot.evaluate(&q, &v, &reference, &mut ws);
            let want = robot.actuation_reference(&ws);
            assert!(
                (&ws.b - &want).amax() < 1e-12,
                "{name}: B\n{}\n{want}",
                ws.b
            );
            let b_hat = &want + &db;
            let y = DVector::from_fn(nv, |i, _| (i as f64 * 1.3 + k as f64).sin());
            let dense =
                b_hat.transpose() * (&b_hat * b_hat.transpose()).cholesky().unwrap().solve(&y);
            let mut got = DVector::zeros(nu);
            robot.allocate_into(&alloc, &ws, &y, &mut got).unwrap();
            assert!(
                (&got - &dense).amax() < 1e-10 * dense.amax(),
                "{name}: {got} vs {dense}"
            );
        }
    }
}

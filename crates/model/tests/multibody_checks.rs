//! The checks of untrusted vectors (`Model::check_configuration`, `Model::check_velocity`):
//! each refusal with the numbers it names, the layout in words, and the inputs they accept.

use spacemanip_model::Error;
use spacemanip_model::multibody::{Model, RootJoint};

fn arm3(root: RootJoint) -> Model {
    let path = format!(
        "{}/tests/data/robots/freeflyer_arm3.urdf",
        env!("CARGO_MANIFEST_DIR")
    );
    Model::from_urdf_file(path.as_ref(), root).unwrap()
}

/// The three-joint arm on a free-flyer: `q` has 7 + 3 entries, `v` 6 + 3.
#[test]
fn a_velocity_of_the_wrong_length_or_not_finite_is_refused_by_name() {
    let model = arm3(RootJoint::FreeFlyer);
    assert_eq!((model.nq(), model.nv()), (10, 9));
    assert_eq!(model.check_velocity("v", &[0.0; 9]), Ok(()));
    assert_eq!(
        model.check_velocity("v", &[0.0; 8]),
        Err(Error::WrongLength {
            what: "v",
            got: 8,
            expected: 9,
            layout: "base linear and angular velocity in the base frame, then 3 joint rates"
                .to_string(),
        })
    );
    let mut a = [0.5; 9];
    a[4] = f64::INFINITY;
    assert_eq!(
        model.check_velocity("a", &a),
        Err(Error::NonFinite {
            what: "a",
            index: 4,
            value: f64::INFINITY,
        })
    );
    let planar = arm3(RootJoint::Planar);
    assert_eq!(
        planar.check_velocity("v", &[0.0; 7]),
        Err(Error::WrongLength {
            what: "v",
            got: 7,
            expected: 6,
            layout: "xdot, ydot, thetadot, then 3 joint rates".to_string(),
        })
    );
}

#[test]
fn a_configuration_of_the_wrong_length_or_not_finite_is_refused_by_name() {
    let model = arm3(RootJoint::FreeFlyer);
    // x, y, z, then the unit quaternion (0, 0, 0, 1), then three joints.
    let q = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 1.0, 0.4, -0.5, 0.6];
    assert_eq!(model.check_configuration(&q), Ok(()));
    assert_eq!(
        model.check_configuration(&q[..6]),
        Err(Error::WrongLength {
            what: "q",
            got: 6,
            expected: 10,
            layout: "x, y, z, qx, qy, qz, qw, then 3 joints".to_string(),
        })
    );
    let mut bad = q;
    bad[8] = f64::NEG_INFINITY;
    assert_eq!(
        model.check_configuration(&bad),
        Err(Error::NonFinite {
            what: "q",
            index: 8,
            value: f64::NEG_INFINITY,
        })
    );
    // A quaternion of norm 1 + 1e-6 (beyond the 1e-9 tolerance).
    let mut long = q;
    long[6] = 1.0 + 1e-6;
    assert!(matches!(
        model.check_configuration(&long),
        Err(Error::QuaternionNotNormalized { norm, .. }) if (norm - (1.0 + 1e-6)).abs() < 1e-15
    ));
}

//! Edges of the multibody model's construction and of `integrate`: the dof limit at its
//! value, a slider whose mass sits further out in its subtree, and the free-flyer's
//! first-order renormalisation of a quaternion that is off unit norm.

use spacemanip_model::Error;
use spacemanip_model::multibody::{self, MAX_NV, Model, RootJoint};

/// A chain of `n` revolute joints about z, each link of 1 kg (inertia 0.01 kg m²) 0.1 m on.
fn chain(n: usize) -> String {
    let mut s = String::from("<robot name=\"chain\">\n");
    let link = |name: String| {
        format!(
            "<link name=\"{name}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" \
             ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n"
        )
    };
    s += &link("l0".into());
    for k in 1..=n {
        s += &link(format!("l{k}"));
        s += &format!(
            "<joint name=\"j{k}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{k}\"/>\
             <origin xyz=\"0.1 0 0\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n",
            k - 1
        );
    }
    s + "</robot>"
}

/// `MAX_NV` dofs are accepted (on a fixed root, nv is the joint count); one more is refused,
/// naming the joint past the limit.
#[test]
fn a_robot_of_max_nv_dofs_is_accepted_and_one_more_refused() {
    let model = Model::from_urdf_str(&chain(MAX_NV), RootJoint::Fixed).unwrap();
    assert_eq!(model.nv(), MAX_NV);
    match Model::from_urdf_str(&chain(MAX_NV + 1), RootJoint::Fixed) {
        Err(Error::TooManyDofs {
            joint, nv, limit, ..
        }) => {
            assert_eq!(joint, format!("j{}", MAX_NV + 1));
            assert_eq!((nv, limit), (MAX_NV + 1, MAX_NV));
        }
        other => panic!("{:?}", other.map(|m| m.nv())),
    }
}

/// A slider whose own link is massless moves the 2 kg arm beyond it: it carries mass.
#[test]
fn a_slider_carries_the_mass_of_its_whole_subtree() {
    let text = r#"<robot name="slider">
  <link name="base"><inertial><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="carriage"/>
  <link name="arm"><inertial><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="turn" type="revolute"><parent link="carriage"/><child link="arm"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;
    let model = Model::from_urdf_str(text, RootJoint::Fixed).unwrap();
    assert_eq!(model.nv(), 2);
}

/// Pinocchio's first-order renormalisation `q (3 − |q|²) / 2` of a free-flyer quaternion of
/// norm `1 + δ` (δ = 1e-4), at rest: the quaternion keeps its direction and its norm becomes
/// `(1 + δ)(1 − δ − δ²/2) = 1 − 3δ²/2 − δ³/2`.
#[test]
fn integrate_renormalises_an_off_unit_quaternion_to_first_order() {
    let path = format!(
        "{}/tests/data/robots/freeflyer_arm3.urdf",
        env!("CARGO_MANIFEST_DIR")
    );
    let model = Model::from_urdf_file(path.as_ref(), RootJoint::FreeFlyer).unwrap();
    let delta = 1e-4;
    let s = 1.0 + delta;
    // (qx, qy, qz, qw) = (0.36, 0.48, 0.0, 0.8) (1 + δ): every component's own scale.
    let quat = [0.36 * s, 0.48 * s, 0.0, 0.8 * s];
    let q = [
        0.1, 0.2, 0.3, quat[0], quat[1], quat[2], quat[3], 0.4, 0.5, 0.6,
    ];
    let mut q_out = [0.0; 10];
    multibody::integrate(&model, &q, &[0.0; 9], 0.1, &mut q_out);
    let norm = (q_out[3..7].iter().map(|x| x * x).sum::<f64>()).sqrt();
    let expected = 1.0 - 1.5 * delta * delta - 0.5 * delta.powi(3);
    assert!((norm - expected).abs() < 1e-13, "norm {norm} vs {expected}");
    for k in 0..4 {
        assert!(
            (q_out[3 + k] / norm - quat[k] / s).abs() < 1e-13,
            "component {k}: {:?}",
            &q_out[3..7]
        );
    }
    assert_eq!(&q_out[..3], &q[..3]);
    assert_eq!(&q_out[7..], &q[7..]);
}

/// A slider moves its child's frame by `q` along its axis, in the parent's axes: along
/// x, y, z and an oblique axis, under a joint frame without rotation (the coordinate-axis
/// kernels of `forward_kinematics`) and under a rotated one, at a `q` whose reciprocal is
/// far from it.
#[test]
fn a_slider_moves_its_frame_by_q_along_its_axis() {
    let axes = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.6, 0.0, 0.8],
    ];
    for rpy in ["0 0 0", "0.3 -0.2 0.5"] {
        for axis in axes {
            let text = format!(
                r#"<robot name="slider">
  <link name="base"><inertial><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="carriage"><inertial><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    <origin xyz="0.1 0.2 0.3" rpy="{rpy}"/><axis xyz="{} {} {}"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#,
                axis[0], axis[1], axis[2]
            );
            let model = Model::from_urdf_str(&text, RootJoint::Fixed).unwrap();
            let frame = model.frame_id("carriage").unwrap();
            let mut data = multibody::Data::new(&model);
            let q = 0.3;
            multibody::forward_kinematics(&model, &mut data, &[q]);
            let at_q = multibody::frame_placement(&model, &data, frame);
            multibody::forward_kinematics(&model, &mut data, &[0.0]);
            let at_0 = multibody::frame_placement(&model, &data, frame);
            let moved = at_q.translation - at_0.translation;
            let want = at_0.rotation * nalgebra::Vector3::from(axis) * q;
            assert!(
                (moved - want).norm() < 1e-14,
                "rpy {rpy}, axis {axis:?}: moved {moved} vs {want}"
            );
            assert!(
                (at_q.rotation - at_0.rotation).norm() < 1e-15,
                "a slider turns nothing"
            );
        }
    }
}

/// A floating robot without mass is refused, naming its root joint (by the name the CLI
/// takes) and its root link.
#[test]
fn a_massless_floating_robot_is_refused_naming_its_root() {
    let text = r#"<robot name="ghost"><link name="hull"/></robot>"#;
    for (root, name) in [
        (RootJoint::FreeFlyer, "free-flyer"),
        (RootJoint::Planar, "planar"),
    ] {
        match Model::from_urdf_str(text, root) {
            Err(e @ Error::SingularMassMatrix { .. }) => {
                let message = e.to_string();
                assert!(
                    message.contains(&format!("the {name} root of link \"hull\"")),
                    "{message}"
                );
            }
            other => panic!("{:?}", other.map(|m| m.nv())),
        }
    }
}

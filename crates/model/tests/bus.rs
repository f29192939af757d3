//! `[robot.bus]` (issue 25): a vendor-style arm — a massless `world` root link, fixed to its
//! base — mounted on a spacecraft bus without editing its URDF equals the same bus written
//! into the URDF by hand, and its mass properties are the sum of the parts.

use spacemanip_model::bus::{BusConfig, BusInertia, Mount};
use spacemanip_model::multibody::{self, Data, Model, RootJoint, urdf};

/// A fixed-base arm as vendors ship it (`tests/robots/vendor_arm.urdf`): `world` (no
/// inertial) → fixed → `base_link` → two revolute joints.
const ARM: &str = include_str!("../../../tests/robots/vendor_arm.urdf");

fn bus() -> BusConfig {
    BusConfig {
        mass: 120.0,
        inertia: BusInertia::Matrix([[12.0, 0.3, -0.1], [0.3, 14.0, 0.2], [-0.1, 0.2, 11.0]]),
        com: [0.02, -0.01, 0.03],
        size: Some([1.0, 1.0, 0.8]),
        mount: Mount {
            xyz: [0.5, 0.1, 0.4],
            rpy: [0.1, -0.2, 0.3],
        },
    }
}

/// The same bus typed into the URDF: a link `bus` and a fixed joint to `world`.
fn by_hand() -> String {
    let bus = r#"  <link name="bus">
    <inertial>
      <origin xyz="0.02 -0.01 0.03" rpy="0 0 0"/>
      <mass value="120.0"/>
      <inertia ixx="12.0" ixy="0.3" ixz="-0.1" iyy="14.0" iyz="0.2" izz="11.0"/>
    </inertial>
  </link>
  <joint name="bus_mount" type="fixed">
    <parent link="bus"/>
    <child link="world"/>
    <origin xyz="0.5 0.1 0.4" rpy="0.1 -0.2 0.3"/>
  </joint>
"#;
    ARM.replace(
        "  <link name=\"world\"/>\n",
        &format!("{bus}  <link name=\"world\"/>\n"),
    )
}

fn mounted(root: RootJoint) -> Model {
    let mut robot = urdf::parse(ARM).unwrap();
    bus().mount(&mut robot).unwrap();
    Model::from_urdf(&robot, root).unwrap()
}

/// Deterministic pseudo-random numbers in [−1, 1].
fn numbers(n: usize, seed: u64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn issue_25_a_bus_from_the_scenario_equals_the_bus_written_into_the_urdf() {
    for root in [RootJoint::FreeFlyer, RootJoint::Planar] {
        let ours = mounted(root);
        let hand = Model::from_urdf_str(&by_hand(), root).unwrap();
        assert_eq!(ours.root_link(), "bus");
        assert_eq!((ours.nq(), ours.nv()), (hand.nq(), hand.nv()));
        let (mut d1, mut d2) = (Data::new(&ours), Data::new(&hand));
        for seed in 0..5 {
            let mut q = ours.neutral();
            let joints = numbers(ours.nq(), seed);
            for k in 0..q.len() {
                q[k] += 0.7 * joints[k];
            }
            multibody::normalize(&ours, q.as_mut_slice());
            let q = q.as_slice().to_vec();
            let v = numbers(ours.nv(), seed + 100);
            let m1 = multibody::crba(&ours, &mut d1, &q).clone();
            let m2 = multibody::crba(&hand, &mut d2, &q).clone();
            assert!((&m1 - &m2).amax() <= 1e-12, "{root:?}: M differs");
            let n1 = multibody::nle(&ours, &mut d1, &q, &v).clone();
            let n2 = multibody::nle(&hand, &mut d2, &q, &v).clone();
            assert!((&n1 - &n2).amax() <= 1e-12, "{root:?}: nle differs");
        }
    }
}

#[test]
fn issue_25_the_mounted_robot_carries_the_bus_mass_and_centre() {
    let model = mounted(RootJoint::FreeFlyer);
    // 120 kg bus + 1.5 + 3 + 2 kg arm; the massless `world` link adds nothing.
    assert!((model.total_mass() - 126.5).abs() < 1e-12);
    // At the neutral configuration, base at the origin: the centre of mass by hand, each
    // part's centre through the mount (R, p) and the arm's own offsets along z and x.
    let mut data = Data::new(&model);
    let q = model.neutral();
    multibody::forward_kinematics(&model, &mut data, q.as_slice());
    let c = multibody::center_of_mass(&model, &data);
    let b = bus();
    let mount = multibody::spatial::Placement::from_xyz_rpy(b.mount.xyz, b.mount.rpy);
    let at = |x: f64, y: f64, z: f64| mount.act_point(&nalgebra::Vector3::new(x, y, z));
    // base_link's frame is 0.05 above world's; upper's 0.1 above that, fore's 0.4 along x.
    let parts = [
        (120.0, nalgebra::Vector3::from(b.com)),
        (1.5, at(0.0, 0.0, 0.07)),
        (3.0, at(0.2, 0.0, 0.15)),
        (2.0, at(0.55, 0.0, 0.15)),
    ];
    let expected = parts
        .iter()
        .map(|(m, p)| p * *m)
        .sum::<nalgebra::Vector3<f64>>()
        / 126.5;
    assert!((c - expected).norm() < 1e-12, "{c} vs {expected}");
}

#[test]
fn issue_25_bad_buses_are_refused_by_key() {
    let refused = |b: BusConfig| {
        let mut robot = urdf::parse(ARM).unwrap();
        b.mount(&mut robot).unwrap_err()
    };
    let e = refused(BusConfig { mass: 0.0, ..bus() });
    assert_eq!(e.key, "mass");
    let e = refused(BusConfig {
        inertia: BusInertia::Principal([1.0, 1.0, 3.0]),
        ..bus()
    });
    assert!(
        e.key == "inertia" && e.message.contains("triangle"),
        "{e:?}"
    );
    let e = refused(BusConfig {
        inertia: BusInertia::Matrix([[1.0, 0.5, 0.0], [0.4, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        ..bus()
    });
    assert!(e.message.contains("not symmetric"), "{e:?}");
    let e = refused(BusConfig {
        inertia: BusInertia::Principal([-1.0, 1.0, 1.0]),
        ..bus()
    });
    assert!(e.message.contains("positive-definite"), "{e:?}");
    let e = refused(BusConfig {
        size: Some([1.0, 0.0, 1.0]),
        ..bus()
    });
    assert_eq!(e.key, "size");
    let e = refused(BusConfig {
        mount: Mount {
            xyz: [f64::NAN, 0.0, 0.0],
            rpy: [0.0; 3],
        },
        ..bus()
    });
    assert_eq!(e.key, "mount.xyz");
    // A URDF that has a `bus` link already.
    let mut robot = urdf::parse(&by_hand()).unwrap();
    let e = bus().mount(&mut robot).unwrap_err();
    assert!(
        e.message.contains("already has a link named `bus`"),
        "{e:?}"
    );
}

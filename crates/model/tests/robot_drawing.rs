//! The drawing of a URDF robot: a segment per joint, and one more from a task frame's body
//! to the frame only where the frame lies off the body's origin — hand-placed points of the
//! paper's robot (joint offsets 0.377, 0.449, 0.449 m along the arm, the tool 0.3103 m
//! beyond the third joint) stretched out along the base's x axis.

use nalgebra::DVector;
use spacemanip_model::multibody::{Model as Multibody, RootJoint};
use spacemanip_model::robot::{Robot, RobotSpec, TaskCoordinate, Thruster};
use spacemanip_model::{Plant, ThrusterMode};

/// The paper's robot with its task at `frame` and the disturbance at `disturbance_frame`.
fn paper_robot_with_task_at(frame: &str, disturbance_frame: &str) -> Robot {
    let path = format!(
        "{}/tests/data/robots/paper_planar.urdf",
        env!("CARGO_MANIFEST_DIR")
    );
    let model = Multibody::from_urdf_file(path.as_ref(), RootJoint::Planar).unwrap();
    let w = 0.2;
    let thrusters = [
        ([-1.0, 0.0], [w, w]),
        ([0.0, -1.0], [-w, w]),
        ([1.0, 0.0], [-w, -w]),
        ([0.0, 1.0], [w, -w]),
    ]
    .iter()
    .enumerate()
    .map(|(k, &([dx, dy], [x, y]))| Thruster {
        name: format!("t{k}"),
        position: [x, y, 0.0],
        direction: [dx, dy, 0.0],
        max_force: None,
    })
    .collect();
    Robot::new(RobotSpec {
        model,
        thrusters,
        thruster_mode: ThrusterMode::Bidirectional,
        motors: None,
        task: vec![
            TaskCoordinate::Position {
                frame: frame.into(),
            },
            TaskCoordinate::Orientation {
                frame: frame.into(),
            },
            TaskCoordinate::BasePose,
        ],
        disturbance_frame: disturbance_frame.into(),
        controller_model: None,
    })
    .unwrap()
}

/// The segments in their order, each once (a frame named by several task coordinates is
/// drawn once per coordinate).
fn distinct(segments: &[Segment]) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for s in segments {
        if !out.contains(s) {
            out.push(*s);
        }
    }
    out
}

type Segment = ([f64; 3], [f64; 3]);

fn assert_point(p: [f64; 3], expected: [f64; 3], what: &str) {
    for k in 0..3 {
        assert!(
            (p[k] - expected[k]).abs() < 1e-12,
            "{what}: {p:?} vs {expected:?}"
        );
    }
}

/// At `q = 0` (base at the origin, arm along x) the joints sit at x = 0.377, 0.826, 1.275
/// and the tool at 1.5853 (y = −0.001 throughout).
#[test]
fn a_task_frame_on_its_bodys_origin_adds_no_segment_and_one_off_it_adds_one() {
    let q = DVector::zeros(6);
    let joints = [
        [0.377, -0.001, 0.0],
        [0.826, -0.001, 0.0],
        [1.275, -0.001, 0.0],
    ];

    // `link3`'s frame is the third joint's origin: the chain's three segments only.
    let on_origin = paper_robot_with_task_at("link3", "link3").drawing(&q);
    let segments = distinct(&on_origin.segments);
    assert_eq!(segments.len(), 3, "{segments:?}");
    for (k, (from, to)) in segments.iter().enumerate() {
        assert_point(*to, joints[k], "segment end");
        let length = (0..3)
            .map(|i| (to[i] - from[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(length > 0.3, "segment {k} of length {length}");
    }
    assert_eq!(on_origin.end_effectors.len(), 1);
    assert_point(
        on_origin.end_effectors[0],
        joints[2],
        "end effector on link3",
    );

    // The task at the tool frame `ee`, 0.3103 m beyond (the disturbance still at `link3`):
    // one more segment, from the third joint to the tool.
    let off_origin = paper_robot_with_task_at("ee", "link3").drawing(&q);
    let segments = distinct(&off_origin.segments);
    assert_eq!(segments.len(), 4, "{segments:?}");
    let (from, to) = segments[3];
    assert_point(from, joints[2], "tool segment start");
    assert_point(to, [1.5853, -0.001, 0.0], "tool segment end");
}

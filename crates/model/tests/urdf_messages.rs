//! The URDF reader's refusals name the element they are about as it is written
//! (`<joint name="elbow">`, `<joint name="elbow"> <parent>`, `<link>` for one without a
//! name) and its line.

use spacemanip_model::Error;
use spacemanip_model::multibody::urdf;

/// A two-link robot whose joint `elbow` (line 5) has the body `joint_body`.
fn robot_with_joint(joint_type: &str, joint_body: &str) -> String {
    format!(
        r#"<robot name="r">
  <link name="base"/>
  <link name="arm"/>

  <joint name="elbow" type="{joint_type}">
    {joint_body}
  </joint>
</robot>"#
    )
}

fn refusal(text: &str) -> Error {
    match urdf::parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn a_joint_of_an_unknown_type_is_named_with_its_tag_and_name() {
    let text = robot_with_joint("hinge", r#"<parent link="base"/><child link="arm"/>"#);
    match refusal(&text) {
        Error::InvalidValue {
            element,
            attribute,
            line,
            value,
            ..
        } => {
            assert_eq!(element, r#"<joint name="elbow">"#);
            assert_eq!((attribute, line, value.as_str()), ("type", 5, "hinge"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_missing_attribute_is_named_with_its_element_and_the_enclosing_joint() {
    let text = robot_with_joint("revolute", r#"<parent/><child link="arm"/>"#);
    assert_eq!(
        refusal(&text),
        Error::MissingAttribute {
            element: r#"<joint name="elbow"> <parent>"#.to_string(),
            attribute: "link",
            line: 6,
        }
    );
    // An element without a name is named by its tag alone.
    let nameless = "<robot name=\"r\">\n  <link/>\n</robot>";
    assert_eq!(
        refusal(nameless),
        Error::MissingAttribute {
            element: "<link>".to_string(),
            attribute: "name",
            line: 2,
        }
    );
}

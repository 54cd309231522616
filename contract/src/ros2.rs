//! `shaketable_msgs/`: a ROS 2 interface package whose `.msg` files are the `ros2msg`
//! schemas the recorder writes into every recording, split into one file per type: ROS 2
//! tools (and any reader given these definitions) decode a recording's messages with it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use protocol::services::Topic;
use recorder::schema::{SEP, schema};

/// Every message type of every topic's schema (nested ones included), by name, with its
/// definition. A type defined twice (Sensor inside CycleRecord) must be defined alike.
pub fn definitions() -> BTreeMap<String, String> {
    let mut defs = BTreeMap::new();
    let mut add = |name: &str, body: &str| {
        let short = name.rsplit('/').next().unwrap_or(name).to_string();
        if let Some(old) = defs.insert(short.clone(), body.to_string()) {
            assert_eq!(
                old, body,
                "{short} is defined two ways in the recorder's schemas"
            );
        }
    };
    for topic in Topic::ALL {
        let (name, text) = schema(topic);
        let mut sections = text.split(SEP);
        add(name, sections.next().unwrap_or_default());
        for nested in sections {
            if let Some((head, body)) = nested.split_once('\n')
                && let Some(n) = head.strip_prefix("MSG: ")
            {
                add(n, body);
            }
        }
    }
    defs
}

const PACKAGE_XML: &str = r#"<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shaketable_msgs</name>
  <version>0.1.0</version>
  <description>The messages of a shaketable recording (MCAP, ros2msg schemas, CDR bodies): sensors, drives, notch sets, excitation plans, detector and recorder status, plant truth, events and operator commands.</description>
  <maintainer email="shaketable@example.invalid">shaketable</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"#;

fn cmake(names: &[&String]) -> String {
    let files: String = names
        .iter()
        .map(|n| format!("  \"msg/{n}.msg\"\n"))
        .collect();
    format!(
        "# {}\ncmake_minimum_required(VERSION 3.8)\nproject(shaketable_msgs)\n\nfind_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n\nrosidl_generate_interfaces(${{PROJECT_NAME}}\n{files})\n\nament_export_dependencies(rosidl_default_runtime)\nament_package()\n",
        super::GENERATED
    )
}

/// The package's files.
pub fn package() -> Vec<(PathBuf, String)> {
    let defs = definitions();
    let names: Vec<&String> = defs.keys().collect();
    let mut files = vec![
        (
            PathBuf::from("shaketable_msgs/package.xml"),
            PACKAGE_XML.to_string(),
        ),
        (
            PathBuf::from("shaketable_msgs/CMakeLists.txt"),
            cmake(&names),
        ),
    ];
    for (name, body) in &defs {
        files.push((
            PathBuf::from(format!("shaketable_msgs/msg/{name}.msg")),
            body.clone(),
        ));
    }
    files
}

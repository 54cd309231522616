<?xml version="1.0"?>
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

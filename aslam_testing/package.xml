<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aslam_testing</name>
  <version>0.1.0</version>
  <description>Test support for aslam (a test dependency of the other packages): run installed nodes as processes on an isolated DDS domain, wait helpers, synthetic scenes.</description>
  <maintainer email="dev@aslam.invalid">aslam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>aslam_usp</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pytest</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

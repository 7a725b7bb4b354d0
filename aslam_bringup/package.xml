<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aslam_bringup</name>
  <version>0.1.0</version>
  <description>Launch files, parameter files, the demo runner and the Foxglove layout for aslam.</description>
  <maintainer email="dev@aslam.invalid">aslam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>aslam_common</exec_depend>
  <exec_depend>aslam_msgs</exec_depend>
  <exec_depend>aslam_sim</exec_depend>
  <exec_depend>aslam_lidar_driver</exec_depend>
  <exec_depend>aslam_base_lora</exec_depend>
  <exec_depend>aslam_slam</exec_depend>
  <exec_depend>aslam_frontier</exec_depend>
  <exec_depend>aslam_planner</exec_depend>
  <exec_depend>aslam_explorer</exec_depend>
  <exec_depend>aslam_tools</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>aslam_testing</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

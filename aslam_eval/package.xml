<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aslam_eval</name>
  <version>0.1.0</version>
  <description>Headless lockstep explorations, generated buildings, oracle tours and sweeps.</description>
  <maintainer email="dev@aslam.invalid">aslam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>aslam_common</exec_depend>
  <exec_depend>aslam_sim</exec_depend>
  <exec_depend>aslam_slam</exec_depend>
  <exec_depend>aslam_frontier</exec_depend>
  <exec_depend>aslam_planner</exec_depend>
  <exec_depend>aslam_explorer</exec_depend>
  <exec_depend>aslam_lora_protocol</exec_depend>
  <exec_depend>aslam_base_lora</exec_depend>
  <exec_depend>aslam_tools</exec_depend>
  <exec_depend>aslam_bringup</exec_depend>
  <exec_depend>aslam_lidar_driver</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>aslam_testing</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

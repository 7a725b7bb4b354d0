<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aslam_usp</name>
  <version>0.1.0</version>
  <description>The SICK LD-OEM 1000 Ethernet USP protocol in plain Python: telegram codec, services, scan profiles, angle convention and device limits, shared by the driver and the emulator; golden vectors from the protocol notes as contract tests.</description>
  <maintainer email="dev@aslam.invalid">aslam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

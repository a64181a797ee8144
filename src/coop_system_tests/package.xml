<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_system_tests</name>
  <version>0.1.0</version>
  <description>The workspace's graph-level tests (the repository's top-level test/: real nodes over DDS, the
    recorder, the live view, the README's terminals), packaged so that `colcon test` runs them, in the manner of
    ros2/system_tests.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <test_depend>ament_index_python</test_depend>
  <test_depend>coop_analysis</test_depend>
  <test_depend>coop_annr_controller</test_depend>
  <test_depend>coop_batch</test_depend>
  <test_depend>coop_bringup</test_depend>
  <test_depend>coop_common</test_depend>
  <test_depend>coop_msgs</test_depend>
  <test_depend>coop_plant_sim</test_depend>
  <test_depend>coop_recorder</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>python3-distributed-pip</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-pil</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

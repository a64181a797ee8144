<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_analysis</name>
  <version>0.1.0</version>
  <description>Bag analysis: metrics, paper-style figures, the animation and the coop_bag CLI.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>coop_common</exec_depend>
  <exec_depend>coop_plant_sim</exec_depend>
  <exec_depend>coop_recorder</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

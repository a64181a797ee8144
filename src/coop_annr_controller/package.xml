<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_annr_controller</name>
  <version>0.1.0</version>
  <description>One controller node per arm: ANNR (adaptive RBF-NN robust control with online base-frame
    calibration), and the PID and ERC baselines of the paper.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>coop_common</exec_depend>
  <exec_depend>coop_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

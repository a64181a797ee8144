<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_bringup</name>
  <version>0.1.0</version>
  <description>Starts a whole graph as separate processes (`graph`: sim, controllers, recorder, tracker, viewer),
    checks cross-node settings before anything starts, and optionally puts every node on its own network host.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>coop_analysis</exec_depend>
  <exec_depend>coop_annr_controller</exec_depend>
  <exec_depend>coop_batch</exec_depend>
  <exec_depend>coop_common</exec_depend>
  <exec_depend>coop_msgs</exec_depend>
  <exec_depend>coop_plant_sim</exec_depend>
  <exec_depend>coop_recorder</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>sensor_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

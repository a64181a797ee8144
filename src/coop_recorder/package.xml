<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_recorder</name>
  <version>0.1.0</version>
  <description>The MCAP recorder node and rosbag2-compatible bag I/O (write, read raw, reindex). It needs only
    rclpy, the contract (coop_common), the interfaces (coop_msgs), mcap and a YAML writer for metadata.yaml.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>coop_common</exec_depend>
  <exec_depend>coop_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

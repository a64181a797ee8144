<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_batch</name>
  <version>0.1.0</version>
  <description>The in-process batch runner (the plant core and the controllers' own ControlLoops, no DDS), batch
    bags, and sweeps on a local pool or a Dask cluster.</description>
  <maintainer email="maintainers@coop-annr.example.org">coop_annr maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>coop_analysis</exec_depend>
  <exec_depend>coop_annr_controller</exec_depend>
  <exec_depend>coop_common</exec_depend>
  <exec_depend>coop_msgs</exec_depend>
  <exec_depend>coop_plant_sim</exec_depend>
  <exec_depend>coop_recorder</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pil</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

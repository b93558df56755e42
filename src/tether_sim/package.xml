<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tether_sim</name>
  <version>0.1.0</version>
  <description>
    Simulation of a tethered balloon on a 600 m bushing-chain tether (after Lai et al.,
    Actuators 2024, 13(10), 402): a ROS-free physics core, scenarios, a batch CLI and
    (later) the simulator node.
  </description>
  <maintainer email="maintainers@tether-sim.invalid">tether-sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Physics core, scenarios and CLI. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- The simulator and wind nodes and their interfaces. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tether_msgs_bridge</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <!-- pip-only dependencies (numba, rerun-sdk, mcap) are pinned in the repository's
       requirements.txt; rosdep has no keys for the pinned versions. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

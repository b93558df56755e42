<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tether_msgs_bridge</name>
  <version>0.1.0</version>
  <description>
    Edge between the tether_sim physics core and ROS 2: frame and message conversions,
    gust commands, MCAP recording (rosbag2 layout) and recovery, the rerun view.
  </description>
  <maintainer email="maintainers@tether-sim.invalid">tether-sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <!-- pip-only dependencies (mcap, mcap-ros2-support, rosbags, rerun-sdk) are pinned in
       the repository's requirements.txt; rosdep has no keys for the pinned versions. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

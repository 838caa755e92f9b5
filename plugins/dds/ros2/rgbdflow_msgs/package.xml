<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 package of rgbdflow's message types, so that ROS 2 nodes and `ros2 topic echo` can read
     rt/<prefix>/<camera_id>/estimate (see plugins/dds/README.md). Build it in a colcon workspace:
     colcon build --packages-select rgbdflow_msgs -->
<package format="3">
  <name>rgbdflow_msgs</name>
  <version>0.1.0</version>
  <description>Messages published by rgbdflow's Cyclone DDS stages (per-camera track estimates)</description>
  <maintainer email="rgbdflow@localhost">rgbdflow</maintainer>
  <license file="../../../../LICENSE">Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

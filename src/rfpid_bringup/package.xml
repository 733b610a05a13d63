<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfpid_bringup</name>
  <version>0.1.0</version>
  <description>The rfpid command, the launcher and its process supervisor, the isolated ROS environment, the Foxglove bridge and the launch file of the node graph; installs the parameter files</description>
  <maintainer email="maintainers@rfpid.invalid">RFPID maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rfpid_common</exec_depend>
  <exec_depend>rfpid_sim</exec_depend>
  <exec_depend>rfpid_control</exec_depend>
  <exec_depend>rfpid_trajectory</exec_depend>
  <exec_depend>rfpid_recording</exec_depend>
  <exec_depend>rfpid_experiments</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfpid_experiments</name>
  <version>0.1.0</version>
  <description>Experiments on the controllers: the headless closed loop, flight metrics, comparisons and their statistics, analysis of recordings, plots and reports</description>
  <maintainer email="maintainers@rfpid.invalid">RFPID maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rfpid_common</exec_depend>
  <exec_depend>rfpid_sim</exec_depend>
  <exec_depend>rfpid_control</exec_depend>
  <exec_depend>rfpid_trajectory</exec_depend>
  <exec_depend>rfpid_recording</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-optuna</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

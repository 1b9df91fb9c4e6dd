<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fftsm_tools</name>
  <version>0.1.0</version>
  <description>fftsm command-line tools: headless runner, paper reproduction, launcher, rosbag2 recorder, reports, parameter client.</description>
  <maintainer email="fftsm@example.com">fftsm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>fftsm_msgs_py</exec_depend>
  <exec_depend>fftsm_controller</exec_depend>
  <exec_depend>fftsm_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-jinja2</exec_depend>
  <!-- fftsm sweep --dask also needs dask and distributed (pip: requirements.txt). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ft_bringup</name>
  <version>0.1.0</version>
  <description>Scenarios, the direct and graph runners, the ft command line, MCAP recorder and player.</description>
  <maintainer email="maintainers@ft-manipulator.invalid">ft-manipulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ft_msgs_py</exec_depend>
  <exec_depend>ft_scenario</exec_depend>
  <exec_depend>ft_node_runtime</exec_depend>
  <exec_depend>ft_robot_models</exec_depend>
  <exec_depend>ft_sim</exec_depend>
  <exec_depend>ft_controller</exec_depend>
  <exec_depend>ft_supervisor</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>domain_coordinator</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-imageio-ffmpeg</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-psutil</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

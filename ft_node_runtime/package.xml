<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ft_node_runtime</name>
  <version>0.1.0</version>
  <description>The node runtime of the graph: node base class, run loop and teardown watchdog, the lockstep protocol of the nodes, the in-process bus of the composed layout.</description>
  <maintainer email="maintainers@ft-manipulator.invalid">ft-manipulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ft_msgs_py</exec_depend>
  <exec_depend>ft_scenario</exec_depend>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ft_sim</name>
  <version>0.1.0</version>
  <description>Plant simulator of the fault-tolerant manipulators: serial and five-bar plants on the models of ft_robot_models, actuator, fault, brake and sensor models, simulator node.</description>
  <maintainer email="maintainers@ft-manipulator.invalid">ft-manipulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ft_scenario</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ft_msgs_py</exec_depend>
  <exec_depend>ft_node_runtime</exec_depend>
  <exec_depend>ft_robot_models</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

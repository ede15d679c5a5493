<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ft_robot_models</name>
  <version>0.1.0</version>
  <description>Robot models of the fault-tolerant manipulators: URDFs, Pinocchio and reduced models, the serial robot, the five-bar's closed-chain model, planar kinematics, the model interface and the scenario's model error. Pure (no ROS).</description>
  <maintainer email="maintainers@ft-manipulator.invalid">ft-manipulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ft_scenario</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ft_scenario</name>
  <version>0.1.0</version>
  <description>The typed scenario: schema, defaults, validation, --set overrides, YAML 1.2 numbers, derived values (steps, onset steps, initial active set and mode). Pure Python, no ROS.</description>
  <maintainer email="maintainers@ft-manipulator.invalid">ft-manipulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ft_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

"""The cores (dynamics, control, detection, planning) and the scenario never import ROS nor the node runtime
(``ft_node_runtime``): checked in a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
import ft_scenario.scenario, ft_scenario.yaml_numbers
import ft_sim.simulator_core, ft_sim.fivebar_plant, ft_controller.controller_core
import ft_supervisor.supervisor_core, ft_supervisor.planner_core, ft_supervisor.fivebar_planning
import ft_robot_models.robots, ft_robot_models.fivebar, ft_robot_models.planar_kinematics
import ft_robot_models.fivebar_kinematics
ros = sorted(m for m in sys.modules if m.split('.')[0] in {'rclpy', 'sensor_msgs', 'std_msgs', 'rosgraph_msgs',
             'diagnostic_msgs', 'geometry_msgs', 'builtin_interfaces', 'ft_node_runtime'})
print(','.join(ros))
"""


def test_cores_import_no_ros_module(tmp_path):
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"ROS or node-runtime modules imported by the cores: {out.stdout}"

"""The controller node: computed torque + PID on ``/joint_states``, one command per step.

Step k: with sample k (``/joint_states``), desired k (``/ft/desired_state``, sent by the planner during
step k-1; desired 0 before step 0) and mode k-1 (``/ft/supervisor/mode``; mode -1 is the supervisor's
initial mode, known from the scenario) it publishes ``/effort_controller/commands`` k: a plain
Float64MultiArray of n torques [N m] in joint order, as ros2_control's JointGroupEffortController takes
it, with the step in its layout's label (``ft_msgs_py.foreign``). Inputs may arrive in any order;
they are joined by step.

Parameters: ``scenario_file``, ``graph_nodes``, ``use_sim_time`` (see ``ft_node_runtime.lockstep``).
"""

from __future__ import annotations

import sys

from rclpy.context import Context

from ft_controller.controller_core import build_controller_core
from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_node_runtime import node_common
from ft_node_runtime.lockstep import LockstepNode, StepBuffer
from ft_scenario.model import Scenario


class ControllerNode(LockstepNode):
    """``ControllerCore`` in the lockstep graph."""

    def __init__(self, context: Context, scenario: Scenario | None = None) -> None:
        super().__init__(T.CONTROLLER_NODE, context, scenario)
        self.core = build_controller_core(self.scenario)
        self.samples: StepBuffer = StepBuffer(T.JOINT_STATES)
        self.desired: StepBuffer = StepBuffer(T.DESIRED_STATE)
        self.modes: StepBuffer = StepBuffer(T.SUPERVISOR_MODE)
        self.modes.put(-1, self.scenario.initial_mode())
        self.pub_command = self.contract_publisher(T.COMMANDS)
        self.pub_events = self.contract_publisher(T.EVENTS)  # FOREIGN_MESSAGE (ft_msgs_py.foreign)
        self.subscribe_samples(self.samples)
        self.subscribe_stepped(T.DESIRED_STATE, self.desired, convert.msg_to_desired)
        self.subscribe_stepped(T.SUPERVISOR_MODE, self.modes, convert.msg_to_mode)

    def advance(self) -> None:
        k = self.next_step
        while self.samples.has(k) and self.desired.has(k) and self.modes.has(k - 1):
            tau = self.core.compute(self.samples.pop(k), self.desired.pop(k), self.modes.pop(k - 1))
            self.publish_record(self.pub_command, self.wire.command(tau, k), tau)
            k = self.next_step = k + 1


def main(argv: list[str] | None = None) -> int:
    """Console entry ``ft_controller_node --ros-args --params-file FILE``."""
    return node_common.run_nodes(lambda ctx: [ControllerNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())

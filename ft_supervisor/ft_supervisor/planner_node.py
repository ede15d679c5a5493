"""The planner node: the desired joint state one step ahead.

Step k: with sample k (``/joint_states``) and mode k-1 (``/ft/supervisor/mode``; mode -1 is the
supervisor's initial mode, known from the scenario) it publishes ``/ft/desired_state`` for step k+1
(the nominal 4-5-6 motion, the emergency hold, the recovery polynomial, or the disabled robot's path).
On sample 0 it first publishes desired 0 (``desired(0, sample0, mode -1)``), then desired 1.

Parameters: ``scenario_file``, ``graph_nodes``, ``use_sim_time`` (see ``ft_node_runtime.lockstep``).
"""

from __future__ import annotations

import sys

from rclpy.context import Context

from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.layouts import DesiredState
from ft_node_runtime import node_common
from ft_node_runtime.lockstep import LockstepNode, StepBuffer
from ft_scenario.model import Scenario
from ft_supervisor.planner_core import build_planner_core


class PlannerNode(LockstepNode):
    """``PlannerCore`` in the lockstep graph."""

    def __init__(self, context: Context, scenario: Scenario | None = None) -> None:
        super().__init__(T.PLANNER_NODE, context, scenario)
        self.core = build_planner_core(self.scenario)
        self.samples: StepBuffer = StepBuffer(T.JOINT_STATES)
        self.modes: StepBuffer = StepBuffer(T.SUPERVISOR_MODE)
        self.modes.put(-1, self.scenario.initial_mode())
        self.pub_desired = self.contract_publisher(T.DESIRED_STATE)
        self.pub_events = self.contract_publisher(T.EVENTS)  # FOREIGN_MESSAGE (ft_msgs_py.foreign)
        self.subscribe_samples(self.samples)
        self.subscribe_stepped(T.SUPERVISOR_MODE, self.modes, convert.msg_to_mode)

    def publish_desired(self, desired: DesiredState) -> None:
        self.publish_record(self.pub_desired, self.wire.desired(desired), desired)

    def advance(self) -> None:
        k = self.next_step
        while self.samples.has(k) and self.modes.has(k - 1):
            sample, mode = self.samples.pop(k), self.modes.pop(k - 1)
            if k == 0:
                self.publish_desired(self.core.desired(0, sample, mode))
            self.publish_desired(self.core.desired(k + 1, sample, mode))
            k = self.next_step = k + 1


def main(argv: list[str] | None = None) -> int:
    """Console entry ``ft_planner_node --ros-args --params-file FILE``."""
    return node_common.run_nodes(lambda ctx: [PlannerNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())

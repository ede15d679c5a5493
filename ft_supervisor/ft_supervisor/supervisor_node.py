"""The supervisor node: failure detection, the recovery stages, the brake and active-set commands.

Step k: with sample k (``/joint_states``), truth k (``/ft/fault_truth``, with ``detection.method:
latency`` only: the momentum detector reads no truth and the node does not subscribe to it) and
command k-1 (``/effort_controller/commands``; zero before step 0) it publishes ``/ft/supervisor/mode`` k, the
decision that carries the brake and lock commands, the active set and torque weights and the recovery
stage and timeline (the planner's recovery polynomial starts from it). It also publishes each event
on ``/ft/events`` and ``/diagnostics`` (per-joint actuator health and the current stage) whenever the
stage or a health changes and every ``topics.DIAGNOSTICS_PERIOD_STEPS`` steps. The mode of step k
applies to the simulator and the controller from step k+1 and to the planner's desired state from
step k+2 (docs/ARCHITECTURE.md). With the momentum detector it publishes ``/ft/residuals`` k too.

Parameters: ``scenario_file``, ``graph_nodes``, ``use_sim_time`` (see ``ft_node_runtime.lockstep``).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.context import Context

from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.residuals import residual_msg
from ft_node_runtime import node_common
from ft_node_runtime.lockstep import LockstepNode, StepBuffer
from ft_scenario.model import Scenario
from ft_supervisor.supervisor_core import build_supervisor_core, health_from_mode


class SupervisorNode(LockstepNode):
    """``SupervisorCore`` in the lockstep graph."""

    def __init__(self, context: Context, scenario: Scenario | None = None) -> None:
        super().__init__(T.SUPERVISOR_NODE, context, scenario)
        self.core = build_supervisor_core(self.scenario)
        self.dt_ns = convert.step_time_ns(1, self.dt_s)
        self.samples: StepBuffer = StepBuffer(T.JOINT_STATES)
        self.truths: StepBuffer = StepBuffer(T.FAULT_TRUTH)
        self.commands: StepBuffer = StepBuffer(T.COMMANDS)
        self.pub_mode = self.contract_publisher(T.SUPERVISOR_MODE)
        self.pub_diag = self.contract_publisher(T.DIAGNOSTICS)
        self.pub_events = self.contract_publisher(T.EVENTS)
        self.pub_residuals = self.contract_publisher(T.RESIDUALS)
        self.reads_truth = self.core.needs_truth
        self.subscribe_samples(self.samples)
        if self.reads_truth:
            self.subscribe_stepped(T.FAULT_TRUTH, self.truths, convert.msg_to_truth)
        self.subscribe_commands(self.commands)

    def advance(self) -> None:
        k = self.next_step
        truths = self.reads_truth
        while (self.samples.has(k) and (not truths or self.truths.has(k))
               and (k == 0 or self.commands.has(k - 1))):
            tau_prev = np.zeros(self.n) if k == 0 else self.commands.pop(k - 1)
            sample = self.samples.pop(k)
            mode = self.core.update(sample, self.truths.pop(k) if truths else None, tau_prev)
            self.publish_record(self.pub_mode, self.wire.mode(mode), mode)
            row = self.core.residual_row()
            if row is not None:
                self.pub_residuals.publish(residual_msg(row))
            for event in self.core.pop_events():
                self.pub_events.publish(convert.event_msg(event))
            if self.core.diagnostics_due(mode, T.DIAGNOSTICS_PERIOD_STEPS):
                self.pub_diag.publish(convert.diagnostics_msg(
                    k * self.dt_ns, self.joint_names, health_from_mode(mode), mode.stage,
                    values=self.core.diagnostics_values(mode, sample)))
            k = self.next_step = k + 1


def main(argv: list[str] | None = None) -> int:
    """Console entry ``ft_supervisor_node --ros-args --params-file FILE``."""
    return node_common.run_nodes(lambda ctx: [SupervisorNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())

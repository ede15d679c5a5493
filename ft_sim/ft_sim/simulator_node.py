"""The simulator node: owns ``/clock``, publishes the plant's state each step, integrates in lockstep.

Step k: publish ``/clock`` t_k, ``/joint_states`` (sample k), ``/ft/fault_truth``, ``/ft/ee_pose`` and
the simulator's events; then wait for ``/effort_controller/commands`` k (a plain Float64MultiArray in
joint order, as ros2_control's JointGroupEffortController takes it), ``/ft/supervisor/mode`` k (whose
brake and lock fields are the brake commands) and ``/ft/desired_state`` k+1, and integrate
[t_k, t_{k+1}) with command k under mode k-1. After step N (= duration / dt) is published and
answered the run is complete (exit 0), or, with ``hold_at_end``, the node idles until SIGINT.

Lost peer: if the answers of a step are not all in within ``peer_timeout_s`` (wall), the simulator
brakes every joint to a standstill and holds it (``SimulatorCore.safe_stop``), publishes a
``PEER_TIMEOUT`` and a ``SAFE_STOP`` event and an ERROR ``/diagnostics`` naming the silent peer(s) (with
each actuator's health), and exits with ``EXIT_PEER_TIMEOUT`` (3). No sim time passes after the last
published step: the arm is held there.

Parameters: ``scenario_file``, ``graph_nodes``, ``use_sim_time`` (common), ``peer_timeout_s`` (1.0 s
wall), ``startup_timeout_s`` (60 s wall: every node of ``graph_nodes`` must report ready by then, else
exit 4), ``rate`` (0: as fast as the graph goes; R > 0: R x real time), ``hold_at_end`` (false),
``timing_file`` (optional JSON: steps and the lockstep loop's wall time), ``wait_for_nodes`` (outside
nodes that must also report ready on ``/ft/graph/ready`` before step 0, e.g. a test's observer).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from rclpy.context import Context

from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.codes import Event, Stage
from ft_node_runtime import node_common
from ft_node_runtime.lockstep import LockstepNode, StepBuffer, StepTiming
from ft_scenario.model import Scenario
from ft_sim.arm_view import build_arm_view, step_markers
from ft_sim.simulator_core import build_simulator_core


class SimulatorNode(LockstepNode):
    """The plant in the lockstep graph."""

    def __init__(self, context: Context, scenario: Scenario | None = None) -> None:
        super().__init__(T.SIMULATOR_NODE, context, scenario)
        self.peer_timeout_s = float(self.param("peer_timeout_s", 1.0))
        self.startup_timeout_s = float(self.param("startup_timeout_s", 60.0))
        self.rate = float(self.param("rate", 0.0))
        self.hold_at_end = bool(self.param("hold_at_end", False))
        self.timing_file = str(self.param("timing_file", ""))
        if not self.peer_timeout_s > 0:
            raise ValueError(f"peer_timeout_s: must be > 0 s (got {self.peer_timeout_s})")
        if self.rate < 0:
            raise ValueError(f"rate: must be >= 0 (0 = unpaced; got {self.rate})")
        self.core = build_simulator_core(self.scenario)
        self.num_steps = self.core.num_steps
        self.dt_ns = convert.step_time_ns(1, self.dt_s)
        self.pub_clock = self.contract_publisher(T.CLOCK)
        self.pub_joints = self.contract_publisher(T.JOINT_STATES)
        self.pub_truth = self.contract_publisher(T.FAULT_TRUTH)
        self.pub_ee = self.contract_publisher(T.EE_POSE)
        self.pub_events = self.contract_publisher(T.EVENTS)
        self.pub_diag = self.contract_publisher(T.DIAGNOSTICS)
        self.pub_markers = self.contract_publisher(T.ARM_MARKERS)
        self.view = build_arm_view(self.scenario)
        self.desired_now = None  # desired k of the step being published (None at step 0: never received)
        self.commands: StepBuffer = StepBuffer(T.COMMANDS)
        self.modes: StepBuffer = StepBuffer(T.SUPERVISOR_MODE)
        self.desired: StepBuffer = StepBuffer(T.DESIRED_STATE)
        self.subscribe_commands(self.commands)
        self.subscribe_stepped(T.SUPERVISOR_MODE, self.modes, convert.msg_to_mode)
        # desired k+1 is an answer of step k; desired 0 (sent before step 0) is the controller's, not ours
        self.subscribe_stepped(T.DESIRED_STATE, self.desired, convert.msg_to_desired, min_step=1)
        self.ready = node_common.ReadyListener(self)
        outside = [n for n in self.param("wait_for_nodes", [""]) if n]
        self.peers = [n for n in self.graph_nodes if n != T.SIMULATOR_NODE] + outside
        self.mode_prev = self.scenario.initial_mode()
        self.step_k = -1  # the step whose sample is out; -1 before the start
        self.published_at = 0.0
        self.created_at = time.monotonic()
        self.timing = StepTiming()
        self.complete = False
        self._last_wait_note = self.created_at
        self._last_tick = self.created_at  # wall time of the previous tick (a stall of our own)

    # --- the lockstep ---------------------------------------------------------------------------
    def _answered(self, k: int) -> bool:
        return self.commands.has(k) and self.modes.has(k) and self.desired.has(k + 1)

    def advance(self) -> None:
        while (self.step_k >= 0 and not self.complete and not self.finished and not self.stopping
               and self._answered(self.step_k)):
            k = self.step_k
            cmd = self.commands.pop(k)
            mode = self.modes.pop(k)
            self.desired_now = self.desired.pop(k + 1)
            if k >= self.num_steps:
                self._complete()
                return
            self.core.step(cmd, self.mode_prev)
            self.mode_prev = mode
            self.step_k = k + 1
            self.next_step = self.step_k
            self._publish_step()

    def _publish_step(self) -> None:
        k = self.step_k
        if self.rate > 0:
            due = self.timing.start_wall + k * self.dt_s / self.rate
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        sample = self.core.sample()
        truth = self.core.truth()
        ee = self.core.ee_pose()
        t_ns = k * self.dt_ns
        # the critical path first: the controller, supervisor and planner wait for these two
        wire = self.wire
        self.publish_record(self.pub_joints, wire.joint_states(sample), sample)
        self.publish_record(self.pub_truth, wire.fault_truth(truth), truth)
        self.pub_clock.publish(wire.clock(t_ns))
        self.pub_ee.publish(wire.ee_pose(ee, t_ns))
        for event in self.core.pop_events():
            self.pub_events.publish(convert.event_msg(event))
        markers = step_markers(self.view, sample, truth, self.mode_prev, self.desired_now)
        if markers is not None:
            self.pub_markers.publish(markers)
        self.published_at = time.monotonic()

    def _start(self) -> None:
        pace = f" at {self.rate:g}x real time" if self.rate else ""
        self.get_logger().info(f"graph ready ({', '.join(self.graph_nodes)}): running {self.num_steps} steps "
                               f"of {self.dt_s * 1e3:g} ms{pace}")
        self.timing.start_wall = time.perf_counter()
        self.step_k = 0
        self._publish_step()

    def _complete(self) -> None:
        self.complete = True
        self.timing.end_wall = time.perf_counter()
        self.timing.steps = self.num_steps
        self.pub_events.publish(convert.event_msg(
            convert.run_end_event(self.num_steps, self.dt_s, "graph", self.timing.loop_wall_s)))
        self._write_timing("complete")
        self.get_logger().info(f"run complete: {self.num_steps} steps in {self.timing.loop_wall_s:.3f} s")
        if not self.hold_at_end:
            self.finish(node_common.EXIT_OK)

    def _write_timing(self, status: str, **extra: Any) -> None:
        if not self.timing_file:
            return
        Path(self.timing_file).parent.mkdir(parents=True, exist_ok=True)
        data = {"status": status, "steps": self.timing.steps, "num_steps": self.num_steps,
                "loop_wall_s": self.timing.loop_wall_s, "dt_s": self.dt_s, **extra}
        Path(self.timing_file).write_text(json.dumps(data, indent=2) + "\n")

    # --- timeouts -------------------------------------------------------------------------------
    def tick(self) -> None:
        super().tick()
        if self.finished or self.complete:
            return
        now = time.monotonic()
        gap, self._last_tick = now - self._last_tick, now
        if self.step_k < 0:
            missing = self.ready.missing(self.peers)
            if self.readiness.reported and not missing:
                self._start()
            elif now - self.created_at > self.startup_timeout_s:
                unmet = self.readiness.unmet()
                self.get_logger().error(
                    f"graph not ready after {self.startup_timeout_s:g} s: not ready: {missing or 'none'}; "
                    f"own endpoints unmatched: {unmet or 'none'}")
                self.finish(node_common.EXIT_STARTUP_TIMEOUT)
            elif now - self._last_wait_note > 5.0:
                self._last_wait_note = now
                unmet = self.readiness.unmet()
                self.get_logger().info(f"waiting for ready: {missing or 'own endpoints'} {unmet}")
            return
        if gap > 0.5 * self.peer_timeout_s:  # this process itself did not run (stopped, starved)
            self.published_at += gap  # the peers' time to answer counts from when we run again
            self.get_logger().warning(
                f"{T.SIMULATOR_NODE} itself did not run for {gap:.2f} s at step {self.step_k} (stopped or "
                f"starved): the stall is the simulator's, not a peer's; the peers' timeout restarts")
        if now - self.published_at > self.peer_timeout_s:
            self._peer_timeout(now - self.published_at)

    def silent_peers(self) -> list[str]:
        """The peers whose answer to the current step is missing."""
        k = self.step_k
        out = []
        if not self.commands.has(k):
            out.append(f"{T.CONTROLLER_NODE} (no {T.COMMANDS} for step {k})")
        if not self.modes.has(k):
            out.append(f"{T.SUPERVISOR_NODE} (no {T.SUPERVISOR_MODE} for step {k})")
        if not self.desired.has(k + 1):
            out.append(f"{T.PLANNER_NODE} (no {T.DESIRED_STATE} for step {k + 1})")
        return out

    def _peer_timeout(self, waited_s: float) -> None:
        k = self.step_k
        peers = self.silent_peers()
        reason = (f"peer timeout at step {k} (t = {k * self.dt_s:.3f} s): no answer within "
                  f"{self.peer_timeout_s:g} s from {', '.join(peers)}")
        self.core.safe_stop(reason)
        t_ns = k * self.dt_ns
        self.pub_events.publish(convert.event_msg({
            "step": k, "time_s": round(k * self.dt_s, 9), "event": Event.PEER_TIMEOUT.name,
            "source": "simulator", "peers": [p.split(" ")[0] for p in peers],
            "timeout_s": self.peer_timeout_s, "waited_s": round(waited_s, 3)}))
        for event in self.core.pop_events():
            self.pub_events.publish(convert.event_msg(event))
        self.pub_diag.publish(convert.diagnostics_msg(
            t_ns, self.joint_names, self.core.locked_health(), Stage.SAFE_STOP, source=T.SIMULATOR_NODE,
            detail=f"{reason}; every joint braked and held (safe stop)"))
        self.timing.end_wall = time.perf_counter()
        self.timing.steps = k
        self._write_timing("peer_timeout", step=k, reason=reason)
        self.get_logger().error(f"{reason}: every joint braked and held; aborting the run")
        self.finish(node_common.EXIT_PEER_TIMEOUT)


def main(argv: list[str] | None = None) -> int:
    """Console entry ``ft_simulator_node --ros-args --params-file FILE``."""
    return node_common.run_nodes(lambda ctx: [SimulatorNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())

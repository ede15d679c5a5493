"""Codes shared by every node and core: recovery stages, events, actuator health, strategies.

Pure Python (no ROS): the cores use these too. The numeric values are what travels in the
Float64MultiArray layouts and in the MCAP log; never renumber an existing code.
"""

from __future__ import annotations

from enum import IntEnum


class Stage(IntEnum):
    """The recovery history of the paper's Fig. 3."""

    NORMAL = 0  # no failure known
    DRIFT = 1  # stage I: failed, not yet detected (known only in hindsight, from the detector's report)
    EMERGENCY = 2  # stage II: brake / redistribute torque, reconfigure
    RECOVERY = 3  # stage III: recovery polynomial back onto the path
    DEGRADED = 4  # after stage III: the disabled robot follows the original end-effector path
    SAFE_STOP = 5  # every joint braked (lost peer, invalid command, no recovery possible)
    REPOSITION = 6  # serial: brake released, the failed joint steered through the coupling to a new lock angle


class ActuatorHealth(IntEnum):
    """Per-joint actuator state, as reported on /diagnostics and /ft/fault_truth."""

    HEALTHY = 0
    PARTIAL = 1  # reduced effectiveness and/or torque limit
    FAILED = 2  # delivers zero torque (free-swinging)
    LOCKED = 3  # failed, braked to rest and locked: the plant is the reduced robot


class Event(IntEnum):
    """Discrete events of a run (the supervisor's and the simulator's)."""

    FAILURE_INJECTED = 1
    FAILURE_DETECTED = 2
    BRAKE_ENGAGED = 3
    JOINT_LOCKED = 4
    ACTIVE_SET_SWITCHED = 5
    EMERGENCY_END = 6
    RECOVERY_START = 7
    RECOVERY_END = 8
    PEER_TIMEOUT = 9
    INVALID_COMMAND = 10
    SAFE_STOP = 11
    RUN_END = 12  # the last step was answered: which runner, and the lockstep loop's wall time
    FOREIGN_MESSAGE = 40  # a message not from the graph's own node was rejected (ft_msgs_py.foreign)
    REPOSITION_START = 13  # serial: brake released, steering the failed joint to its target lock angle
    REPOSITION_END = 14  # serial: the steering ended, brake engaged again


class Strategy(IntEnum):
    """Where the recovery polynomial takes the end effector (paper Fig. 4)."""

    FAILURE_POINT = 0  # A -> B -> A': back to the point of failure, the rest of the path delayed
    REJOIN = 1  # A -> B -> C: onto a later point of the original path, on the original clock
    REPOSITION = 2  # serial: steer the failed joint to a lock angle that keeps the path feasible, then A'
    TRACK = 3  # serial: once the brake holds, blend onto the moving path on the original clock, no stop

    @classmethod
    def from_name(cls, name: str) -> Strategy:
        return cls[name.upper()]

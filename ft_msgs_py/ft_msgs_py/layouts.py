"""Labelled layouts of every Float64MultiArray of the graph, and the plain records they carry.

Pure Python + numpy (the cores use the records). A layout is an ordered list of named fields, each a
fixed number of float64 values; in a Float64MultiArray each field is one ``MultiArrayDimension``
(label = field name, size = field length, stride = field length), ``data_offset = 0``, and ``data``
is the fields concatenated in order. Integers (steps, codes) travel as exact floats; booleans as 0/1;
"not yet" times as -1 steps.

Joint vectors are in the robot's joint order (``joint_names`` of the scenario); every vector has all
``n`` joints, whatever is locked or passive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache, cached_property

import numpy as np

from ft_msgs_py.codes import Stage, Strategy


@dataclass(frozen=True)
class Layout:
    """Ordered (name, size) fields of one flat float64 array."""

    fields: tuple[tuple[str, int], ...]

    @cached_property
    def size(self) -> int:
        return sum(s for _, s in self.fields)

    @cached_property
    def _slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for name, size in self.fields:
            out[name] = slice(i, i + size)
            i += size
        return out

    def slices(self) -> dict[str, slice]:
        """name -> slice of the flat array (computed once per layout; do not modify)."""
        return self._slices

    def check(self, data: np.ndarray, what: str) -> None:
        if data.shape != (self.size,):
            raise ValueError(f"{what}: expected {self.size} values {self.fields}, got {data.shape}")


@cache
def supervisor_layout(n: int) -> Layout:
    """Layout of ``/ft/supervisor/mode`` (``SupervisorOutput``) for an n-joint robot."""
    return Layout(
        (
            ("step", 1),
            ("stage", 1),
            ("strategy", 1),
            ("failure_count", 1),
            ("failed", n),
            ("brake", n),
            ("lock", n),
            ("active", n),
            ("weights", n),
            ("failure_step", 1),
            ("detected_step", 1),
            ("emergency_end_step", 1),
            ("recovery_end_step", 1),
            ("target_path_time_s", 1),
            ("path_time_offset_s", 1),
            ("safe_stop", 1),
        )
    )


@cache
def desired_layout(n: int) -> Layout:
    """Layout of ``/ft/desired_state`` (``DesiredState``)."""
    return Layout(
        (
            ("step", 1),
            ("position", n),
            ("velocity", n),
            ("acceleration", n),
            ("controlled", n),
            ("path_time_s", 1),
            ("ee_pose", 3),
            ("ee_velocity", 3),
            ("ee_acceleration", 3),
        )
    )


@dataclass
class SupervisorOutput:
    """The supervisor's decision taken at ``step`` from the state of that step.

    Applies to the simulator (brake, lock) and to the controller from step + 1, and to the planner's
    desired state from step + 2 (see docs/LOCKSTEP.md). Step fields are -1 until they are known.
    ``failed``: actuators detected as failed; ``brake``: brake engaged; ``lock``: joints the simulator must
    hold locked from now on (forced if the brake has not stopped them); ``active``: the controlled
    (independent) joints; ``weights``: diagonal of the torque-distribution weight W (0 = no torque).
    A mode's arrays are never changed once the supervisor has returned it: while nothing but the step
    changes, the next mode shares them (``SupervisorCore.mode_unchanged``).
    """

    step: int
    stage: Stage
    strategy: Strategy
    failed: np.ndarray
    brake: np.ndarray
    lock: np.ndarray
    active: np.ndarray
    weights: np.ndarray
    failure_count: int = 0
    failure_step: int = -1
    detected_step: int = -1
    emergency_end_step: int = -1
    recovery_end_step: int = -1
    target_path_time_s: float = float("nan")
    path_time_offset_s: float = 0.0
    safe_stop: bool = False

    @classmethod
    def initial(cls, n: int, strategy: Strategy, active: np.ndarray | None = None) -> SupervisorOutput:
        """The decision in force before the supervisor's first message (step -1)."""
        act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        z = np.zeros(n, dtype=bool)
        return cls(-1, Stage.NORMAL, strategy, z.copy(), z.copy(), z.copy(), act, np.ones(n))

    def to_list(self) -> list[float]:
        """The values of ``supervisor_layout(n)`` in its order, as Python numbers (flags as bools)."""
        return [float(self.step), float(self.stage), float(self.strategy), float(self.failure_count),
                *self.failed.tolist(), *self.brake.tolist(), *self.lock.tolist(), *self.active.tolist(),
                *self.weights.tolist(),
                float(self.failure_step), float(self.detected_step), float(self.emergency_end_step),
                float(self.recovery_end_step), float(self.target_path_time_s), float(self.path_time_offset_s),
                float(self.safe_stop)]

    def to_array(self) -> np.ndarray:
        """The flat array of ``supervisor_layout(n)`` (``to_list``)."""
        return np.array(self.to_list(), dtype=float)

    @classmethod
    def from_array(cls, data: np.ndarray, n: int) -> SupervisorOutput:
        """The record of a flat ``supervisor_layout(n)`` array (the inverse of ``to_array``).

        Read in the layout's order in three blocks (the scalars as Python numbers, the four flag
        vectors from one comparison): about 4 us instead of 10 us field by field."""
        data = np.asarray(data, dtype=float)
        supervisor_layout(n).check(data, "/ft/supervisor/mode")
        step, stage, strategy, failure_count = data[:4].tolist()
        flags = data[4:4 + 4 * n] > 0.5  # failed, brake, lock, active
        (failure_step, detected_step, emergency_end_step, recovery_end_step, target_path_time_s,
         path_time_offset_s, safe_stop) = data[4 + 5 * n:].tolist()
        return cls(
            step=int(step),
            stage=_code(Stage, stage),
            strategy=_code(Strategy, strategy),
            failure_count=int(failure_count),
            failed=flags[:n],
            brake=flags[n:2 * n],
            lock=flags[2 * n:3 * n],
            active=flags[3 * n:],
            weights=data[4 + 4 * n:4 + 5 * n].copy(),
            failure_step=int(failure_step),
            detected_step=int(detected_step),
            emergency_end_step=int(emergency_end_step),
            recovery_end_step=int(recovery_end_step),
            target_path_time_s=target_path_time_s,
            path_time_offset_s=path_time_offset_s,
            safe_stop=safe_stop > 0.5,
        )


@dataclass
class DesiredState:
    """The planner's desired joint state for ``step`` (all n joints; ``controlled`` marks the joints the
    controller tracks) and the end-effector reference it came from (path time, pose, derivatives)."""

    step: int
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    controlled: np.ndarray
    path_time_s: float
    ee_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ee_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ee_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: ``to_array()``'s values where the planner made them with the record (its nominal blocks), else
    #: None; not an argument (``dataclasses.replace`` leaves it None), not compared
    flat: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def to_list(self) -> list[float]:
        """The values of ``desired_layout(n)`` in its order, as Python numbers (``controlled`` as bools)."""
        return [float(self.step), *self.position.tolist(), *self.velocity.tolist(), *self.acceleration.tolist(),
                *self.controlled.tolist(), float(self.path_time_s), *self.ee_pose.tolist(),
                *self.ee_velocity.tolist(), *self.ee_acceleration.tolist()]

    def to_array(self) -> np.ndarray:
        """The flat array of ``desired_layout(n)`` (``to_list``)."""
        return np.array(self.to_list(), dtype=float)

    @classmethod
    def from_array(cls, data: np.ndarray, n: int) -> DesiredState:
        """The record of a flat ``desired_layout(n)`` array; its vectors are views of one copy."""
        data = np.array(data, dtype=float)  # a copy: the record owns its values
        desired_layout(n).check(data, "/ft/desired_state")
        i = 1 + 4 * n
        return cls(
            step=int(data[0]),
            position=data[1:1 + n],
            velocity=data[1 + n:1 + 2 * n],
            acceleration=data[1 + 2 * n:1 + 3 * n],
            controlled=data[1 + 3 * n:i] > 0.5,
            path_time_s=float(data[i]),
            ee_pose=data[i + 1:i + 4],
            ee_velocity=data[i + 4:i + 7],
            ee_acceleration=data[i + 7:i + 10],
        )


_CODES: dict[type, dict[float, object]] = {}


def _code(kind: type, value: float):  # noqa: ANN202 -- returns a member of ``kind``
    """The member of the IntEnum ``kind`` whose value is ``value`` (a float from the array); a cached
    lookup, ``kind(int(value))`` (ValueError) for anything else."""
    table = _CODES.get(kind)
    if table is None:
        table = _CODES[kind] = {float(m): m for m in kind}
    member = table.get(value)
    return member if member is not None else kind(int(value))

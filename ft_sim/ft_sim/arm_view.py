"""What the arm looks like at a step: link segments, joints coloured by actuator health, brakes, the
end-effector trail and its reference, the stage as text. Pure numpy (no ROS).

One implementation for every view of the arm: the simulator node and the direct runner turn an
``ArmFrame`` into a ``visualization_msgs/MarkerArray`` (``ft_msgs_py.marker_cdr``), and ``ft animate``
draws the same frames with matplotlib.

Frames: world x right, y up (the plane of both robots), z out of the plane; lengths in metres.
Serial arm: base joint at the origin, link i along its own +x, joint angles relative (as
``ft_robot_models.planar_kinematics``). Five-bar: leg 1 based at A = (0, 0), leg 2 at
B = (base_separation_m, 0), each a 2R chain with relative angles (as ``ft_robot_models.fivebar``); the end
effector is leg 1's tip.

``ArmViewCore`` keeps the trails and says which steps carry a frame: every ``period_steps`` steps
(``MARKER_RATE_HZ`` of sim time), so a 1 kHz loop pays for a frame 30 times a second, not 1000.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.marker_cdr import (
    CUBE_LIST,
    DELETE,
    LINE_LIST,
    LINE_STRIP,
    SPHERE_LIST,
    TEXT_VIEW_FACING,
    MarkerSpec,
    encode_marker_array,
)
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_robot_models.planar_kinematics import PlanarChain
from ft_scenario.model import Robot, Scenario

#: Frames per second of sim time (markers in the log and on the live topic).
MARKER_RATE_HZ = 30.0
#: The longest trail kept [points] (at 30 Hz: 100 s of sim time); older points are dropped.
MAX_TRAIL_POINTS = 3000
#: RGBA per ``ActuatorHealth`` code: healthy green, partial amber, failed red, locked grey-blue.
HEALTH_RGBA = {0: (0.18, 0.70, 0.29, 1.0), 1: (0.98, 0.66, 0.10, 1.0), 2: (0.86, 0.12, 0.12, 1.0),
               3: (0.35, 0.42, 0.60, 1.0)}
HEALTH_NAMES = {0: "healthy", 1: "partial", 2: "failed", 3: "locked"}
LINK_RGBA = (0.22, 0.25, 0.32, 1.0)
BASE_RGBA = (0.45, 0.45, 0.45, 1.0)
BRAKE_RGBA = (0.05, 0.05, 0.05, 0.45)
TRAIL_RGBA = (0.12, 0.40, 0.85, 1.0)
REFERENCE_RGBA = (0.95, 0.45, 0.05, 0.9)
TEXT_RGBA = (0.1, 0.1, 0.1, 1.0)
#: Stage code -> the words of the paper's Fig. 3 (``ft_msgs_py.codes.Stage``).
STAGE_NAMES = {0: "normal", 1: "I drift", 2: "II emergency (brake)", 3: "III recovery", 4: "degraded (reduced robot)",
               5: "safe stop"}


@dataclass(frozen=True)
class ArmGeometry:
    """The planar arm as chains of points. ``chains``: per chain, the base point and the link lengths;
    ``joint_chain``: per joint (scenario order) its (chain, position in the chain)."""

    kind: str
    joint_names: tuple[str, ...]
    chain_bases: tuple[tuple[float, float], ...]
    chain_lengths: tuple[tuple[float, ...], ...]
    joint_chain: tuple[tuple[int, int], ...]

    @classmethod
    def from_robot(cls, robot: Robot) -> ArmGeometry:
        """From a validated scenario's ``robot`` section (serial or fivebar)."""
        names = tuple(robot.joint_names)
        lengths = tuple(float(v) for v in robot.lengths_m)
        if robot.kind == "serial":
            return cls("serial", names, ((0.0, 0.0),), (lengths,), tuple((0, i) for i in range(len(names))))
        if robot.kind == "fivebar":
            bx = float(robot.base_separation_m)
            return cls("fivebar", names, ((0.0, 0.0), (bx, 0.0)), (lengths[0:2], lengths[2:4]),
                       ((0, 0), (0, 1), (1, 0), (1, 1)))
        raise ValueError(f"robot.kind: unknown robot kind {robot.kind!r}")

    @property
    def reach_m(self) -> float:
        """The longest chain's length plus its base's distance from the origin [m] (for sizes)."""
        return max(math.hypot(*b) + sum(ls) for b, ls in zip(self.chain_bases, self.chain_lengths, strict=True))

    def chain_joints(self, c: int) -> tuple[int, ...]:
        """The joint indices of chain ``c``, base first."""
        return self._chain_joints[c]

    @cached_property
    def _chain_joints(self) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(j for j, (cc, _) in enumerate(self.joint_chain) if cc == c)
                     for c in range(len(self.chain_bases)))

    @cached_property
    def chains(self) -> tuple[PlanarChain, ...]:
        """The kinematics of each chain."""
        return tuple(PlanarChain(lengths, base) for base, lengths in zip(self.chain_bases, self.chain_lengths,
                                                                          strict=True))

    def chain_points(self, q: Sequence[float]) -> list[np.ndarray]:
        """Per chain its points (base, joints..., tip) [m], (len + 1, 2) each, for joint angles q [rad]
        (non-finite angles give non-finite points)."""
        ql = [float(v) for v in q]
        return [chain.joint_positions([ql[j] for j in joints], validate=False)
                for joints, chain in zip(self._chain_joints, self.chains, strict=True)]

    def joint_points(self, chains: Sequence[np.ndarray]) -> np.ndarray:
        """(n, 2): where each joint sits [m]."""
        return np.array([chains[c][i] for c, i in self.joint_chain])

    def tip(self, chains: Sequence[np.ndarray]) -> np.ndarray:
        """The end effector (the first chain's tip) [m]."""
        return chains[0][-1].copy()


@dataclass(frozen=True)
class ArmFrame:
    """The arm at one step: everything a view draws. Arrays in metres (world x, y)."""

    step: int
    time_s: float
    segments: np.ndarray  # (m, 2, 2) link start and end points
    joints: np.ndarray  # (n, 2)
    health: tuple[int, ...]  # ActuatorHealth code per joint
    brake: tuple[bool, ...]  # brake engaged per joint (the mode the plant applies at this step)
    bases: np.ndarray  # (b, 2)
    trail: np.ndarray  # (p, 2) end-effector positions of the frames so far, this one last
    reference: np.ndarray  # (r, 2) the planner's end-effector references of the frames so far
    stage: int
    text: str
    text_xy: tuple[float, float]
    size_m: float  # the arm's reach: views scale line widths and markers by it


class ArmViewCore:
    """Builds an ``ArmFrame`` every ``period_steps`` steps and keeps the trails between them."""

    def __init__(self, robot: Robot, dt_s: float, rate_hz: float = MARKER_RATE_HZ) -> None:
        if not (rate_hz > 0 and dt_s > 0):
            raise ValueError(f"ArmViewCore: rate_hz and dt_s must be > 0 (got {rate_hz}, {dt_s})")
        self.geometry = ArmGeometry.from_robot(robot)
        self.dt_s = float(dt_s)
        self.period_steps = max(1, int(round(1.0 / (rate_hz * dt_s))))
        self._trail = _Trail()
        self._reference = _Trail()
        reach = self.geometry.reach_m
        xs = [b[0] for b in self.geometry.chain_bases]
        self._text_xy = (0.5 * (min(xs) + max(xs)), 1.15 * reach)
        self._bases = np.array(self.geometry.chain_bases)
        self._reach = reach

    def due(self, step: int) -> bool:
        """Whether ``step`` carries a frame."""
        return step % self.period_steps == 0

    def frame(self, step: int, position: Sequence[float], health: Sequence[int], brake: Sequence[bool],
              stage: int, reference_xy: Sequence[float] | None) -> ArmFrame:
        """The frame of ``step``: measured joint angles [rad], actuator health (truth), the brakes the
        plant applies over the step, the supervisor's stage and the planner's end-effector reference
        [m] for this step (None or non-finite: no reference point). Appends to the trails."""
        geo = self.geometry
        q = np.asarray(position, dtype=float).tolist()
        chains = geo.chain_points(q)
        segments = np.concatenate([np.stack((pts[:-1], pts[1:]), axis=1) for pts in chains])
        tip = geo.tip(chains)
        if math.isfinite(tip[0]) and math.isfinite(tip[1]):
            self._trail.append(tip[0], tip[1])
        if reference_xy is not None and math.isfinite(reference_xy[0]) and math.isfinite(reference_xy[1]):
            self._reference.append(reference_xy[0], reference_xy[1])
        health_t = tuple(map(int, health.tolist() if isinstance(health, np.ndarray) else health))
        brake_t = tuple(map(bool, brake.tolist() if isinstance(brake, np.ndarray) else brake))
        return ArmFrame(step, step * self.dt_s, segments, geo.joint_points(chains), health_t, brake_t,
                        self._bases, self._trail.points(), self._reference.points(), int(stage),
                        frame_text(step * self.dt_s, int(stage), geo.joint_names, health_t, brake_t),
                        self._text_xy, self._reach)



class _Trail:
    """Up to ``MAX_TRAIL_POINTS`` (x, y) points [m], the oldest dropped first."""

    def __init__(self) -> None:
        self._buf = np.empty((MAX_TRAIL_POINTS, 2))
        self._n = 0

    def append(self, x: float, y: float) -> None:
        if self._n == MAX_TRAIL_POINTS:
            self._buf[:-1] = self._buf[1:]
            self._n -= 1
        self._buf[self._n] = (x, y)
        self._n += 1

    def points(self) -> np.ndarray:
        """A copy of the points, oldest first, (p, 2)."""
        return self._buf[:self._n].copy()


def frame_text(time_s: float, stage: int, names: Sequence[str], health: Sequence[int],
               brake: Sequence[bool]) -> str:
    """'t = 4.733 s | stage: II emergency (brake) | phi3 failed, braked' (the unhealthy joints)."""
    parts = [f"t = {time_s:.3f} s", f"stage: {STAGE_NAMES.get(stage, str(stage))}"]
    joints = [f"{n} {HEALTH_NAMES.get(h, str(h))}{', braked' if b else ''}"
              for n, h, b in zip(names, health, brake, strict=True) if h or b]
    if joints:
        parts.append("; ".join(joints))
    return " | ".join(parts)


#: Marker namespaces of ``frame_markers`` (one id each), so that a viewer can toggle them one by one.
MARKER_NAMESPACES = ("ft_arm/links", "ft_arm/joints", "ft_arm/brakes", "ft_arm/bases", "ft_arm/ee_path",
                     "ft_arm/reference", "ft_arm/stage")


def frame_markers(frame: ArmFrame) -> list[MarkerSpec]:
    """The MarkerArray of a frame (``ft_msgs_py.marker_cdr``): links (LINE_LIST), joints coloured by
    health (SPHERE_LIST), braked joints as dark halos (SPHERE_LIST; DELETE while none), bases
    (CUBE_LIST), the end-effector path and the planner's reference (LINE_STRIPs; DELETE below two
    points), the stage (TEXT_VIEW_FACING). Sizes scale with the arm's reach."""
    s = frame.size_m
    ns = MARKER_NAMESPACES
    braked = frame.joints[np.asarray(frame.brake, dtype=bool)]

    def strip(name: str, points: np.ndarray, width: float, rgba: tuple[float, ...]) -> MarkerSpec:
        if len(points) < 2:
            return MarkerSpec(name, 0, LINE_STRIP, DELETE)
        return MarkerSpec(name, 0, LINE_STRIP, scale=(width, 0.0, 0.0), color=rgba, points=points)

    return [
        MarkerSpec(ns[0], 0, LINE_LIST, scale=(0.025 * s, 0.0, 0.0), color=LINK_RGBA,
                   points=frame.segments.reshape(-1, 2)),
        MarkerSpec(ns[1], 0, SPHERE_LIST, scale=(0.06 * s,) * 3, color=HEALTH_RGBA[0], points=frame.joints,
                   colors=np.array([HEALTH_RGBA.get(h, HEALTH_RGBA[2]) for h in frame.health])),
        (MarkerSpec(ns[2], 0, SPHERE_LIST, scale=(0.11 * s,) * 3, color=BRAKE_RGBA, points=braked)
         if len(braked) else MarkerSpec(ns[2], 0, SPHERE_LIST, DELETE)),
        MarkerSpec(ns[3], 0, CUBE_LIST, scale=(0.08 * s, 0.08 * s, 0.02 * s), color=BASE_RGBA, points=frame.bases),
        strip(ns[4], frame.trail, 0.008 * s, TRAIL_RGBA),
        strip(ns[5], frame.reference, 0.005 * s, REFERENCE_RGBA),
        MarkerSpec(ns[6], 0, TEXT_VIEW_FACING, position=(*frame.text_xy, 0.0), scale=(0.0, 0.0, 0.06 * s),
                   color=TEXT_RGBA, text=frame.text),
    ]


#: The frame every marker is in (no /tf: a viewer's fixed or display frame is set to this name).
MARKER_FRAME = "world"


def build_arm_view(scenario: Scenario) -> ArmViewCore:
    """The view of the scenario's robot at the scenario's step."""
    return ArmViewCore(scenario.robot, scenario.run.dt_s)


def step_markers(view: ArmViewCore, sample: JointSample, truth: FaultTruth, mode_prev: SupervisorOutput,
                 desired: DesiredState | None) -> bytes | None:
    """The MarkerArray (CDR bytes) of the step of ``sample``, or None on a step without a frame.

    What both runners pass at step k (the lockstep of docs/ARCHITECTURE.md): sample k, truth k, mode
    k-1 (the brakes the plant applies over [t_k, t_k+1)) and desired k (None at step 0: the simulator
    never receives desired 0), so the graph and the direct runner log the same markers."""
    if not view.due(sample.step):
        return None
    ref = None if desired is None else desired.ee_pose[:2]
    frame = view.frame(sample.step, sample.position, truth.health, mode_prev.brake, int(mode_prev.stage), ref)
    return encode_marker_array(frame_markers(frame), sample.step * int(round(view.dt_s * 1e9)), MARKER_FRAME)

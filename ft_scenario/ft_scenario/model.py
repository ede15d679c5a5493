"""The typed scenario: one frozen dataclass per section, and the schema in the same place.

Each leaf field carries its spec (``F``: kind, default, check) in its dataclass metadata; the validator
(``ft_scenario.scenario``) walks these classes, so a field's type, default and range are written once.
Lists are tuples (a scenario is immutable and hashable). Units are in the field names (_s, _m, _deg,
_nm ...). ``Scenario`` also carries the values derived from its fields (steps, onset steps, the initial
active set and mode), so that no reader recomputes them. Build one with ``ft_scenario.scenario``'s
``load_scenario`` / ``validate_scenario``: the constructors here do not validate.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from functools import cache, cached_property
from typing import Any

GAIN_SETS: dict[str, tuple[float, float, float]] = {
    # (Kv, Kp, KI) of the paper; poles of s^3 + Kv s^2 + Kp s + KI
    "I": (15.0, 74.0, 120.0),  # -4, -5, -6
    "II": (30.0, 299.0, 990.0),  # -9, -10, -11
    "III": (60.0, 1199.0, 7980.0),  # -19, -20, -21
}

SERIAL_JOINTS = ["phi1", "phi2", "phi3", "phi4"]
FIVEBAR_JOINTS = ["leg1_phi1", "leg1_phi2", "leg2_phi1", "leg2_phi2"]

#: Defaults that depend on ``robot.kind`` (they replace the F default of the robot's field).
ROBOT_DEFAULTS: dict[str, dict[str, Any]] = {
    "serial": {
        "joint_names": SERIAL_JOINTS,
        "lengths_m": [1.0, 1.0, 1.0, 1.0],
        "izz_kgm2": [0.05, 0.03, 0.02, 0.075],
        "masses_kg": None,
        "com_fraction": [0.5, 0.5, 0.5, 0.5],
        "base_separation_m": None,
        "leg2_elbow": None,
    },
    "fivebar": {
        "joint_names": FIVEBAR_JOINTS,
        "lengths_m": [1.0, 0.8, 1.0, 0.8],
        "izz_kgm2": [0.25, 0.1, 0.25, 0.1],
        "masses_kg": None,
        "com_fraction": [0.5, 0.5, 0.5, 0.5],
        "base_separation_m": 0.5,
        "leg2_elbow": 1,
    },
}

TRAJECTORY_DEFAULTS: dict[str, dict[str, Any]] = {
    "serial": {"joints": SERIAL_JOINTS, "start_deg": [0.0, 0.0, 0.0, 0.0], "end_deg": [30.0, 20.0, 60.0, 20.0]},
    "fivebar": {"joints": ["leg1_phi1", "leg1_phi2"], "start_deg": [120.0, -90.0], "end_deg": [60.0, -30.0]},
}


# --- field specs and checks -------------------------------------------------------------------
@dataclass(frozen=True)
class F:
    """One leaf field: kind is 'float', 'int', 'bool', 'str', 'floats' (list), 'strs' (list), 'gains'."""

    kind: str
    default: Any = None
    check: Callable[[Any], str | None] | None = None
    nullable: bool = False
    choices: tuple[str, ...] = ()


def _positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def _nonneg(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def _all_positive(v: Sequence[float]) -> str | None:
    return None if all(x > 0 for x in v) else "every value must be > 0"


def _all_nonneg(v: Sequence[float]) -> str | None:
    return None if all(x >= 0 for x in v) else "every value must be >= 0"


def _filter_gain(v: float) -> str | None:
    return None if 0 <= v <= 1000 else "must be within [0, 1000]"


def _fraction(v: float) -> str | None:
    return None if 0.0 <= v <= 1.0 else "must be within [0, 1]"


def _fractions(v: Sequence[float]) -> str | None:
    return None if all(0.0 < x < 1.0 for x in v) else "every value must be within (0, 1)"


def _error_fraction(v: float) -> str | None:
    return None if -0.9 < v < 0.9 else "must be within (-0.9, 0.9)"


def _step(v: float) -> str | None:
    return None if 0 < v <= 0.1 else "must be within (0, 0.1]"


def _elbow(v: int) -> str | None:
    return None if v in (-1, 1) else "must be -1 or 1"


def _observer_gain(v: float) -> str | None:
    return None if 0 < v <= 1000 else "must be within (0, 1000]"


def leaf(kind: str, default: Any = None, check: Callable[[Any], str | None] | None = None, *,
         nullable: bool = False, choices: tuple[str, ...] = ()) -> Any:
    """A dataclass field with its spec; the dataclass default is the spec's (lists as tuples)."""
    spec = F(kind, default, check, nullable, choices)
    return field(default=tuple(default) if isinstance(default, list) else default, metadata={"spec": spec})


def section(cls: type) -> Any:
    """A dataclass field holding a nested section."""
    return field(default_factory=cls, metadata={"section": cls})


Floats = tuple[float, ...]


# --- the sections -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Robot:
    """The robot: geometry [m], inertia [kg m^2] (masses [kg], None: from the link geometry), limits."""

    kind: str = leaf("str", "serial", choices=("serial", "fivebar"))
    joint_names: tuple[str, ...] = leaf("strs")
    lengths_m: Floats = leaf("floats", check=_all_positive)
    izz_kgm2: Floats = leaf("floats", check=_all_positive)
    masses_kg: Floats | None = leaf("floats", check=_all_positive, nullable=True)
    com_fraction: Floats = leaf("floats", check=_fractions)
    gravity_m_s2: float = leaf("float", 9.81, check=_nonneg)
    base_separation_m: float | None = leaf("float", check=_positive, nullable=True)
    leg2_elbow: int | None = leaf("int", nullable=True, check=_elbow)
    torque_limits_nm: Floats | None = leaf("floats", check=_all_positive, nullable=True)
    viscous_friction_nms_per_rad: Floats | None = leaf("floats", check=_all_nonneg, nullable=True)
    coulomb_friction_nm: Floats | None = leaf("floats", check=_all_nonneg, nullable=True)

    @property
    def n(self) -> int:
        """The number of joints."""
        return len(self.joint_names)


@dataclass(frozen=True)
class Run:
    """The simulated run: step [s], integrator substeps per step, duration [s] (filled when loaded)."""

    dt_s: float = leaf("float", 0.001, check=_step)
    substeps: int = leaf("int", 1, check=_positive)
    duration_s: float | None = leaf("float", check=_positive, nullable=True)

    @property
    def num_steps(self) -> int:
        """Steps of ``dt_s`` in the run (the simulator publishes num_steps + 1 states, 0 .. num_steps)."""
        return int(round(float(self.duration_s) / float(self.dt_s)))

    @property
    def dt_ns(self) -> int:
        """The step [ns] (the /clock and stamp period)."""
        return int(round(self.dt_s * 1e9))

    def steps(self, seconds: float) -> int:
        """``seconds`` as a whole number of steps: round(seconds / dt_s), the one rounding rule of a run."""
        return int(round(seconds / self.dt_s))


@dataclass(frozen=True)
class Trajectory:
    """The nominal motion: a 4-5-6 polynomial of ``joints`` from start to end [deg] over duration [s]."""

    duration_s: float = leaf("float", 10.0, check=_positive)
    joints: tuple[str, ...] = leaf("strs")
    start_deg: Floats = leaf("floats")
    end_deg: Floats = leaf("floats")


@dataclass(frozen=True)
class ModelError:
    """The controller's model error: inertia, centre-of-mass position and mass scaled by 1 + error."""

    inertia: float = leaf("float", 0.0, check=_error_fraction)
    com: float = leaf("float", 0.0, check=_error_fraction)
    mass: float = leaf("float", 0.0, check=_error_fraction)


@dataclass(frozen=True)
class Gains:
    """Explicit PID gains: one value for every joint, or one per joint."""

    kv: float | Floats
    kp: float | Floats
    ki: float | Floats


@dataclass(frozen=True)
class Controller:
    """Computed torque + PID: ``gains`` is a named set (I, II, III) or ``Gains``."""

    gains: str | Gains = leaf("gains", "I")
    model_error: ModelError = section(ModelError)
    reset_integral_on_switch: bool = leaf("bool", True)
    # five-bar: epsilon of the homogeneous term (I - G+ G) epsilon of eq. 3, one value per joint [N m]
    distribution_epsilon_nm: Floats | None = leaf("floats", nullable=True)


@dataclass(frozen=True)
class Fault:
    """One actuator failure: full (no torque) or partial (``effectiveness`` of the command, capped at
    ``torque_limit_nm``) from ``time_s`` on."""

    joint: str = leaf("str")
    time_s: float = leaf("float")
    kind: str = leaf("str", "full", choices=("full", "partial"))
    effectiveness: float = leaf("float", 0.0, check=_fraction)
    torque_limit_nm: float = leaf("float", math.inf, check=_positive)


@dataclass(frozen=True)
class ModelUncertainty:
    """The momentum detector's declared model uncertainty (fractions)."""

    inertia: float = leaf("float", 0.1, check=_nonneg)
    com: float = leaf("float", 0.05, check=_nonneg)
    mass: float = leaf("float", 0.0, check=_nonneg)


@dataclass(frozen=True)
class Detection:
    """Failure detection: the oracle after ``latency_s`` (latency) or the momentum-residual detector."""

    method: str = leaf("str", "latency", choices=("latency", "momentum"))
    latency_s: float = leaf("float", 0.2, check=_nonneg)
    # momentum: the generalized-momentum residual (docs/DECISIONS.md, "Detection and stages")
    observer_gain_per_s: float = leaf("float", 100.0, check=_observer_gain)
    model_uncertainty: ModelUncertainty = section(ModelUncertainty)
    noise_sigmas: float = leaf("float", 5.0, check=_positive)
    # the alarm statistic: the residual through a second low-pass of this gain (0: the residual itself)
    alarm_filter_per_s: float = leaf("float", 0.0, check=_filter_gain)
    threshold_floor_nm: float = leaf("float", 0.2, check=_nonneg)
    debounce_steps: int = leaf("int", 3, check=_positive)
    max_unexplained: float = leaf("float", 0.5, check=_fraction)
    full_failure_below: float = leaf("float", 0.3, check=_fraction)
    effectiveness_window_s: float = leaf("float", 0.03, check=_positive)
    isolation_timeout_s: float = leaf("float", 0.05, check=_positive)
    settle_s: float = leaf("float", 0.005, check=_nonneg)
    # isolation on the residual of the model whose parameter error is fitted online (docs/DECISIONS.md)
    parameter_fit: str = leaf("str", "auto", choices=("auto", "always", "never"))  # auto: the five-bar
    parameter_fit_delay_s: float = leaf("float", 0.05, check=_nonneg)
    # the alarm also by the windowed slope test on the unfiltered momentum mismatch (docs/DECISIONS.md)
    ramp_test: str = leaf("str", "always", choices=("auto", "always", "never"))  # auto: with velocity noise only


@dataclass(frozen=True)
class Recovery:
    """What happens after a detected failure (docs/DECISIONS.md, "Recovery")."""

    # track (serial): follow the moving path with the locked arm once the brake holds (track_recovery)
    strategy: str = leaf("str", "failure_point", choices=("failure_point", "rejoin", "reposition", "track"))
    # serial: follow (x, y, phi) 'pose', (x, y) 'position', or 'auto': the pose where feasible
    task: str = leaf("str", "auto", choices=("pose", "position", "auto"))
    # the recovery polynomial's longest duration when stretched for robot.torque_limits_nm [s]
    max_recovery_s: float = leaf("float", 2.0, check=_positive)
    # strategy reposition: longest steering of the failed joint [s], the reach margin the new lock
    # angle must leave along the rest of the path [m], the weakest coupling accepted [-]
    reposition_max_s: float = leaf("float", 1.5, check=_positive)
    reposition_margin_m: float = leaf("float", 0.05, check=_nonneg)
    min_coupling: float = leaf("float", 0.05, check=_positive)
    # strategy reposition: if no lock angle keeps the path from the failure point, rejoin later
    reposition_rejoin: bool = leaf("bool", True)
    emergency_s: float = leaf("float", 0.1, check=_positive)
    recovery_s: float = leaf("float", 0.5, check=_positive)
    rejoin_lead_s: float = leaf("float", 0.0, check=_nonneg)
    emergency_reference: str = leaf("str", "hold", choices=("hold", "decelerate"))
    # strategy track: the largest joint acceleration the blend onto the moving path adds [rad/s^2]
    track_max_accel_rad_s2: float = leaf("float", 2.0, check=_positive)
    min_active_set_condition: float = leaf("float", 50.0, check=_positive)
    # a detected partial failure is compensated (command / effectiveness) down to this effectiveness
    partial_min_effectiveness: float = leaf("float", 0.3, check=_fraction)
    # ... and handled as a full failure once its compensated command stays at the torque limit this long
    partial_saturation_s: float = leaf("float", 0.02, check=_positive)


@dataclass(frozen=True)
class Brake:
    """The joint brake: viscous [N m s/rad] up to max torque [N m]; locked below lock speed [rad/s]."""

    viscous_nms_per_rad: float = leaf("float", 1.0e5, check=_positive)
    max_torque_nm: float = leaf("float", 100.0, check=_positive)
    lock_speed_rad_s: float = leaf("float", 1.0e-3, check=_positive)


@dataclass(frozen=True)
class Sensors:
    """Encoder noise (std) [rad], [rad/s], quantum [rad] and the noise seed."""

    position_noise_std_rad: float = leaf("float", 0.0, check=_nonneg)
    velocity_noise_std_rad_s: float = leaf("float", 0.0, check=_nonneg)
    position_quantum_rad: float = leaf("float", 0.0, check=_nonneg)
    seed: int = leaf("int", 0)


@dataclass(frozen=True)
class Success:
    """The bounds a run must meet to be a success [m]."""

    final_ee_error_m: float = leaf("float", 0.01, check=_positive)
    rms_ee_error_after_recovery_m: float = leaf("float", 0.01, check=_positive)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with every default filled in, and its derived values."""

    name: str = leaf("str", "")
    description: str = leaf("str", "")
    robot: Robot = section(Robot)
    run: Run = section(Run)
    trajectory: Trajectory = section(Trajectory)
    controller: Controller = section(Controller)
    faults: tuple[Fault, ...] = field(default=(), metadata={"faults": Fault})
    detection: Detection = section(Detection)
    recovery: Recovery = section(Recovery)
    brake: Brake = section(Brake)
    sensors: Sensors = section(Sensors)
    success: Success = section(Success)

    # --- derived values (computed once, on first use) ----------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def n(self) -> int:
        """The number of joints."""
        return len(self.robot.joint_names)

    @property
    def dt_s(self) -> float:
        return self.run.dt_s

    @property
    def num_steps(self) -> int:
        """Steps of the run (``Run.num_steps``)."""
        return self.run.num_steps

    def steps(self, seconds: float) -> int:
        """``seconds`` in steps of the run (``Run.steps``)."""
        return self.run.steps(seconds)

    @cached_property
    def onset_steps(self) -> tuple[int, ...]:
        """Per fault (in order), the first control step it acts on: round(time_s / dt_s)."""
        return tuple(self.run.steps(f.time_s) for f in self.faults)

    @cached_property
    def fault_joints(self) -> tuple[int, ...]:
        """Per fault (in order), the index of its joint in ``robot.joint_names``."""
        return tuple(self.robot.joint_names.index(f.joint) for f in self.faults)

    @cached_property
    def trajectory_indices(self) -> tuple[int, ...]:
        """The indices of ``trajectory.joints`` in ``robot.joint_names``."""
        return tuple(self.robot.joint_names.index(j) for j in self.trajectory.joints)

    @cached_property
    def initial_active(self) -> tuple[bool, ...]:
        """Per joint, whether it is controlled before any failure: the trajectory's joints."""
        return tuple(j in self.trajectory.joints for j in self.robot.joint_names)

    def initial_mode(self) -> Any:
        """Mode -1, the supervisor's decision in force before its first message (a new
        ``ft_msgs_py.layouts.SupervisorOutput``): no failure, the initial active set, unit weights."""
        import numpy as np  # noqa: PLC0415

        from ft_msgs_py.codes import Strategy  # noqa: PLC0415
        from ft_msgs_py.layouts import SupervisorOutput  # noqa: PLC0415

        return SupervisorOutput.initial(self.n, Strategy.from_name(self.recovery.strategy),
                                        np.array(self.initial_active))

    def to_dict(self) -> dict[str, Any]:
        """The plain-data form (dicts, lists): what ``scenario.yaml`` holds and the hashes read."""
        return to_plain(self)

    def sha256(self) -> str:
        """SHA-256 (hex) of the filled scenario as canonical JSON: a campaign point's id, the key of
        the summary inputs a log carries."""
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()


def canonical_json(tree: Any) -> str:
    """Plain data as JSON with sorted keys and no spaces: the text the scenario hashes are taken of."""
    return json.dumps(tree, sort_keys=True, separators=(",", ":"))


# --- plain data <-> typed ---------------------------------------------------------------------
def to_plain(value: Any) -> Any:
    """``value`` with dataclasses as dicts (field order) and tuples as lists; mappings recursed."""
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, Mapping):
        return {k: to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    return value


@cache
def _plan(cls: type) -> tuple[tuple[str, type | None, type | None], ...]:
    """Per field of ``cls``: (name, section class, list item class)."""
    return tuple((f.name, f.metadata.get("section"), f.metadata.get("faults")) for f in fields(cls))


def from_plain(cls: type, tree: Mapping[str, Any]) -> Any:
    """The ``cls`` instance of an already validated and filled plain tree (no checks made here)."""
    kwargs: dict[str, Any] = {}
    for name, sub, item in _plan(cls):
        value = tree[name]
        if sub is not None:
            value = from_plain(sub, value)
        elif item is not None:
            value = tuple(from_plain(item, x) for x in value)
        elif isinstance(value, Mapping):  # explicit gains
            value = Gains(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def schema_of(cls: type) -> dict[str, Any]:
    """The nested spec tree of a section class: field -> ``F``, a nested dict, or "FAULT_LIST"."""
    out: dict[str, Any] = {}
    for f in fields(cls):
        if "section" in f.metadata:
            out[f.name] = schema_of(f.metadata["section"])
        elif "faults" in f.metadata:
            out[f.name] = "FAULT_LIST"
        else:
            out[f.name] = f.metadata["spec"]
    return out

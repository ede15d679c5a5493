"""Topic names, message types and QoS profiles of the graph: the one place that names them.

The lockstep topics are reliable, keep-last with a deep queue and volatile: nothing may be dropped
(every step's message is consumed exactly once), and a subscriber outside the lockstep (the recorder,
an observer) may fall behind by up to ``LOCKSTEP_DEPTH`` messages -- about two paper runs -- without
losing any. ``/clock`` is reliable with the same depth (compatible with the best-effort depth-1
subscription that ``use_sim_time`` makes; with depth 1 a recorder stalled for 3 s lost 1,515 of them).
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
COMMANDS = "/effort_controller/commands"
FAULT_TRUTH = "/ft/fault_truth"
EE_POSE = "/ft/ee_pose"
DESIRED_STATE = "/ft/desired_state"
SUPERVISOR_MODE = "/ft/supervisor/mode"
EVENTS = "/ft/events"
DIAGNOSTICS = "/diagnostics"
ARM_MARKERS = "/ft/arm_markers"
RESIDUALS = "/ft/residuals"  # the momentum detector's residual, bound and alarms (detection.method: momentum)

LOCKSTEP_DEPTH = 20000

LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=LOCKSTEP_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=LOCKSTEP_DEPTH,  # the writer keeps what a stalled recorder has not yet acknowledged (was 1)
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The arm's markers (``ft_sim.arm_view``, 30 per second of sim time): reliable, a recorder may fall
#: 1000 messages (about 33 s of sim time) behind without losing one.
MARKER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


@dataclass(frozen=True)
class TopicInfo:
    """A topic of the graph: its name, ROS type ('pkg/msg/Type'), QoS, and which node publishes it."""

    name: str
    type_name: str
    qos: QoSProfile
    publisher: str


TOPICS: tuple[TopicInfo, ...] = (
    TopicInfo(CLOCK, "rosgraph_msgs/msg/Clock", CLOCK_QOS, "ft_simulator"),
    TopicInfo(JOINT_STATES, "sensor_msgs/msg/JointState", LOCKSTEP_QOS, "ft_simulator"),
    TopicInfo(FAULT_TRUTH, "std_msgs/msg/Float64MultiArray", LOCKSTEP_QOS, "ft_simulator"),
    TopicInfo(EE_POSE, "geometry_msgs/msg/PoseStamped", LOCKSTEP_QOS, "ft_simulator"),
    TopicInfo(COMMANDS, "std_msgs/msg/Float64MultiArray", LOCKSTEP_QOS, "ft_controller"),
    TopicInfo(SUPERVISOR_MODE, "std_msgs/msg/Float64MultiArray", LOCKSTEP_QOS, "ft_supervisor"),
    TopicInfo(DESIRED_STATE, "std_msgs/msg/Float64MultiArray", LOCKSTEP_QOS, "ft_planner"),
    TopicInfo(EVENTS, "std_msgs/msg/String", STATUS_QOS, "ft_supervisor"),
    TopicInfo(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", STATUS_QOS, "ft_supervisor"),
    TopicInfo(ARM_MARKERS, "visualization_msgs/msg/MarkerArray", MARKER_QOS, "ft_simulator"),
    TopicInfo(RESIDUALS, "std_msgs/msg/Float64MultiArray", LOCKSTEP_QOS, "ft_supervisor"),
)

TOPIC_BY_NAME = {t.name: t for t in TOPICS}

# Node names (the graph runner waits for these).
SIMULATOR_NODE = "ft_simulator"
CONTROLLER_NODE = "ft_controller"
SUPERVISOR_NODE = "ft_supervisor"
PLANNER_NODE = "ft_planner"
RECORDER_NODE = "ft_recorder"

# How often /diagnostics is published besides every stage change [steps].
DIAGNOSTICS_PERIOD_STEPS = 100

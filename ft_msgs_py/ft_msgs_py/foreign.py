"""Only the graph's own nodes drive the plant: the step stamp of commands and the rejection of foreign
messages (docs/GRAPH.md, "Foreign messages").

Rule. Every lockstep input carries its step: ``/joint_states`` in its stamp, mode, desired state and
truth in their layout's ``step`` value, and ``/effort_controller/commands`` in its layout's one
dimension (label ``step=NNNNNNNNNN``, size and stride = the joint count; ``data`` stays the plain
torques in joint order that ros2_control's JointGroupEffortController reads). A node keeps a message
only if its step is one the lockstep can send it now (``next_step - 1 .. next_step + 2``) and no
message of that step is held or consumed already. Anything else (no step, a step out of that window,
a second message for a step) is a *foreign* message: never applied, never counted as a step's
answer, so the lockstep cannot shift. Each rejection is counted per topic; the node publishes a
``FOREIGN_MESSAGE`` event at the first one of a topic (and then at most once a second, and once more
when it stops, with the running count) naming the topic and the publishers of that topic the graph
does not know (node name and endpoint GID from ``get_publishers_info_by_topic``). The summary's
``foreign_messages`` is the sum of the last counts. A foreign publisher is thus ignored and reported,
not a reason to stop: the run's own answers still arrive and the plant stays driven by them alone.
The rule's node side (counting, the events) is ``ft_node_runtime.foreign_guard.ForeignGuard``.

Limit: rclpy (Jazzy) gives no publisher GID with a message when the EventsExecutor runs the node, so
a participant that copies the exact format *and* sends the current step before the graph's own node
is taken first (and the genuine one is then counted as the foreign one). The event names the extra
publisher in that case too.
"""

from __future__ import annotations

from typing import Any

#: The label of the commands' one layout dimension: this prefix, then the step in STEP_DIGITS digits.
STEP_LABEL_PREFIX = "step="
STEP_DIGITS = 10
_LABEL_LEN = len(STEP_LABEL_PREFIX) + STEP_DIGITS + 1  # CDR string length counts the NUL
_LABEL_AT = 12  # encapsulation (4), dim count (4), label length (4)
_PREFIX = STEP_LABEL_PREFIX.encode()
#: Byte offset of the step's digits in a serialized command (its CDR message).
STEP_OFFSET = _LABEL_AT + len(STEP_LABEL_PREFIX)
_ONE_DIM = (1).to_bytes(4, "little")
_LEN_BYTES = _LABEL_LEN.to_bytes(4, "little")
#: Steps a node accepts around its ``next_step`` (docs/GRAPH.md: no input is ever further away).
WINDOW = (-1, 2)


def step_label(step: int) -> str:
    """The commands' layout label for ``step``."""
    if not 0 <= int(step) < 10**STEP_DIGITS:
        raise ValueError(f"step {step!r}: out of the label's range")
    return f"{STEP_LABEL_PREFIX}{int(step):0{STEP_DIGITS}d}"


def command_step(cdr: bytes) -> int | None:
    """The step in a serialized command's layout (``step_label``), or None if it carries none."""
    end = _LABEL_AT + _LABEL_LEN - 1
    if (len(cdr) < end or cdr[4:8] != _ONE_DIM or cdr[8:12] != _LEN_BYTES
            or cdr[_LABEL_AT:_LABEL_AT + len(_PREFIX)] != _PREFIX):
        return None
    digits = bytes(cdr[_LABEL_AT + len(_PREFIX):end])
    return int(digits) if digits.isdigit() else None


def patch_command_step(cdr: bytes, step: int) -> bytes:
    """``cdr`` (a command serialized with some step label) with its label set to ``step``."""
    start = STEP_OFFSET
    return b"".join((cdr[:start], f"{int(step):0{STEP_DIGITS}d}".encode(), cdr[start + STEP_DIGITS:]))


def in_window(step: int, next_step: int) -> bool:
    """Can the lockstep send a node at ``next_step`` a message of ``step`` now?"""
    return next_step + WINDOW[0] <= step <= next_step + WINDOW[1]


def count_foreign(events: list[dict[str, Any]]) -> int:
    """``foreign_messages`` of a run: the last count of each (node, topic) summed."""
    last: dict[tuple[str, str], int] = {}
    for ev in events:
        if ev.get("event") == "FOREIGN_MESSAGE":
            key = (str(ev.get("source")), str(ev.get("topic")))
            last[key] = max(last.get(key, 0), int(ev.get("count", 1)))
    return sum(last.values())

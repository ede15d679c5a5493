"""ROS 2 message classes by type name ('pkg/msg/Type'), for the nodes, the recorder and the bag tools."""

from __future__ import annotations

import functools
import importlib
import re
from typing import Any

_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """'sensor_msgs/msg/JointState' or 'sensor_msgs/JointState' -> ('sensor_msgs', 'msg', 'JointState')."""
    match = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise ValueError(f'type_name: expected "pkg/msg/Type", got {type_name!r}')
    return match.group(1), match.group(2) or "msg", match.group(3)


@functools.cache
def message_class(type_name: str) -> Any:
    """The rclpy message class for ``type_name`` (imported from ``pkg.msg``)."""
    pkg, ns, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"type {type_name!r}: cannot import {pkg}.{ns}.{name} ({exc})") from exc

"""QoS profiles in the form rosbag2 (Jazzy, metadata version 9) stores them.

A profile is a dict with the keys of ``QOS_KEYS``; enums are lower-case strings (``keep_last``,
``reliable``, ``volatile``, ``automatic``) and durations are ``{'sec': int, 'nsec': int}``.
Infinite durations are ``{'sec': 9223372036, 'nsec': 854775807}`` (INT64_MAX nanoseconds).
The MCAP channel metadata key ``offered_qos_profiles`` holds a YAML string of a list of profiles;
the bag metadata YAML holds the same list as a YAML sequence.
"""

from __future__ import annotations

from typing import Any

import yaml

INFINITE_NS = 9223372036854775807
INFINITE = {'sec': 9223372036, 'nsec': 854775807}

QOS_KEYS = (
    'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
    'liveliness_lease_duration', 'avoid_ros_namespace_conventions',
)
DURATION_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')

# String names with the rmw integer values rosbag2 metadata version <= 8 used.
ENUMS: dict[str, dict[int, str]] = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}


def default_qos() -> dict[str, Any]:
    """The profile used when a topic has none: reliable, keep_last, depth 10, volatile, infinite."""
    return {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'volatile',
        'deadline': dict(INFINITE),
        'lifespan': dict(INFINITE),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(INFINITE),
        'avoid_ros_namespace_conventions': False,
    }


def _enum(key: str, value: Any) -> str:
    names = ENUMS[key]
    if isinstance(value, bool):
        raise ValueError(f'QoS {key}: expected a name such as {names[1]!r}, got {value!r}')
    if isinstance(value, int):
        if value not in names:
            raise ValueError(f'QoS {key}: unknown enum value {value!r}')
        return names[value]
    if isinstance(value, str) and value.lower() in names.values():
        return value.lower()
    raise ValueError(f'QoS {key}: expected one of {sorted(names.values())}, got {value!r}')


def _duration(key: str, value: Any) -> dict[str, int]:
    if isinstance(value, dict) and set(value) == {'sec', 'nsec'}:
        sec, nsec = value['sec'], value['nsec']
        if isinstance(sec, int) and isinstance(nsec, int) and sec >= 0 and 0 <= nsec < 1_000_000_000:
            return {'sec': sec, 'nsec': nsec}
    raise ValueError(f'QoS {key}: expected {{sec: int >= 0, nsec: int in [0, 1e9)}}, got {value!r}')


def normalize_qos(qos: dict[str, Any] | None) -> dict[str, Any]:
    """Complete a (partial) profile with the defaults and validate it; ValueError on bad input."""
    out = default_qos()
    if qos is None:
        return out
    if not isinstance(qos, dict):
        raise ValueError(f'QoS profile: expected a dict, got {qos!r}')
    unknown = set(qos) - set(QOS_KEYS)
    if unknown:
        raise ValueError(f'QoS profile: unknown keys {sorted(unknown)}')
    for key, value in qos.items():
        if key in ENUMS:
            out[key] = _enum(key, value)
        elif key in DURATION_KEYS:
            out[key] = _duration(key, value)
        elif key == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'QoS depth: expected an int >= 0, got {value!r}')
            out[key] = value
        else:
            if not isinstance(value, bool):
                raise ValueError(f'QoS {key}: expected a bool, got {value!r}')
            out[key] = value
    return out


def dump_profiles(profiles: list[dict[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel metadata string (YAML block sequence)."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip('\n')


def parse_profiles(text: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` string (or an empty string) into normalized profiles."""
    if not text or not text.strip():
        return []
    data = yaml.safe_load(text)
    if data is None:
        return []
    if not isinstance(data, list):
        raise ValueError(f'offered_qos_profiles: expected a YAML list, got {type(data).__name__}')
    return [normalize_qos(item) for item in data]


def _ns_to_duration(ns: int) -> dict[str, int]:
    if ns <= 0 or ns >= INFINITE_NS:
        return dict(INFINITE)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_from_rclpy(profile: Any) -> dict[str, Any]:
    """Convert an ``rclpy.qos.QoSProfile`` (e.g. from ``get_publishers_info_by_topic``) to a dict.

    Unspecified (zero) durations map to infinite, which is what the rmw default means.
    """
    def name(policy: Any) -> str:
        return str(policy.name).lower()

    return normalize_qos({
        'history': name(profile.history),
        'depth': int(profile.depth),
        'reliability': name(profile.reliability),
        'durability': name(profile.durability),
        'deadline': _ns_to_duration(int(profile.deadline.nanoseconds)),
        'lifespan': _ns_to_duration(int(profile.lifespan.nanoseconds)),
        'liveliness': name(profile.liveliness),
        'liveliness_lease_duration': _ns_to_duration(int(profile.liveliness_lease_duration.nanoseconds)),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    })

"""Where the project's DDS participants bind and discover: loopback only by default.

``loopback`` (default): every process the project starts (the graph's nodes, the composed process,
the runner's monitor, ``ft replay``, ``ft bench``) loads the shipped Fast DDS profile
``config/fastdds/loopback.xml``: shared memory plus UDPv4 on 127.0.0.1 only, no builtin transports,
no multicast, discovery by unicast to the localhost peers; ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is
``SYSTEM_DEFAULT`` so that rmw_fastrtps keeps the profile as it is (its ``LOCALHOST`` range adds
sockets on 0.0.0.0 and the external address). ``open``: Fast DDS's and ROS's defaults (subnet
discovery, every interface), for a graph that other machines must see. Chosen by ``ft --network``
or the environment variable ``FT_NETWORK``; children inherit it.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

MODES = ("loopback", "open")
ENV_VAR = "FT_NETWORK"
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def profile_path() -> Path:
    """The shipped loopback-only Fast DDS profile."""
    return Path(str(resources.files("ft_bringup").joinpath("config/fastdds/loopback.xml")))


def mode(value: str | None = None) -> str:
    """``value``, else ``$FT_NETWORK``, else ``loopback``; ValueError on anything else."""
    chosen = value or os.environ.get(ENV_VAR) or "loopback"
    if chosen not in MODES:
        raise ValueError(f"--network / {ENV_VAR}: expected one of {MODES}, got {chosen!r}")
    return chosen


def network_env(value: str | None = None) -> dict[str, str]:
    """The variables that make a process bind and discover as ``mode(value)`` says."""
    if mode(value) == "open":
        return {ENV_VAR: "open", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    path = str(profile_path())
    return {ENV_VAR: "loopback", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
            **dict.fromkeys(PROFILE_VARS, path)}


def apply(env: dict[str, str] | os._Environ, value: str | None = None) -> None:
    """Set ``env`` (e.g. ``os.environ``, before this process creates its first participant) for
    ``mode(value)``; ``open`` removes the shipped profile (a user's own profile file stays)."""
    wanted = network_env(value)
    if wanted[ENV_VAR] == "open":
        ours = str(profile_path())
        for var in PROFILE_VARS:
            if env.get(var) == ours:
                del env[var]
    env.update(wanted)

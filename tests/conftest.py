"""The suite's guard of the ``graph`` marker: ``pytest -m "not graph"`` (``make test-fast``) starts no
ROS 2 node process and no DDS participant.

A test (with its fixtures) without the ``graph`` marker fails at the point where it creates an rclpy
``Context`` (``rclpy.init`` included: a DDS participant) or starts a child that is a node process:
an argv with ``--ros-args`` (every node the runners start) or a node's module or console script
(``*_node``, ``ft_bringup.composed``, ``ft_bringup.bench``), an ``ft`` command that starts nodes
(``--runner graph``, ``launch``, ``bench``, ``replay`` but for ``--rerun``), or ``python -c`` code that
initialises rclpy or runs nodes. Tests that need one take ``@pytest.mark.graph``.
``FT_MARKER_AUDIT=1 pytest -m graph`` lists, at the end, the graph tests that started neither (a test
that only reads a module fixture's graph is one).
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator, Sequence
from typing import Any

import pytest

#: The node or test currently running without the graph marker (None: a graph test, or between tests).
_unmarked: list[str | None] = [None]
#: With FT_MARKER_AUDIT=1: graph test -> what it started (setup, call and teardown).
_audit: dict[str, list[str]] | None = {} if os.environ.get("FT_MARKER_AUDIT") == "1" else None
_current: list[str | None] = [None]
#: ``python -c`` code that starts nodes or a DDS participant.
_NODE_CODE = ("rclpy.init", "Context()", "run_nodes(", "run_graph(", "create_node(", "GraphNode(")
_NODE_COMMANDS = ("launch", "bench", "replay")
#: Modules whose processes are nodes besides the ``*_node`` ones (the composed graph, ft bench's ping/pong).
_NODE_MODULES = ("ft_bringup.composed", "ft_bringup.bench")


def node_process(argv: Any) -> str | None:
    """What in ``argv`` (a Popen ``args``) starts a ROS 2 node, or None."""
    words = [argv] if isinstance(argv, str | bytes | os.PathLike) else list(argv)
    words = [os.fsdecode(w) if isinstance(w, bytes | os.PathLike) else str(w) for w in words]
    if "--ros-args" in words:
        return "a node process (--ros-args)"
    for i, w in enumerate(words):
        module = words[i + 1] if w == "-m" and i + 1 < len(words) else None
        if module in _NODE_MODULES or (module or "").endswith("_node") or (i == 0 and w.endswith("_node")):
            return f"a node process ({module or os.path.basename(w)})"
    for i, w in enumerate(words[:-1]):
        if w == "-c" and any(marker in words[i + 1] for marker in _NODE_CODE):
            return "python -c code that starts nodes"
    if not any(os.path.basename(w) == "ft" or "ft_bringup.cli" in w for w in words):
        return None
    if any(w == "--runner=graph" for w in words) or any(
            a == "--runner" and b == "graph" for a, b in zip(words, words[1:], strict=False)):
        return "an ft command with --runner graph"
    command = next((w for w in words if w in _NODE_COMMANDS), None)
    if command is not None and not (command == "replay" and "--rerun" in words):
        return f"ft {command}"
    return None


def _refuse(what: str) -> None:
    if _audit is not None and _current[0] is not None:
        _audit.setdefault(_current[0], []).append(what)
    test = _unmarked[0]
    if test is not None:
        pytest.fail(f"{test}: starts {what} but has no graph marker: mark it @pytest.mark.graph "
                    "(pytest -m 'not graph' must start no node process and no DDS participant)", pytrace=True)


def pytest_configure(config: pytest.Config) -> None:
    from rclpy.context import Context

    original_init, original_popen = Context.init, subprocess.Popen.__init__

    def guarded_init(self: Context, *args: Any, **kwargs: Any) -> None:
        _refuse("an rclpy Context (a DDS participant)")
        original_init(self, *args, **kwargs)

    def guarded_popen(self: subprocess.Popen, args: Sequence[str] | str, *rest: Any, **kwargs: Any) -> None:
        what = node_process(args)
        if what is not None:
            _refuse(what)
        original_popen(self, args, *rest, **kwargs)

    Context.init = guarded_init
    subprocess.Popen.__init__ = guarded_popen
    config._ft_guard_restore = lambda: (setattr(Context, "init", original_init),  # type: ignore[attr-defined]
                                        setattr(subprocess.Popen, "__init__", original_popen))


def pytest_unconfigure(config: pytest.Config) -> None:
    restore = getattr(config, "_ft_guard_restore", None)
    if restore is not None:
        restore()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Setup (module fixtures included), call and teardown of ``item`` run under the guard."""
    graph = item.get_closest_marker("graph") is not None
    _unmarked[0] = None if graph else item.nodeid
    _current[0] = item.nodeid if graph else None
    if _audit is not None and graph:
        _audit.setdefault(item.nodeid, [])
    try:
        yield
    finally:
        _unmarked[0] = _current[0] = None


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _audit:
        idle = [test for test, started in _audit.items() if not started]
        terminalreporter.write_line(f"FT_MARKER_AUDIT: {len(idle)} of {len(_audit)} graph tests started no node "
                                    "process and no rclpy Context themselves:")
        for test in idle:
            terminalreporter.write_line(f"  {test}")

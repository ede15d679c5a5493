"""The guard of tests/conftest.py: a test without the ``graph`` marker cannot create an rclpy Context
or start a node process (so ``pytest -m "not graph"`` starts none); what counts as a node process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest


def _guard(config: pytest.Config) -> ModuleType:
    root = Path(__file__).parents[1] / "conftest.py"
    return next(p for p in config.pluginmanager.get_plugins() if Path(getattr(p, "__file__", "")) == root)


def test_a_context_without_the_graph_marker_fails_before_it_exists() -> None:
    from rclpy.context import Context

    context = Context()
    with pytest.raises(pytest.fail.Exception, match="no graph marker"):
        context.init(["x"])
    assert not context.ok()


def test_a_node_process_without_the_graph_marker_fails_before_it_starts(tmp_path: Path) -> None:
    marker = tmp_path / "started"
    with pytest.raises(pytest.fail.Exception, match=r"--ros-args"):
        subprocess.Popen([sys.executable, "-c", f"open({str(marker)!r}, 'w')", "--ros-args"])
    assert not marker.exists()
    subprocess.run([sys.executable, "-c", "pass"], check=True)  # any other child is fine


@pytest.mark.parametrize(("argv", "starts"), [
    (["/venv/bin/ft_simulator_node", "--ros-args", "--params-file", "p.yaml"], True),
    ([sys.executable, "-m", "ft_bringup.composed", "--ros-args"], True),
    ([sys.executable, "-m", "ft_bringup.bench", "--role", "pong"], True),
    ([sys.executable, "-m", "ft_supervisor.planner_node"], True),
    (["/venv/bin/ft_recorder_node"], True),
    (["/venv/bin/ft", "run", "serial_nominal", "--runner", "graph"], True),
    (["ft", "run", "x", "--runner=graph"], True),
    (["ft", "launch", "serial_nominal"], True),
    (["ft", "replay", "run.mcap"], True),
    (["ft", "bench"], True),
    ([sys.executable, "-c", "import rclpy; rclpy.init()"], True),
    ([sys.executable, "-c", "from ft_bringup.cli import main; main()", "run", "x", "--runner", "graph"], True),
    (["ft", "replay", "run.mcap", "--rerun", "supervisor"], False),
    (["ft", "run", "serial_nominal", "--quiet"], False),
    (["ft", "campaign", "spec.yaml"], False),
    ([sys.executable, "-c", "from rclpy.serialization import serialize_message"], False),
    ([sys.executable, "-m", "ft_bringup.cli", "run", "x"], False),
    ("uptime", False),
])
def test_what_counts_as_a_node_process(request: pytest.FixtureRequest, argv: list[str] | str, starts: bool) -> None:
    assert (_guard(request.config).node_process(argv) is not None) == starts

"""The new serial recovery strategies give the same numbers in the graph (both layouts) as in the
direct runner: a repositioning of the failed joint (then the relaxed position task), a recovery
stretched for torque limits, and strategy track with the momentum detector (its stage II ends on the
measured state, decided by the supervisor and the planner each from the same samples)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ft_bringup import graph_runner
from ft_bringup.bag import decode, read_messages
from ft_bringup.direct_runner import run_direct
from ft_bringup.run_record import load_run
from ft_msgs_py import topics as T
from ft_msgs_py.convert import stamp_ns

pytestmark = pytest.mark.graph

LONG = os.environ.get("FT_GRAPH_LONG") == "1"  # the paper's onset 4.7 s (tests/integration/conftest.py)
CASES = {
    # the paper's phi3 case after 200 ms of drift: reposition, then the position task; cut after
    # recovery. On a 3 s path (the failure at 47 % of it, 1.41 s: 2,860 steps) the events are the 10 s
    # path's (FT_GRAPH_LONG=1: 5,950 steps), the repositioning takes 500 steps instead of 300
    "reposition": ["recovery.strategy=reposition"] + (
        ["run.duration_s=5.95"] if LONG else ["trajectory.duration_s=3.0", "faults.0.time_s=1.41",
                                               "run.duration_s=2.86"]),
    # a 2 s path, 20 ms detection, torque limits: the recovery is stretched (cut 0.24 s into it)
    # the momentum detector and strategy track: stage II ends when the brake holds (measured), then the
    # blend onto the moving path; cut 0.2 s into the blend. This is serial_observer_gain1: the default
    # suite runs it on the 2 s path (test_graph_determinism's momentum test, the same assertions), this
    # one with FT_GRAPH_LONG=1
    "track": ["detection.method=momentum", "recovery.strategy=track", "run.duration_s=4.9"],
    "torque_limits": ["trajectory.duration_s=2.0", "faults.0.time_s=0.94", "detection.latency_s=0.02",
                      "robot.torque_limits_nm=[91.6,55.8,29.4,9.0]", "run.duration_s=1.3"],
}


def positions(mcap: Path, dt_ns: int) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for m in read_messages(mcap, [T.JOINT_STATES]):
        msg = decode(m.type_name, m.data)
        out[stamp_ns(msg.header.stamp) // dt_ns] = np.asarray(msg.position)
    return out


def events(mcap: Path) -> list[tuple[str, int]]:
    return [(e["event"], e["step"]) for e in load_run(mcap).events
            if e.get("source") != "simulator" and e["event"] != "RUN_END"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_graph_layouts_and_direct_runner_agree(graph_api: Any, tmp_path: Path, case: str) -> None:
    if case == "track" and not LONG:
        pytest.skip("FT_GRAPH_LONG=1: strategy track at the paper's onset (on the 2 s path: "
                    "test_graph_determinism.py::test_momentum_detector_in_both_layouts_and_the_direct_runner)")
    scenario = graph_api.load("serial_paper_gain1", CASES[case])
    dt_ns = round(scenario.run.dt_s * 1e9)
    run_direct(scenario, tmp_path / "direct")
    direct = positions(tmp_path / "direct" / "run.mcap", dt_ns)
    direct_events = events(tmp_path / "direct" / "run.mcap")
    names = [e for e, _ in direct_events]
    if case == "reposition":
        assert "REPOSITION_START" in names and "REPOSITION_END" in names and "SAFE_STOP" not in names
    elif case == "track":
        steps = dict(direct_events)
        assert "SAFE_STOP" not in names and steps["EMERGENCY_END"] - steps["FAILURE_DETECTED"] <= 10
        assert steps["RECOVERY_START"] == steps["EMERGENCY_END"]
    else:
        starts = [e for e in load_run(tmp_path / "direct" / "run.mcap").events if e["event"] == "RECOVERY_START"]
        assert starts and starts[0]["stretch"] > 1.0
    for layout in ("separate", "composed"):
        rc = graph_runner.run_graph(scenario, tmp_path / layout, processes=layout, write_outputs=False,
                                    peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
        assert rc == 0, layout
        graph = positions(tmp_path / layout / "run.mcap", dt_ns)
        assert sorted(graph) == sorted(direct), layout
        worst = max(float(np.max(np.abs(graph[k] - direct[k]))) for k in direct)
        assert worst <= 1e-12, (layout, worst)
        assert events(tmp_path / layout / "run.mcap") == direct_events, layout

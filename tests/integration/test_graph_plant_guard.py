"""The state guard in the graph: the composed graph stops the campaign's diverging run (phi2 failing at
6.0 s, 200 ms detection) at the same step, with the same reason and the same positions, as the direct
runner (both call ``SimulatorCore.step``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ft_bringup import graph_runner
from ft_bringup.direct_runner import run_direct
from ft_bringup.run_record import load_run

pytestmark = pytest.mark.graph


def test_graph_and_direct_stop_the_diverging_run_alike(graph_api: Any, tmp_path: Path) -> None:
    scenario = graph_api.load("serial_paper_gain1", ["faults.0.joint=phi2", "faults.0.time_s=6.0",
                                                     "run.duration_s=6.06"])
    rc = graph_runner.run_graph(scenario, tmp_path / "graph", processes="composed", write_outputs=False,
                                peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
    assert rc == 0
    run_direct(scenario, tmp_path / "direct")
    runs = {name: load_run(tmp_path / name / "run.mcap") for name in ("graph", "direct")}
    stops = {}
    for name, rec in runs.items():
        assert np.isfinite(rec.position).all(), name
        events = [e for e in rec.events if e.get("event") in ("PLANT_DIVERGED", "SAFE_STOP")]
        stops[name] = [(e["event"], e["step"], e.get("reason"), e.get("joint")) for e in events]
    assert stops["graph"] == stops["direct"]
    assert stops["direct"][0][0] == "PLANT_DIVERGED" and 6000 < stops["direct"][0][1] < 6060
    assert stops["direct"][1][0] == "SAFE_STOP"
    assert np.array_equal(runs["graph"].position, runs["direct"].position)

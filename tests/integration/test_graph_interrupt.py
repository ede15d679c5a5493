"""Ctrl-C on a graph run: the simulator publishes no further step, what is in flight is recorded, the
log is finalised, and the run ends with 130 within seconds, in every layout.

The run is paced at real time (60 s of sim time), so it is still going when the test stops it: once
the recorder has synced its file at least once, the test sets the runner's stop request (what its
SIGINT handler does). Before the fix the one-process layout over DDS kept stepping after the signal
(its executor never returned while its nodes kept each other busy) until the runner killed it, with
the file left unfinalised.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import graph_runner
from ft_bringup.bag import bag_info
from ft_msgs_py import topics as T
from ft_node_runtime import node_common

pytestmark = pytest.mark.graph

STARTED_BYTES = 64 * 1024
#: From the stop request to the runner's return, on a loaded 2-core machine (the graph answers a
#: signal within a 10 ms slice; the recorder drains 0.3 s; start-up is not counted).
STOP_BUDGET_S = 20.0


@pytest.mark.parametrize(("processes", "intra_process"),
                         [("separate", True), ("composed", True), ("composed", False)],
                         ids=["separate", "composed", "composed-dds"])
def test_stop_request_ends_a_running_graph_with_a_finalised_log(graph_api: Any, tmp_path: Path, domain_id: int,
                                                                processes: str, intra_process: bool) -> None:
    scenario = graph_api.load("serial_nominal", ["run.duration_s=60.0"])
    out = tmp_path / "g"
    log = out / "run.mcap"
    stop = node_common.StopRequest()
    stopped_at: list[float] = []

    def stop_when_recording() -> None:
        deadline = time.monotonic() + graph_api.START_TIMEOUT_S + 30.0
        while time.monotonic() < deadline:
            if log.is_file() and log.stat().st_size >= STARTED_BYTES:
                break
            time.sleep(0.05)
        stopped_at.append(time.monotonic())
        stop.signum = 2  # what the runner's SIGINT handler sets

    stopper = threading.Thread(target=stop_when_recording, daemon=True)
    stopper.start()
    rc = graph_runner.run_graph(scenario, out, domain_id=domain_id, processes=processes, rate=1.0,
                                write_outputs=False, stop=stop, intra_process=intra_process,
                                peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
    returned_at = time.monotonic()
    stopper.join(timeout=5.0)
    assert stopped_at, "the test never stopped the run"
    assert rc == 130
    assert returned_at - stopped_at[0] < STOP_BUDGET_S, returned_at - stopped_at[0]
    info = bag_info(log)
    assert info["has_footer"] and not info["truncated"] and info["error"] is None, info
    counts = {t["name"]: t["count"] for t in info["topics"]}
    steps = counts[T.JOINT_STATES]
    assert 0 < steps < 60_001  # stopped in the middle, at real time
    # the last published step may be unanswered when its peers stopped first, no more than that
    assert counts[T.COMMANDS] in (steps - 1, steps)
    assert counts[T.SUPERVISOR_MODE] in (steps - 1, steps)

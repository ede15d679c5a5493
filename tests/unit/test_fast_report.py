"""A direct run's summary comes from the arrays it holds; ``ft report`` reads the log by its fixed
layouts (``bag.fast_scan``, ``log_arrays``). Both must give the same record and the same summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from ft_bringup import log_arrays as la
from ft_bringup.cli import main
from ft_bringup.direct_runner import simulate
from ft_bringup.run_record import load_run
from ft_bringup.summary import compute_summary
from ft_msgs_py import convert
from ft_msgs_py.layouts import supervisor_layout
from ft_scenario.scenario import load_scenario

# a failure that is detected in 20 ms, recovered and followed by inverse-kinematics tracking
SERIAL = ["detection.latency_s=0.02", "run.duration_s=6.0"]
# the five-bar's two failures, shortened
PARALLEL = ["faults.0.time_s=0.5", "faults.1.time_s=1.5", "run.duration_s=2.5"]


@pytest.fixture(autouse=True)
def _twin_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FT_TWIN_CACHE", str(tmp_path / "twins"))


@pytest.mark.parametrize(("name", "sets"), [("serial_paper_gain1", SERIAL), ("parallel_paper", PARALLEL)])
def test_record_from_arrays_equals_record_from_log(tmp_path: Path, name: str, sets: list[str]) -> None:
    scenario = load_scenario(name, sets)
    arrays = simulate(scenario, tmp_path / "run.mcap")
    mem, log = arrays.record(scenario), load_run(tmp_path / "run.mcap")
    assert log.complete and mem.complete
    for field in ("time_s", "position", "velocity", "effort", "command", "mode", "desired"):
        assert np.array_equal(getattr(mem, field), getattr(log, field), equal_nan=True), field
    assert np.array_equal(mem.ee_pose[:, :2], log.ee_pose[:, :2])
    assert np.allclose(mem.ee_pose[:, 2], log.ee_pose[:, 2], rtol=0, atol=1e-12)  # phi through a quaternion
    assert mem.events == log.events and any(e["event"] == "RECOVERY_END" for e in log.events)
    assert compute_summary(mem, 1.0) == compute_summary(log, 1.0)


def test_ft_report_equals_the_runs_summary(tmp_path: Path) -> None:
    run = tmp_path / "run"
    sets = [x for s in SERIAL for x in ("--set", s)]
    assert main(["run", "serial_paper_gain1", *sets, "--out", str(run), "--no-figures", "--quiet"]) == 0
    assert main(["report", str(run / "run.mcap"), "--out", str(tmp_path / "again"), "--no-figures"]) == 0
    ran = json.loads((run / "summary.json").read_text())
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert ran == again
    assert ran["stages"]["recovery_end"] == pytest.approx(5.32, abs=1e-9) and ran["success"]


def test_a_message_of_another_shape_is_walked_on_its_own() -> None:
    """Two Float64MultiArrays of the same length whose labels differ: the group's layout comes from the
    first; the second fails the constant-bytes check and is decoded by its own walk."""
    n = 4
    size = supervisor_layout(n).size
    msg = convert._labelled_msg(supervisor_layout(n))
    msg.data = np.arange(size, dtype=float).tolist()
    first = serialize_message(msg)
    msg.data = (np.arange(size, dtype=float) + 0.5).tolist()
    msg.layout.dim[0].label = "X" * len(msg.layout.dim[0].label)  # same length, other bytes
    other = serialize_message(msg)
    assert len(other) == len(first) and other != first
    out = la.decode([first, other, first], la.walk_float64_multiarray, {"data": size})
    assert np.array_equal(out.values["data"][0], np.arange(size)) and np.array_equal(out.values["data"][2],
                                                                                        np.arange(size))
    assert np.array_equal(out.values["data"][1], np.arange(size) + 0.5)
    with pytest.raises(ValueError):
        la.decode([first[:-9]], la.walk_float64_multiarray, {"data": size})
